"""Convergence: CRL2RT(PID) beats PID alone within a short deterministic run, on two seeds.

Each seed runs in its own process (both cores), ~100 s. The margin (10 % lower last-quarter
cost) is far inside what the runs reach (docs/learning.md: 26-36 % at 30 000 steps), so a
pass does not hang on the luck of a seed; every run must also be free of damage events.
"""

from __future__ import annotations

import multiprocessing as mp

import pytest

pytest.importorskip("torch")

STEPS = 30_000
SEEDS = (0, 1)


def _one(seed: int) -> tuple[float, float, int]:
    from crl2rt.config import load_config
    from crl2rt.runtime.runner import run

    cfg = load_config(condition="load1-60hz").replace(seed=seed)
    classical = run(cfg, "pid", STEPS, classical_only=True)
    crl2rt = run(cfg, "pid", STEPS, device="cpu")
    return classical.cost_last_quarter(), crl2rt.cost_last_quarter(), crl2rt.damage_events


@pytest.mark.slow
def test_crl2rt_pid_beats_pid_alone_on_load1_60hz():
    with mp.get_context("spawn").Pool(len(SEEDS)) as pool:
        results = pool.map(_one, SEEDS)
    for seed, (classical, crl2rt, damage) in zip(SEEDS, results, strict=True):
        assert damage == 0, f"seed {seed}: {damage} damage events"
        assert crl2rt < 0.9 * classical, f"seed {seed}: {crl2rt:.4f} vs PID alone {classical:.4f}"
