"""``crl2rt bench trainer``: learner updates per second (critic 512 + actor 16) per device.

Fills the replay buffer with transition rows from a classical-only run of the real plant,
then times ``Learner.update`` (one critic and one actor step) on each device asked for. The
ratio reported is against the control loop: updates per control step the trainer sustains
at 2000 Hz (1.0 = one update per step, the runner's default update-to-data ratio); the
baseline, timed in alternation with it, is the same update stepped by lion-pytorch's
per-parameter Lion instead of ``cloud/lion.py``'s foreach one.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from crl2rt.config import load_config
from crl2rt.edge.node import EdgeNode
from crl2rt.plant.simulator import Plant
from crl2rt.protocol import rows as tr


def transition_rows(cfg, n: int, step_times: np.ndarray | None = None) -> np.ndarray:
    """n transition rows of a classical-only life; with ``step_times`` (n, 2), the seconds of
    each edge step and plant step go there."""
    plant, node = Plant(cfg), EdgeNode(cfg, classical_only=True)
    phi = plant.reset()
    node.reset(phi)
    rows = np.empty((n, tr.TransitionLayout(cfg.task.state_dim).width))
    clock = time.perf_counter
    for k in range(n):
        t0 = clock()
        action = node.step(k, phi, 0.0)
        t1 = clock()
        phi = plant.step(action)
        if step_times is not None:
            step_times[k] = (t1 - t0, clock() - t1)
        rows[k] = node.transition
    return rows


def bench_device(cfg, device: str, rows: np.ndarray, updates: int) -> dict[str, Any]:
    import torch
    from lion_pytorch import Lion

    from crl2rt.cloud.learner import Learner

    learner = Learner(cfg, device)
    for row in rows:
        learner.observe(row)
    for _ in range(10):  # warm-up (CUDA context, allocator)
        learner.update()
    sync = torch.cuda.synchronize if learner.device.type == "cuda" else (lambda: None)
    ours = (learner.actor_opt, learner.critic_opt)
    library = tuple(Lion(o.param_groups[0]["params"], lr=o.defaults["lr"], betas=o.defaults["betas"],
                         weight_decay=o.defaults["weight_decay"]) for o in ours)
    times, baseline = np.empty(updates), np.empty(updates)
    sync()
    for i in range(updates):  # alternating, so that both see the same machine
        for opts, out in ((ours, times), (library, baseline)):
            learner.actor_opt, learner.critic_opt = opts
            t0 = time.perf_counter()
            learner.update()
            sync()
            out[i] = time.perf_counter() - t0
    learner.actor_opt, learner.critic_opt = ours
    control_hz = 1.0 / cfg.sim.dt
    return {"device": str(learner.device), "updates": updates,
            "update_median_ms": float(np.median(times) * 1e3),
            "update_p99_ms": float(np.percentile(times, 99) * 1e3),
            "updates_per_s": float(1.0 / np.median(times)),
            "updates_per_control_step": float(1.0 / np.median(times) / control_hz),
            # the same update with lion-pytorch's per-parameter Lion (cloud/lion.py)
            "library_lion_median_ms": float(np.median(baseline) * 1e3),
            "vs_library_lion": float(np.median(times) / np.median(baseline)),
            "torch_threads": torch.get_num_threads()}


def run(updates: int = 300, devices: tuple[str, ...] | None = None) -> dict[str, Any]:
    import torch

    cfg = load_config(condition="load1-60hz")
    if devices is None:
        devices = ("cpu", "cuda") if torch.cuda.is_available() else ("cpu",)
    rows = transition_rows(cfg, cfg.learner.replay_size + 1)
    results = [bench_device(cfg, d, rows, updates) for d in devices]
    return {"critic_batch": cfg.learner.critic_batch, "actor_batch": cfg.learner.actor_batch,
            "critic_hidden": list(cfg.network.critic_hidden),
            "actor_hidden": list(cfg.network.actor_hidden), "devices": results}
