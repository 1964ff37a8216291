"""Closed loop of one classical controller alone on the simulated plant, in process.

Per step k: the sensor reading phi_k and the reference r_k give the cost (Eq. 17); the
controller acts with (r_k, r_{k+1}, phi_k); the plant integrates one dt. A damage event
(|E| > 90 deg) is counted and the single life restarts: plant at rest, controller and CPG reset.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from crl2rt.config import Config
from crl2rt.control.controllers import make_controller
from crl2rt.control.cost import damage_limit_rad, is_damage, tracking_cost
from crl2rt.control.cpg import CPG
from crl2rt.plant.simulator import Plant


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


def run_classical(cfg: Config, controller: str, steps: int, integrator: str | None = None,
                  progress=None) -> ClassicalRun:
    """Run ``controller`` alone for ``steps`` plant steps; ``progress(n)`` is called every 1000."""
    plant = Plant(cfg, integrator)
    ctrl = make_controller(controller, cfg.controllers)
    cpg = CPG(cfg)
    dt = cfg.sim.dt
    scale = cfg.task.cost_scale
    limit = damage_limit_rad(cfg.task.damage_deg)
    costs = np.empty(steps)
    action = np.zeros(4)
    phi = plant.reset()
    damage = 0
    for k in range(steps):
        ref = cpg.current
        costs[k] = tracking_cost(ref, phi, scale)
        if is_damage(ref, phi, limit):
            damage += 1
            phi = plant.reset()
            ctrl.reset()
            cpg.reset()
            ref = cpg.current
        ctrl.act(ref, cpg.next, phi, dt, action)
        phi = plant.step(action)
        cpg.advance()
        if progress is not None and (k + 1) % 1000 == 0:
            progress(1000)
    if progress is not None and steps % 1000:
        progress(steps % 1000)
    return ClassicalRun(cfg.condition.name, controller, costs, damage)
