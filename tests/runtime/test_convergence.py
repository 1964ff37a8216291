"""Convergence: CRL2RT(PID) beats PID alone within a short deterministic run, on two seeds.

Each seed runs in its own process (both cores), ~100 s. The margin (10 % lower last-quarter
cost) is well inside what the runs reach with the shipped config (the residual actor,
docs/learning.md), so a pass does not hang on the luck of a seed; every run must also be free
of damage events.
"""

from __future__ import annotations

import multiprocessing as mp
from functools import partial

import pytest

from crl2rt.runtime.runner import compare

pytest.importorskip("torch")

STEPS = 30_000
SEEDS = (0, 1)


@pytest.mark.slow
def test_crl2rt_pid_beats_pid_alone_on_load1_60hz():
    job = partial(compare, "load1-60hz", "pid", STEPS)
    with mp.get_context("spawn").Pool(len(SEEDS)) as pool:
        results = pool.map(job, SEEDS)
    for r in results:
        assert r["damage_events"] == 0, r
        assert r["crl2rt"] < 0.9 * r["classical"], r
