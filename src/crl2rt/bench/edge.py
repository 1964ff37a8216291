"""``crl2rt bench edge``: the edge node's per-stage latency against the fast plant, in process.

Runs the node (paper schedule, weights installed, error shield off so that every actor slot
runs the actor, collector frozen) for ``steps`` control
steps on the fast plant and reports the per-stage table; the total is the node's step from
sensor reading to action, with the plant's report of the action it applied taken first, as
over the wire. The baseline, measured in the same run: the same actor weights
evaluated by eager PyTorch (tensor from the NumPy state, forward under ``no_grad``, back to
NumPy), alone and inside the full edge step. Without torch installed the baseline is skipped.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from crl2rt.config import load_config
from crl2rt.control.actor import ActorWeights, NumpyActor, decode_blob, encode_blob, xavier_weights
from crl2rt.drivers.classical import advance
from crl2rt.edge.hygiene import realtime_loop
from crl2rt.edge.node import EdgeNode
from crl2rt.edge.telemetry import StageTelemetry
from crl2rt.plant.simulator import Plant

PAPER_SLOWEST_US = 395.0  # the paper's slowest cycle, Table 7 (2534 Hz)
TARGETS = {"total_median_us": 20.0, "total_p999_us": 100.0, "numpy_vs_torch": 4.0}


class TorchActor:
    """The same MLP in eager torch, used the way a PyTorch edge would: the baseline."""

    def __init__(self, weights: ActorWeights) -> None:
        import torch

        self.torch = torch
        torch.set_num_threads(1)
        layers = []
        for w, b, act in zip(weights.weights, weights.biases, weights.activations, strict=True):
            lin = torch.nn.Linear(w.shape[1], w.shape[0])
            with torch.no_grad():
                lin.weight.copy_(torch.from_numpy(w))
                lin.bias.copy_(torch.from_numpy(b))
            layers.append(lin)
            if act != "linear":
                layers.append(torch.nn.Tanh() if act == "tanh" else torch.nn.ReLU())
        self.model = torch.nn.Sequential(*layers).eval()

    def infer(self, weights: ActorWeights, state: np.ndarray, out: np.ndarray) -> np.ndarray:
        with self.torch.no_grad():
            y = self.model(self.torch.from_numpy(state.astype(np.float32)))
        out[:] = y.numpy()
        return out


def _closed_loop(node: EdgeNode, plant: Plant, steps: int, progress=None) -> StageTelemetry:
    clock = time.perf_counter_ns
    total = node.telemetry.index["total"]
    phi = plant.reset()
    node.reset(phi)
    applied = np.zeros(4)  # what the plant integrated over the last step, as a SENSOR says
    with realtime_loop(node.cfg.edge.gc_freeze):
        for k in range(steps):
            t0 = clock()
            node.take_applied(k, applied)
            action = node.step(k, phi, 0.0)
            node.telemetry.record(total, (clock() - t0) * 1e-9)
            applied[:] = action
            phi = advance(plant, node, action, k)  # a damage event starts a new life
            if progress is not None and (k + 1) % 5000 == 0:
                progress(5000)
    return node.telemetry


def _infer_us(actor, weights: ActorWeights, states: np.ndarray) -> np.ndarray:
    clock = time.perf_counter_ns
    out = np.zeros(4)
    times = np.empty(len(states))
    with realtime_loop():
        for i, s in enumerate(states):
            t0 = clock()
            actor.infer(weights, s, out)
            times[i] = clock() - t0
    return times * 1e-3


def _take_applied_us(node: EdgeNode, calls: int) -> float:
    """Median µs of ``take_applied`` on the common path (the plant applied the action chosen),
    with the applied action a tuple as ``decode_sensor`` gives it; timed in blocks of 100."""
    clock = time.perf_counter_ns
    node.reset(np.zeros(4))
    applied = tuple(float(a) for a in node.step(0, np.zeros(4), 0.0))
    blocks = np.empty(max(1, calls // 100))
    with realtime_loop():
        for b in range(len(blocks)):
            t0 = clock()
            for _ in range(100):
                node.take_applied(1, applied)
            blocks[b] = (clock() - t0) / 100
    return float(np.median(blocks)) * 1e-3


def _torch_available() -> bool:
    try:
        import torch  # noqa: F401
    except ImportError:
        return False
    return True


def run(steps: int = 40_000, condition: str = "load1-60hz", controller: str = "pid",
        infer_calls: int = 20_000, progress=None) -> dict[str, Any]:
    # shield off: every actor slot runs the actor (a random actor would be shielded often);
    # the guard on, so its step is timed, but with a margin it never trips at
    cfg = load_config(condition=condition).replace(**{"edge.controller": controller,
                                                      "edge.shield_deg": 0.0,
                                                      "edge.guard_margin": 100.0})
    blob = encode_blob(*xavier_weights(cfg.network.actor_shape(cfg.task.state_dim), cfg.seed))

    def make(actor=None) -> EdgeNode:
        node = EdgeNode(cfg, timer=time.perf_counter_ns, actor=actor)
        node.offer_weights(blob, 1)
        return node

    make()  # compile the kernels before timing
    _closed_loop(make(), Plant(cfg), 200)
    node = make()
    summary = _closed_loop(node, Plant(cfg), steps, progress).summary()
    stages = {k: v for k, v in summary.items() if v["count"] > 0}
    weights = decode_blob(blob, node.shape)
    states = np.random.default_rng(0).uniform(-1, 1, (infer_calls, cfg.task.state_dim))
    numpy_us = _infer_us(NumpyActor(node.shape), weights, states)
    report: dict[str, Any] = {
        "condition": condition, "controller": controller, "steps": steps,
        "network": [list(layer) for layer in node.shape],
        "stages": stages,
        "total_median_us": stages["total"]["median_us"],
        "total_p99_us": stages["total"]["p99_us"],
        "total_p999_us": stages["total"]["p999_us"],
        "total_max_us": stages["total"]["max_us"],
        "slowest_control_hz": stages["total"]["slowest_control_hz"],
        "vs_paper_slowest": PAPER_SLOWEST_US / stages["total"]["p999_us"],
        "numpy_infer_us": float(np.median(numpy_us)),
        "numpy_infer_p99_us": float(np.percentile(numpy_us, 99)),
        "take_applied_us": _take_applied_us(make(), infer_calls),
        "torch_infer_us": None, "numpy_vs_torch": None, "torch_edge_total_median_us": None,
        "counters": vars(node.counters).copy(), "targets": TARGETS,
    }
    if _torch_available():
        torch_actor = TorchActor(weights)
        torch_us = _infer_us(torch_actor, weights, states)
        torch_node = _closed_loop(make(torch_actor), Plant(cfg), min(steps, 10_000)).summary()
        report.update({
            "torch_infer_us": float(np.median(torch_us)),
            "torch_infer_p99_us": float(np.percentile(torch_us, 99)),
            "numpy_vs_torch": float(np.median(torch_us) / np.median(numpy_us)),
            "torch_edge_total_median_us": torch_node["total"]["median_us"],
            "torch_edge_actor_median_us": torch_node["actor"]["median_us"],
            "numpy_edge_actor_median_us": stages["actor"]["median_us"],
            "torch_edge_total_p999_us": torch_node["total"]["p999_us"],
        })
    return report
