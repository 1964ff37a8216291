"""The machine's speed at the start of a matrix run, so that its wall times can be compared.

This VM's speed has changed twofold from one day to the next (docs/results.md), so a matrix's
wall time means little without the speed it ran at. ``measure()`` times, in the calling process
on one core, what a cell is made of: the edge's step (classical only) and the plant's step
(fast integrator) over a 2 001-step life at load1-60hz with PID, then the learner's update
(critic batch 512 + actor batch 16) on those rows; a few seconds. ``crl2rt experiment`` runs it
before the first cell and writes it to results.json (``meta.speed``) and report.md.
"""

from __future__ import annotations

import platform
from pathlib import Path
from typing import Any

import numpy as np


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo, else what ``platform`` knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def measure(updates: int = 100) -> dict[str, Any]:
    """Medians of the edge step and plant step (µs) and the learner update (ms), and the CPU."""
    from crl2rt.bench.trainer import bench_device, transition_rows
    from crl2rt.config import load_config

    cfg = load_config(condition="load1-60hz")
    n = cfg.learner.replay_size + 1
    transition_rows(cfg, 10)  # compile the integrator (numba's cache) before timing
    step_times = np.empty((n, 2))
    rows = transition_rows(cfg, n, step_times)
    learner = bench_device(cfg, "cpu", rows, updates)
    edge_us, plant_us = np.median(step_times, axis=0) * 1e6
    return {"cpu": cpu_model(), "edge_step_us": float(edge_us), "plant_step_us": float(plant_us),
            "learner_update_ms": learner["update_median_ms"], "learner_update_p99_ms":
            learner["update_p99_ms"], "steps": n, "updates": updates}


def describe(speed: dict[str, Any]) -> str:
    """One line for the report."""
    return (f"edge step {speed['edge_step_us']:.1f} µs, plant step {speed['plant_step_us']:.1f} µs, "
            f"learner update {speed['learner_update_ms']:.2f} ms (medians, one core, {speed['cpu']})")
