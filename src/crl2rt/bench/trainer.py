"""``crl2rt bench trainer``: learner updates per second (critic 512 + actor 16) per device.

Fills the replay buffer with transition rows from a classical-only run of the real plant,
then times ``Learner.update`` (one critic and one actor step) on each device asked for. The
ratio reported is against the control loop: updates per control step the trainer sustains
at 2000 Hz (1.0 = one update per step, the runner's default update-to-data ratio). Two
baselines are timed in alternation with it, so that all three see the same machine: the
update's matrix floor, its bare matrix products (``matmul_floor``; ``vs_matmul_floor`` =
update / floor, target at most 2), and the same update stepped by lion-pytorch's
per-parameter Lion instead of ``cloud/lion.py``'s flat one (``vs_library_lion``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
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


def matmul_floor(learner) -> tuple[Callable[[], None], int]:
    """The bare matrix products of one update, as a function, and their number: the critic
    forward at ``critic_batch`` twice (target and online) and its backward (dW = g^T x for every
    layer, dx = g W for all but the first), then at ``actor_batch`` the actor forward, the
    critic forward and its dx down to its input, the actor's dW and dx. Operands of the
    update's shapes and layouts (x W^T with W^T a view, as F.linear), random, made once."""
    import torch

    from crl2rt.cloud.networks import layers

    lc, dev = learner.cfg.learner, learner.device
    gen = torch.Generator(device=dev).manual_seed(0)

    def rand(*shape):
        return torch.randn(*shape, generator=gen, device=dev)

    def net(model, batch):  # per layer: W, an input x and an output gradient g
        return [(w, rand(batch, w.shape[1]), rand(batch, w.shape[0]))
                for w in (layer.weight.detach() for layer in layers(model))]

    def fwd(ls):
        return [(x, w.t()) for w, x, _ in ls]

    def dw(ls):
        return [(g.t(), x) for _, x, g in ls]

    def dx(ls, first: bool):
        return [(g, w) for i, (w, _, g) in enumerate(ls) if i or first]

    critic, critic_b = net(learner.critic, lc.critic_batch), net(learner.critic, lc.actor_batch)
    actor = net(learner.actor, lc.actor_batch)
    products = (fwd(critic) * 2 + dw(critic) + dx(critic, False)
                + fwd(actor) + fwd(critic_b) + dx(critic_b, True) + dw(actor) + dx(actor, False))

    def run() -> None:
        for a, b in products:
            torch.mm(a, b)

    return run, len(products)


def _stats(prefix: str, seconds: np.ndarray) -> dict[str, float]:
    return {f"{prefix}_median_ms": float(np.median(seconds) * 1e3),
            f"{prefix}_p99_ms": float(np.percentile(seconds, 99) * 1e3)}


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
    floor, products = matmul_floor(learner)
    floor()
    times, floors, baseline = np.empty(updates), np.empty(updates), np.empty(updates)
    sync()
    timed = ((ours, learner.update, times), (ours, floor, floors),
             (library, learner.update, baseline))
    for i in range(updates):  # alternating, so that all three see the same machine
        for opts, step, out in timed:
            learner.actor_opt, learner.critic_opt = opts
            t0 = time.perf_counter()
            step()
            sync()
            out[i] = time.perf_counter() - t0
    learner.actor_opt, learner.critic_opt = ours
    control_hz = 1.0 / cfg.sim.dt
    median = float(np.median(times))
    return {"device": str(learner.device), "updates": updates, **_stats("update", times),
            "updates_per_s": 1.0 / median, "updates_per_control_step": 1.0 / median / control_hz,
            # the update's bare matrix products (matmul_floor); target: update <= 2 x floor
            **_stats("matmul_floor", floors), "matmul_products": products,
            "vs_matmul_floor": median / float(np.median(floors)),
            "vs_matmul_floor_p99": float(np.percentile(times, 99) / np.percentile(floors, 99)),
            # the same update with lion-pytorch's per-parameter Lion (cloud/lion.py)
            "library_lion_median_ms": float(np.median(baseline) * 1e3),
            "vs_library_lion": median / float(np.median(baseline)),
            "torch_threads": torch.get_num_threads()}


def run(updates: int = 300, devices: tuple[str, ...] | None = None) -> dict[str, Any]:
    import torch

    cfg = load_config(condition="load1-60hz")
    if devices is None:
        devices = ("cpu", "cuda") if torch.cuda.is_available() else ("cpu",)
    rows = transition_rows(cfg, cfg.learner.replay_size + 1)
    results = [bench_device(cfg, d, rows, updates) for d in devices]
    return {"critic_batch": cfg.learner.critic_batch, "actor_batch": cfg.learner.actor_batch,
            "targets": {"vs_matmul_floor": 2.0},
            "critic_hidden": list(cfg.network.critic_hidden),
            "actor_hidden": list(cfg.network.actor_hidden), "devices": results}
