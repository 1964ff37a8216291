"""False trips of the guard: each controller's own costs (alone) replayed through the guard as if
an actor had run them, so every trip is a false one (docs/journal/2026-12-17.md, third sitting).

Per setting WINDOW:MARGIN:EVERY:STEPS (the no-regression window and margin, the audit interval
and length): the no-regression trips per controller over 6 conditions x seeds 0-1 and the
fraction of the lives held, and the fast tier's false trips beside; ``--blocks`` prints R per
250-step block of one cell instead, and per 500-step block the hold's amplitude, the cost per
step and R.

    .venv/bin/python scripts/guard_replay.py 2000:0.05:8000:1000 [--steps 20000]
    .venv/bin/python scripts/guard_replay.py --blocks mrac load2-20hz 1
"""

from __future__ import annotations

import argparse

import numpy as np

from crl2rt.config import load_config
from crl2rt.control.cpg import CPG
from crl2rt.drivers.classical import advance
from crl2rt.edge.guard import TRIP, Guard
from crl2rt.edge.node import EdgeNode
from crl2rt.paper import CONDITIONS
from crl2rt.plant.simulator import Plant
from crl2rt.protocol.rows import COST


def alone(controller: str, condition: str, seed: int, steps: int) -> tuple[np.ndarray, ...]:
    """The controller alone: each step's cost, the reference's level λ Σ|r| and its hold's
    amplitude draw."""
    cfg = load_config(condition=condition).for_controller(controller).replace(seed=seed)
    plant, node = Plant(cfg), EdgeNode(cfg, controller=controller, classical_only=True)
    costs, levels, keys = np.empty(steps), np.empty(steps), np.empty(steps, dtype=int)
    phi = plant.reset()
    node.reset(phi)
    for k in range(steps):
        levels[k] = cfg.task.cost_scale * np.abs(node.cpg.current).sum()
        keys[k] = node.cpg.hold_draw
        action = node.step(k, phi, 0.0)
        costs[k] = node.transition[COST]
        phi = advance(plant, node, action, k)
    return costs, levels, keys


def replay(costs, levels, keys, setting: tuple[float, ...]) -> Guard:
    """The guard of the shipped config with this no-regression setting and no learning
    allowance (stricter than shipped: every false trip of the allowance's steps counts), fed the
    costs with the actor in force from step 300 on (a trip: the next version)."""
    e = load_config().edge
    window, margin, every, audit = setting
    g = Guard(e.guard_window_steps, e.guard_settle_steps, e.guard_margin, e.guard_margin_abs,
              e.guard_hold_steps, int(window), margin, int(every), int(audit),
              keys=int(keys.max()) + 1)
    version = 1
    for k, (c, lv, key) in enumerate(zip(costs, levels, keys, strict=True)):
        if g.observe(c, lv, k >= 300, version, k, int(key)) == TRIP:
            version += 1
    return g


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("settings", nargs="*", default=["2000:0.05:8000:1000"])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--blocks", nargs=3, metavar=("CONTROLLER", "CONDITION", "SEED"))
    args = parser.parse_args()
    if args.blocks:
        controller, condition, seed = args.blocks
        costs, levels, keys = alone(controller, condition, int(seed), args.steps)
        r = costs.reshape(-1, 250).sum(1) / levels.reshape(-1, 250).sum(1)
        print(np.round(r / np.median(r), 2).tolist())
        degrees = np.degrees(CPG(load_config(condition=condition)).values)
        for start in range(0, args.steps, 500):  # the hold's draw and the cost per step
            block = slice(start, start + 500)
            print(f"{start:6d} {degrees[keys[start]]:5.1f} deg  cost {costs[block].mean():.5f}"
                  f"  R {costs[block].sum() / levels[block].sum():.4f}")
        return
    lives = {(k, c, s): alone(k, c, s, args.steps)
             for k in ("pid", "apid", "mrac") for c in CONDITIONS for s in (0, 1)}
    for text in args.settings:
        setting = tuple(map(float, text.split(":")))
        trips, fast, held = {}, {}, {}
        for (controller, *_), life in lives.items():
            g = replay(*life, setting)
            trips[controller] = trips.get(controller, 0) + g.regressions
            fast[controller] = fast.get(controller, 0) + g.trips - g.regressions
            held[controller] = held.get(controller, 0) + g.held_steps / args.steps / 12
        print(f"{text}: false trips per 12 lives {trips} (fast tier {fast}), held "
              f"{ {k: round(v, 3) for k, v in held.items()} }", flush=True)


if __name__ == "__main__":
    main()
