"""``crl2rt bench plant``: the fast integrator against the SciPy Radau reference, same run.

For each condition, 1 s of closed-loop PID control is integrated twice, once per integrator,
each in its own loop. Reported: per-step wall time of each (median and p99, µs), their ratio,
and the largest deviation of phi and theta between the two trajectories. SciPy at loose
tolerances (rtol 1e-3, atol 1e-6) is timed as well, for context.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from crl2rt.config import Config, load_config
from crl2rt.control.controllers import make_controller
from crl2rt.control.cpg import CPG
from crl2rt.paper import CONDITIONS
from crl2rt.plant.simulator import Plant


def closed_loop(cfg: Config, integrator: str, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """States after each step (steps, 16) and per-step integration times (s) under PID."""
    plant = Plant(cfg, integrator)
    pid = make_controller("pid", cfg.controllers)
    cpg = CPG(cfg)
    action = np.zeros(4)
    states = np.empty((steps, 16))
    times = np.empty(steps)
    phi = plant.reset()
    clock = time.perf_counter
    for k in range(steps):
        pid.act(cpg.current, cpg.next, phi, cfg.sim.dt, action)
        t0 = clock()
        phi = plant.step(action)
        times[k] = clock() - t0
        states[k] = plant.x
        cpg.advance()
    return states, times


def bench_condition(condition: str, seconds: float, substeps: int | None = None) -> dict[str, Any]:
    cfg = load_config(condition=condition)
    if substeps is not None:
        cfg = cfg.replace(**{"sim.substeps": substeps})
    steps = int(round(seconds / cfg.sim.dt))
    closed_loop(cfg, "fast", 10)  # compile / warm caches
    fast_x, fast_t = closed_loop(cfg, "fast", steps)
    ref_x, ref_t = closed_loop(cfg, "radau", steps)
    loose = cfg.replace(**{"sim.radau_rtol": 1e-3, "sim.radau_atol": 1e-6})
    _, loose_t = closed_loop(loose, "radau", min(steps, 400))
    us = 1e6
    return {
        "condition": condition,
        "steps": steps,
        "substeps": cfg.sim.substeps,
        "scipy_step_us": float(np.median(ref_t) * us),
        "scipy_p99_us": float(np.percentile(ref_t, 99) * us),
        "scipy_loose_step_us": float(np.median(loose_t) * us),
        "fast_step_us": float(np.median(fast_t) * us),
        "fast_p99_us": float(np.percentile(fast_t, 99) * us),
        "fast_max_us": float(np.max(fast_t) * us),
        "speedup": float(np.median(ref_t) / np.median(fast_t)),
        "speedup_vs_loose": float(np.median(loose_t) / np.median(fast_t)),
        "max_phi_dev_rad": float(np.max(np.abs(fast_x[:, 0:4] - ref_x[:, 0:4]))),
        "max_theta_dev_rad": float(np.max(np.abs(fast_x[:, 4:8] - ref_x[:, 4:8]))),
        "radau_rtol": cfg.sim.radau_rtol,
        "radau_atol": cfg.sim.radau_atol,
    }


def run(seconds: float = 1.0, conditions=CONDITIONS, on_done=None,
        substeps: int | None = None) -> dict[str, Any]:
    """All conditions; the summary holds the worst case over them."""
    rows = []
    for cond in conditions:
        rows.append(bench_condition(cond, seconds, substeps))
        if on_done:
            on_done(rows[-1])
    return {
        "conditions": rows,
        "scipy_step_us": float(np.median([r["scipy_step_us"] for r in rows])),
        "fast_step_us": float(np.median([r["fast_step_us"] for r in rows])),
        "speedup": float(min(r["speedup"] for r in rows)),
        "max_phi_dev_rad": float(max(r["max_phi_dev_rad"] for r in rows)),
        "max_theta_dev_rad": float(max(r["max_theta_dev_rad"] for r in rows)),
        "targets": {"speedup": 20.0, "max_phi_dev_rad": 1e-4, "max_theta_dev_rad": 1e-3},
    }
