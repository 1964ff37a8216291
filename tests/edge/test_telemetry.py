"""Stage telemetry: quantiles within one bin of the exact ones, exact max, no allocation."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from crl2rt.edge.telemetry import BINS, HIGH_S, LOW_S, StageTelemetry


def test_quantiles_are_within_one_bin_and_never_under_report():
    tel = StageTelemetry()
    rng = np.random.default_rng(0)
    samples = rng.lognormal(np.log(20e-6), 0.5, 20_000)
    total = tel.index["total"]
    for s in samples:
        tel.record(total, float(s))
    ratio = (HIGH_S / LOW_S) ** (1 / BINS)  # one bin's width
    for q in (0.5, 0.99, 0.999):
        exact = np.quantile(samples, q)
        got = tel.quantile(total, q)
        assert exact <= got * (1 + 1e-12) <= exact * ratio * (1 + 1e-9)
    assert tel.quantile(total, 1.0) == samples.max()


def test_summary_reports_slowest_control_frequency():
    tel = StageTelemetry()
    for _ in range(1000):
        tel.record(tel.index["total"], 50e-6)
    s = tel.summary()
    assert s["total"]["slowest_control_hz"] == pytest.approx(1 / 50e-6, rel=0.02)
    assert s["actor"]["count"] == 0 and s["actor"]["median_us"] == 0.0


def test_out_of_range_durations_are_kept():
    tel = StageTelemetry()
    tel.record(0, 1e-9)
    tel.record(0, 5.0)
    assert tel.counts[0].sum() == 2 and tel.quantile(0, 1.0) == 5.0


def test_record_allocates_nothing():
    tel = StageTelemetry()
    tel.record(0, 1e-5)
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    for k in range(5000):
        tel.record(k % 11, 1e-6 * (1 + k % 50))
    grown = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    assert grown < 1024


def test_pending_durations_are_binned_by_flush_once():
    tel = StageTelemetry()
    total, actor = tel.index["total"], tel.index["actor"]
    tel.pending[total] = 40_000  # ns
    tel.pending[actor] = 7_000
    tel.flush()
    tel.flush()  # nothing pending: nothing added
    s = tel.summary()
    assert s["total"]["count"] == 1 and s["actor"]["count"] == 1 and s["cost"]["count"] == 0
    assert s["total"]["max_us"] == pytest.approx(40.0)
    tel.pending[0] = 90_000  # the first stage: read before any quantile would flush
    first = tel.stages[0]
    assert tel.summary()[first]["count"] == 1  # the summary bins what is pending first
    assert tel.quantile(0, 1.0) == pytest.approx(90e-6)
    tel.record(0, float("nan"))  # no index out of range: the underflow bin
    assert tel.counts[0, 0] == 1


def test_flush_allocates_nothing():
    tel = StageTelemetry()
    tel.flush()
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    for k in range(5000):
        tel.pending[k % 11] = 1000 * (1 + k % 50)
        tel.flush()
    grown = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    assert grown < 1024
