"""How much of a segment's cost is the luck of its reference, for a controller alone.

Usage: python scripts/level_luck.py [STEPS] [CONDITION:CONTROLLER ...]
(default 450000 steps, seed 0, and six cells across conditions and controllers; --seed N)

Runs each controller alone, as the composer would see it: per step the cost and the reference's
level (lambda sum |r_k|, the cost of not tracking at all). Cuts the life into segments of the
paper preset's 8 000 steps and prints, per cell, the level exponent p that the learner would fit
(cloud/difficulty.py, on the same rows) and the segment-to-segment spread of the cost judged
three ways: raw, divided by the level (p = 1, the linear rule) and divided by level^p. The
spread is taken around a smooth trend (a degree-6 polynomial over the life), so an adaptive
controller's drift does not count as luck. A controller alone is the same policy in every
segment, so what spread is left is what the reference's draws alone do to the composer's
comparison. Each 450 000-step cell takes about a minute here.
"""

from __future__ import annotations

import argparse

import numpy as np

from crl2rt.cloud.difficulty import LevelExponent, RowLevel
from crl2rt.config import load_config
from crl2rt.drivers.classical import advance
from crl2rt.edge.node import EdgeNode
from crl2rt.plant.simulator import Plant
from crl2rt.protocol import rows as tr

CELLS = ("load1-20hz:pid", "load1-60hz:pid", "load2-40hz:pid", "load1-40hz:apid",
         "load2-60hz:apid", "load2-20hz:mrac")
SEGMENT = 8000


def costs_and_levels(condition: str, controller: str, steps: int, seed: int):
    cfg = load_config(condition=condition).replace(seed=seed)
    plant, node = Plant(cfg), EdgeNode(cfg, controller=controller, classical_only=True)
    row_level, fit = RowLevel(cfg), LevelExponent.for_config(cfg)  # as the learner reads rows
    cost, level = np.empty(steps), np.empty(steps)
    row = node.transition
    phi = plant.reset()
    node.reset(phi)
    for k in range(steps):
        action = node.step(k, phi, k * cfg.sim.dt)
        cost[k], level[k] = row[tr.COST], row_level(row)
        fit.add(cost[k], level[k])
        phi = advance(plant, node, action, k)
    return cost, level, fit.value


def luck(values: np.ndarray) -> float:
    """Spread of log values around a degree-6 trend over the life, in %."""
    j = np.arange(len(values))
    logs = np.log(values)
    return float(np.std(logs - np.polyval(np.polyfit(j, logs, 6), j)) * 100)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("steps", nargs="?", type=int, default=450_000)
    ap.add_argument("cells", nargs="*", default=list(CELLS), help="CONDITION:CONTROLLER")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    n = args.steps // SEGMENT
    if n < 8:
        ap.error(f"steps={args.steps}: need at least 8 segments of {SEGMENT} steps")
    print(f"controllers alone, seed {args.seed}, {args.steps} steps, segments of {SEGMENT}")
    print("| cell | fitted p | raw | cost / level | cost / level^p |")
    print("|---|---|---|---|---|")
    for spec in args.cells:
        condition, controller = spec.split(":")
        cost, level, p = costs_and_levels(condition, controller, n * SEGMENT, args.seed)
        c, lv = cost.reshape(n, SEGMENT).mean(1), level.reshape(n, SEGMENT).mean(1)
        print(f"| {controller.upper()} {condition} | {p:.2f} | {luck(c):.2f} % | {luck(c / lv):.2f} % "
              f"| {luck(c / lv ** p):.2f} % |", flush=True)


if __name__ == "__main__":
    main()
