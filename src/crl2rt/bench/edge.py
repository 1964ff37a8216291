"""``crl2rt bench edge``: the edge's per-reading path through its role core, in process.

The edge role core (roles/edge.py: paper schedule, weights installed, error shield off so
that every actor slot runs the actor) runs against the plant role core (fast integrator,
lockstep) and a cloud peer that only completes the handshake, over no wire: for each SENSOR
datagram the bench times, as the UDP driver does, from the bytes in hand to the bytes the
core queued (the ACTION, and every fourth reading the TRANSITIONS batch its row closed). That
is the ``total`` stage; the others are the core's and the node's own stage timing, on as in
the deployed edge. The baselines, measured in the same run: the NumPy actor's inference alone
in a tight loop, in blocks of ``BLOCK_INFERENCES`` between every ``BLOCK`` readings of the
path, so that both are sampled at the same machine speed (these VMs change speed by up to 2x
within seconds; ``path_vs_actor`` = path median / inference median; the tail,
``path_p999_vs_median``); and the same weights evaluated by eager PyTorch (tensor from the
NumPy state, forward under ``no_grad``, back to NumPy), alone and inside the same path.
Without torch installed the torch baseline is skipped.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from crl2rt.config import load_config
from crl2rt.control.actor import ActorWeights, NumpyActor, decode_blob, encode_blob, xavier_weights
from crl2rt.drivers.inprocess import ADDRESS, CLOUD, EDGE, PLANT
from crl2rt.edge.hygiene import realtime_loop
from crl2rt.roles.core import RoleCore
from crl2rt.roles.edge import EdgeCore
from crl2rt.roles.links import Links
from crl2rt.roles.plant import PlantCore

PAPER_SLOWEST_US = 395.0  # the paper's slowest cycle, Table 7 (2534 Hz)
TARGETS = {"path_vs_actor": 3.0, "path_p999_vs_median": 3.0, "numpy_vs_torch": 4.0}
BLOCK = 2000  # readings of the path between two blocks of the baseline's inferences
BLOCK_INFERENCES = 500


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


class HandshakeOnly(RoleCore):
    """A cloud peer that completes the handshake and takes what the edge sends, unread."""

    def __init__(self, links: Links) -> None:
        self.links = links
        self.received = 0

    def get_timer(self) -> float | None:
        return self.links.hello_timer()

    def handle_timer(self, now: float) -> None:
        self.links.say_hello(now)

    def _on_message(self, link, header, payload, now: float) -> None:
        self.received += 1

    def _after(self, now: float) -> None:
        pass


def _path(cfg, blob: bytes, steps: int, actor=None, progress=None, between=None) -> EdgeCore:
    """``steps`` readings through a fresh edge core; its telemetry holds the path's stages.
    ``between()`` runs untimed after every ``BLOCK`` readings."""
    h = cfg.hash()

    def links(role: str, *peers: str, paced: bool = True) -> Links:
        return Links(role, h, {p: ADDRESS[p] for p in peers}, pacing="lockstep" if paced else None)

    clock = time.perf_counter_ns
    plant = PlantCore(cfg, links("plant", "edge"), "lockstep", steps)
    # the cloud's watchdogs off: this peer never sends weights or heartbeats
    edge = EdgeCore(cfg, links("edge", "plant", "cloud"), "lockstep", cloud_timeout_s=1e12,
                    weights_max_age_s=0.0, clock_ns=clock)
    if actor is not None:
        edge.node.actor = actor
    edge.node.offer_weights(blob, 1)
    cores = {PLANT: plant, EDGE: edge, CLOUD: HandshakeOnly(links("cloud", "edge", paced=False))}
    queue = []
    for address_, core in cores.items():
        core.handle_timer(0.0)
        queue += [(d, address_, to) for d, to in core.links.take_datagrams()]
    shown = readings = 0
    with realtime_loop(cfg.edge.gc_freeze):
        while queue and not plant.finished:
            data, src, dst = queue.pop(0)
            now = plant.k * cfg.sim.dt  # the plant's time, as lockstep paces it
            core = cores[dst]
            t0 = clock()
            core.receive_datagram(data, src, now)
            t1 = clock()
            out = core.links.take_datagrams()
            if dst == EDGE and src == PLANT:
                edge.record_path(t0, t1, clock())
                readings += 1
                if between is not None and readings % BLOCK == 0:
                    between()
            queue += [(d, dst, to) for d, to in out]
            if progress is not None and plant.k - shown >= 5000:
                progress(plant.k - shown)
                shown = plant.k
    return edge


def _infer_us(actor, weights: ActorWeights, states: np.ndarray) -> np.ndarray:
    with realtime_loop():
        return _timed_inferences(actor, weights, states)


def _timed_inferences(actor, weights: ActorWeights, states: np.ndarray) -> np.ndarray:
    """µs of each inference, one per state (inside the caller's realtime loop)."""
    clock = time.perf_counter_ns
    out = np.zeros(4)
    times = np.empty(len(states))
    for i, s in enumerate(states):
        t0 = clock()
        actor.infer(weights, s, out)
        times[i] = clock() - t0
    return times * 1e-3


def _take_applied_us(node, calls: int) -> float:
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


def path_config(condition: str = "load1-60hz", controller: str = "pid"):
    """The bench's config: the shield off, so every actor slot runs the actor (a random actor
    would be shielded often); the guard on, so its step is timed, but with margins neither tier
    trips at and no audits, so the actor acts on every actor slot."""
    return load_config(condition=condition).replace(**{"edge.controller": controller,
                                                       "edge.shield_deg": 0.0,
                                                       "edge.guard_margin": 100.0,
                                                       "edge.guard_regress_margin": 100.0,
                                                       "edge.guard_audit_every_steps": 0})


def run(steps: int = 40_000, condition: str = "load1-60hz", controller: str = "pid",
        infer_calls: int = 20_000, progress=None) -> dict[str, Any]:
    cfg = path_config(condition, controller)
    shape = cfg.network.actor_shape(cfg.task.state_dim)
    blob = encode_blob(*xavier_weights(shape, cfg.seed))
    _path(cfg, blob, 200)  # compile the kernels before timing
    weights = decode_blob(blob, shape)
    states = np.random.default_rng(0).uniform(-1, 1, (infer_calls, cfg.task.state_dim))
    reference, blocks = NumpyActor(shape), []

    def baseline_block() -> None:  # the NumPy actor alone, at the path's machine speed
        k = len(blocks) * BLOCK_INFERENCES % len(states)
        blocks.append(_timed_inferences(reference, weights, states[k:k + BLOCK_INFERENCES]))

    edge = _path(cfg, blob, steps, progress=progress, between=baseline_block)
    node = edge.node
    stages = {k: v for k, v in node.telemetry.summary().items() if v["count"] > 0}
    numpy_us = np.concatenate(blocks) if blocks else _infer_us(reference, weights, states)
    path = stages["total"]
    numpy_median = float(np.median(numpy_us))
    counters = vars(node.counters).copy()  # before take_applied is timed on the same node
    report: dict[str, Any] = {
        "condition": condition, "controller": controller, "steps": steps,
        "network": [list(layer) for layer in node.shape],
        "stages": stages,
        "total_median_us": path["median_us"], "total_p99_us": path["p99_us"],
        "total_p999_us": path["p999_us"], "total_max_us": path["max_us"],
        "slowest_control_hz": path["slowest_control_hz"],
        "vs_paper_slowest": PAPER_SLOWEST_US / path["p999_us"],
        "numpy_infer_us": numpy_median,
        "numpy_infer_p99_us": float(np.percentile(numpy_us, 99)),
        "path_vs_actor": path["median_us"] / numpy_median,
        "path_p999_vs_median": path["p999_us"] / path["median_us"],
        "take_applied_us": _take_applied_us(node, infer_calls),
        "torch_infer_us": None, "numpy_vs_torch": None, "torch_edge_total_median_us": None,
        "counters": counters, "targets": TARGETS,
    }
    if _torch_available():
        torch_actor = TorchActor(weights)
        torch_us = _infer_us(torch_actor, weights, states)
        beside = _infer_us(reference, weights, states)  # NumPy again, at the same speed
        torch_path = _path(cfg, blob, min(steps, 10_000), torch_actor).node.telemetry.summary()
        report.update({
            "torch_infer_us": float(np.median(torch_us)),
            "torch_infer_p99_us": float(np.percentile(torch_us, 99)),
            "numpy_vs_torch": float(np.median(torch_us) / np.median(beside)),
            "torch_edge_total_median_us": torch_path["total"]["median_us"],
            "torch_edge_actor_median_us": torch_path["actor"]["median_us"],
            "numpy_edge_actor_median_us": stages["actor"]["median_us"],
            "torch_edge_total_p999_us": torch_path["total"]["p999_us"],
        })
    return report
