"""What ε_TICP and a zero actor cost the classical controller alone (docs/learning.md tables).

Per condition and controller: the controller with its action perturbed by ε_TICP on every
step but one in 1 001 (a zero residual actor in force, 1 000 classical slots a cycle: ε_TICP
needs weights in force), for each ε and form; then the PID on the even steps with a zero actor
on the odd ones (direct mode, no ε), and the spread of the PID's own actions. The guard off
throughout. Cost: mean over the second half of the run.

    .venv/bin/python scripts/ticp_floor.py [--steps 8000]
"""

from __future__ import annotations

import argparse

import numpy as np

from crl2rt.config import load_config
from crl2rt.control.actor import ActorWeights
from crl2rt.drivers.classical import advance
from crl2rt.edge.node import EdgeNode
from crl2rt.plant.simulator import Plant
from crl2rt.protocol.rows import COST


def run(cfg, controller: str, steps: int, zero_actor: bool = False) -> tuple[float, np.ndarray]:
    plant, node = Plant(cfg), EdgeNode(cfg, controller=controller)
    if zero_actor:
        node.active = ActorWeights(tuple(np.zeros((o, i), np.float32) for i, o, _ in node.shape),
                                   tuple(np.zeros(o, np.float32) for _, o, _ in node.shape),
                                   tuple(a for *_, a in node.shape))
    phi = plant.reset()
    node.reset(phi)
    costs, actions = np.empty(steps), np.empty((steps, 4))
    for k in range(steps):
        actions[k] = node.step(k, phi, 0.0)
        costs[k] = node.transition[COST]
        phi = advance(plant, node, actions[k], k)
    return float(costs[steps // 2:].mean()), actions


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=8000)
    steps = parser.parse_args().steps
    for mode in ("additive", "relative"):
        for cond in ("load1-20hz", "load1-60hz"):
            for ctl in ("pid", "mrac"):
                cells = []
                for eps in (0.0, 0.05, 0.1, 0.3):
                    cfg = load_config(condition=cond, overrides={
                        "edge.ticp": eps, "edge.ticp_mode": mode, "edge.classical_steps": 1000,
                        "edge.guard_window_steps": 0})
                    cells.append(f"ε={eps}: {run(cfg, ctl, steps, zero_actor=True)[0]:.4f}")
                print(f"{mode:8s} {cond} {ctl:4s} " + "  ".join(cells), flush=True)
    for cond in ("load1-20hz", "load1-60hz"):
        cfg = load_config(condition=cond, overrides={"edge.ticp": 0.0, "edge.actor_mode": "direct",
                                                     "edge.shield_deg": 0.0,
                                                     "edge.guard_window_steps": 0})
        cost, actions = run(cfg, "pid", steps, zero_actor=True)
        print(f"{cond} PID on even steps, zero actor on odd: {cost:.4f}; "
              f"PID action std {actions[::2].std():.3f}")


if __name__ == "__main__":
    main()
