"""Closed loop of one classical controller alone on the simulated plant, in process.

The edge node in classical-only mode does the step (the same CPG, cost and controller code
as CRL2RT): per step k the reading phi_k and the reference r_k give the cost (Eq. 17), the
controller acts with (r_k, r_{k+1}, phi_k), the plant integrates one dt. A damage event
(|E| > 90 deg) is counted and the single life restarts: plant at rest, controller and CPG reset.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crl2rt.config import Config
from crl2rt.edge.node import EdgeNode
from crl2rt.plant.simulator import Plant
from crl2rt.protocol.rows import COST, DAMAGE


@dataclass
class ClassicalRun:
    """Per-step costs and counters of one run."""

    condition: str
    controller: str
    costs: np.ndarray
    damage_events: int

    @property
    def steps(self) -> int:
        return len(self.costs)

    def cost_last_quarter(self) -> float:
        """Mean per-step cost over the last quarter of the run (the paper's Table 11 metric)."""
        return float(np.mean(self.costs[-max(1, self.steps // 4) :]))


def advance(plant: Plant, node: EdgeNode, action: np.ndarray, step: int) -> np.ndarray:
    """The next reading: one plant step with ``action``, or, if the node just flagged damage,
    a new life (plant at rest, node reset to start at ``step + 1``)."""
    if node.transition[DAMAGE]:
        phi = plant.reset()
        node.reset(phi, step + 1)
        return phi
    return plant.step(action)


def run_classical(cfg: Config, controller: str, steps: int, integrator: str | None = None,
                  progress=None) -> ClassicalRun:
    """Run ``controller`` alone for ``steps`` plant steps; ``progress(n)`` is called every 1000."""
    plant = Plant(cfg, integrator)
    node = EdgeNode(cfg, controller=controller, classical_only=True)
    costs = np.empty(steps)
    phi = plant.reset()
    node.reset(phi)
    for k in range(steps):
        action = node.step(k, phi, 0.0)
        costs[k] = node.transition[COST]
        phi = advance(plant, node, action, k)
        if progress is not None and (k + 1) % 1000 == 0:
            progress(1000)
    if progress is not None and steps % 1000:
        progress(steps % 1000)
    return ClassicalRun(cfg.condition.name, controller, costs, node.counters.damage)
