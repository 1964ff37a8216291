"""The soak's recorder on scripted status lines (growth and drift judged, each line once), and
one short real soak over loopback."""

from __future__ import annotations

import json

import pytest

from crl2rt.ops.soak import SoakRecorder, run_soak


def _feed(rec: SoakRecorder, seconds: int, edge_max=lambda t: 100.0, rss=lambda t: 100_000,
          missed_every: int = 0) -> None:
    missed = 0
    for t in range(seconds):
        if missed_every and t % missed_every == 0:
            missed += 1
        status = {"plant": {"status_seq": t + 1, "steps": 2000 * (t + 1), "missed_deadlines": missed,
                            "overruns": 0, "rss_kb": 50_000},
                  "edge": {"status_seq": t + 1, "total_max_us_interval": edge_max(t), "rss_kb": rss(t)},
                  "cloud": {"status_seq": t + 1, "rss_kb": 300_000}}
        rec.observe(status, float(t))
        rec.observe(status, t + 0.5)  # the same lines seen again: counted once


def test_a_steady_loop_passes():
    rec = SoakRecorder(interval_s=10)
    _feed(rec, 60, missed_every=7)
    v = rec.verdict()
    assert v["ok"] and v["intervals"] == 6 and v["latency_drift"] == pytest.approx(1.0)
    assert v["missed_deadlines"] == 9 and v["steps"] == 2000 * 60
    assert all(g == 0 for g in v["memory_growth"].values())


def test_growing_memory_and_drifting_maxima_fail():
    rec = SoakRecorder(interval_s=10)
    _feed(rec, 60, rss=lambda t: 100_000 + 500 * t)
    v = rec.verdict()
    assert not v["memory_ok"] and v["memory_growth"]["edge"] > 0.05 and v["latency_ok"]
    rec = SoakRecorder(interval_s=10)
    _feed(rec, 60, edge_max=lambda t: 100.0 + 10 * t)
    v = rec.verdict()
    assert v["memory_ok"] and not v["latency_ok"] and v["latency_drift"] > 1.5


def test_too_short_a_soak_is_not_a_pass():
    rec = SoakRecorder(interval_s=10)
    _feed(rec, 15)
    assert rec.verdict() == {"intervals": 2, "ok": False, "why": "fewer than 3 intervals"}


@pytest.mark.slow
def test_a_short_real_soak_records_every_interval(tmp_path):
    pytest.importorskip("torch")
    result = run_soak(0.2, tmp_path, interval_s=2.0)
    v = result["verdict"]
    assert v["intervals"] >= 4 and v["steps"] > 0
    assert set(v["memory_growth"]) == {"plant", "edge", "cloud"}
    assert all(r["edge_max_us"] > 0 for r in result["intervals"][:-1])
    assert json.loads((tmp_path / "soak.json").read_text())["verdict"] == v
    assert result["demo"]["transitions"]["reconciled"]
