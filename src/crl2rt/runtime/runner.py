"""The in-process CRL2RT runner: plant + edge node + learner wired directly, no sockets.

Deterministic for a seed. Per control step k: the edge node chooses the action from the
reading phi_k; its transition row goes to the learner; ``runner.updates_per_step`` learner
updates are due per step (accumulated, so 0.25 means one update every fourth step); every
``runner.publish_every`` updates the actor is exported and offered to the edge, which
installs it in its next classical slot, as the asynchronous system would. A damage event is
counted and the single life restarts (plant at rest, node reset). The classical-only run of
the same seed sees the same reference: the CPG draws depend only on the seed.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from crl2rt.config import Config
from crl2rt.edge.hygiene import realtime_loop
from crl2rt.edge.node import EdgeNode
from crl2rt.plant.simulator import Plant
from crl2rt.protocol import rows as tr
from crl2rt.runtime.classical import advance


@dataclass
class RunLog:
    """Per-step cost, who acted and the weight version in force, plus the run's counters."""

    condition: str
    controller: str
    classical_only: bool
    costs: np.ndarray
    sources: np.ndarray
    versions: np.ndarray
    damage_events: int
    updates: int
    edge: dict[str, Any]
    learner: dict[str, Any]

    @property
    def steps(self) -> int:
        return len(self.costs)

    def cost_last_quarter(self) -> float:
        return float(np.mean(self.costs[-max(1, self.steps // 4) :]))

    def summary(self) -> dict[str, Any]:
        by_source = {name: float(self.costs[self.sources == i].mean()) if np.any(self.sources == i)
                     else None for i, name in enumerate(tr.SOURCE_NAMES)}
        return {"condition": self.condition, "controller": self.controller,
                "classical_only": self.classical_only, "steps": self.steps,
                "cost_last_quarter": self.cost_last_quarter(),
                "cost_mean": float(self.costs.mean()), "cost_by_source": by_source,
                "damage_events": self.damage_events, "updates": self.updates,
                "weights_installed": self.edge["counters"]["installs"],
                "final_weight_version": int(self.versions[-1]) if self.steps else 0,
                "edge": self.edge, "learner": self.learner}

    def save(self, directory: str | Path) -> Path:
        """Write ``steps.npz`` (cost, source, version per step) and ``summary.json``."""
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(out / "steps.npz", cost=self.costs, source=self.sources,
                            version=self.versions)
        (out / "summary.json").write_text(json.dumps(self.summary(), indent=2) + "\n")
        return out


def run(cfg: Config, controller: str, steps: int, *, classical_only: bool = False,
        device: str | None = None, integrator: str | None = None, learner=None,
        progress=None) -> RunLog:
    """Run ``steps`` control steps; ``progress(n, info)`` is called every 1000 steps. The run's
    config names ``controller`` as ``edge.controller`` (what the learner's settings follow)."""
    cfg = cfg.for_controller(controller)
    if learner is not None and learner.cfg.edge.controller != controller:
        raise ValueError(f"the learner was made for {learner.cfg.edge.controller!r}, "
                         f"the run is of {controller!r}")
    plant = Plant(cfg, integrator)
    node = EdgeNode(cfg, classical_only=classical_only)  # cfg names the controller
    if learner is None and not classical_only:
        from crl2rt.cloud.learner import Learner

        learner = Learner(cfg, device)
    utd, publish_every = cfg.runner.updates_per_step, cfg.runner.publish_every
    costs = np.empty(steps)
    sources = np.empty(steps, dtype=np.int8)
    versions = np.empty(steps, dtype=np.int32)
    due = 0.0
    since_publish = 0
    row = node.transition
    phi = plant.reset()
    node.reset(phi)
    with realtime_loop(freeze_gc=False):
        for k in range(steps):
            action = node.step(k, phi, k * cfg.sim.dt)
            costs[k], sources[k], versions[k] = row[tr.COST], row[tr.SOURCE], row[tr.VERSION]
            if learner is not None:
                learner.observe(row)
                due += utd
                while due >= 1.0:
                    due -= 1.0
                    if learner.update():
                        since_publish += 1
                if since_publish >= publish_every:
                    since_publish = 0
                    node.offer_weights(*learner.export())
            phi = advance(plant, node, action, k)
            if progress is not None and (k + 1) % 1000 == 0:
                progress(1000, {"cost": float(costs[k - 999 : k + 1].mean()),
                                "version": node.version, "damage": node.counters.damage})
    learner_info: dict[str, Any] = {}
    if learner is not None:
        c = learner.counters
        learner_info = {"updates": c.updates, "tuples": c.tuples, "segments": c.segments,
                        "exported": c.exported, "branches": learner.branches(),
                        "level_exponent": learner.composer.level_exponent,
                        "device": str(learner.device)}
    return RunLog(cfg.condition.name, controller, classical_only, costs, sources, versions,
                  node.counters.damage, learner.counters.updates if learner else 0,
                  node.report(), learner_info)


def compare(condition: str, controller: str, steps: int, seed: int,
            overrides: dict[str, Any] | None = None) -> dict[str, Any]:
    """The classical controller alone and inside CRL2RT on the same seed (a picklable job)."""
    from crl2rt.config import load_config

    cfg = load_config(condition=condition, overrides=overrides).replace(seed=seed)
    classical = run(cfg, controller, steps, classical_only=True)
    crl2rt = run(cfg, controller, steps, device="cpu")
    return {"condition": condition, "controller": controller, "seed": seed, "steps": steps,
            "classical": classical.cost_last_quarter(), "crl2rt": crl2rt.cost_last_quarter(),
            "damage_events": crl2rt.damage_events}
