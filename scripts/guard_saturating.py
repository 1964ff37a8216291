"""The performance guard on saturating weights and on the classical controller (docs/reliability.md).

Per seed, a real plant and EdgeNode (load1-60hz, PID, the shipped config): 600 classical
steps, then the issue's hostile weights as versions 1-3 (every weight and bias +5, -5, ±9
alternating) and a zero-correction actor as version 4, each offered as soon as the guard has
let go of the one before. Reported: the steps from the first step each version acted to its
trip, the window's relative tracking error against the threshold, and what the guard left
alone. Then the comparison the guard does not make: mean cost on classical slots against
actor slots under the +5 weights with the guard off (the plant low-passes the two), and the
spread of PID's own 200-step windows.

    .venv/bin/python scripts/guard_saturating.py [--seeds 3]
"""

from __future__ import annotations

import argparse

import numpy as np

from crl2rt.config import load_config
from crl2rt.control.actor import constant_blob
from crl2rt.edge.node import EdgeNode
from crl2rt.plant.simulator import Plant
from crl2rt.protocol import rows as tr

KINDS = (5.0, -5.0, "alt", 0.0)


def blob(shape, kind) -> bytes:
    return constant_blob(shape, kind)


class Loop:
    """A node on a plant, one step at a time; damage starts a new life."""

    def __init__(self, cfg) -> None:
        self.node, self.plant = EdgeNode(cfg), Plant(cfg)
        self.phi = self.plant.reset()
        self.node.reset(self.phi)
        self.k = 0
        self.costs, self.sources, self.levels = [], [], []

    def step(self) -> None:
        node = self.node
        self.levels.append(node.cost_scale * np.abs(node.cpg.current).sum())
        action = node.step(self.k, self.phi, 0.0)
        self.costs.append(node.transition[tr.COST])
        self.sources.append(int(node.transition[tr.SOURCE]))
        if node.transition[tr.DAMAGE]:
            self.phi = self.plant.reset()
            node.reset(self.phi, self.k + 1)
        else:
            self.phi = self.plant.step(action)
        self.k += 1


def sequence(cfg) -> list[dict]:
    loop = Loop(cfg)
    node = loop.node
    for _ in range(600):
        loop.step()
    out = []
    for version, kind in enumerate(KINDS, 1):
        node.offer_weights(blob(node.shape, kind), version)
        while node.mode != "interleaved":
            loop.step()
        acted, trips = loop.k, node.counters.guard_trips
        while node.counters.guard_trips == trips and loop.k - acted < 4000:
            loop.step()
        trip = node.report()["guard"]["trips"][-1] if node.counters.guard_trips > trips else None
        out.append({"kind": kind, "version": version,
                    "steps_to_trip": loop.k - acted if trip else None,
                    "ratio": trip["ratio"] if trip else None,
                    "threshold": trip["threshold"] if trip else node.guard.threshold})
    return out


def slots(cfg) -> tuple[float, float, float, float]:
    """Cost on classical and actor slots, steps 1000-3000 after +5 weights, the guard off."""
    loop = Loop(cfg.replace(**{"edge.guard_window_steps": 0}))
    for _ in range(1000):
        loop.step()
    loop.node.offer_weights(blob(loop.node.shape, 5.0), 1)
    for _ in range(2000):
        loop.step()
    c, s = np.array(loop.costs[1001:]), np.array(loop.sources[1000:-1])  # c_{k+1} after a_k
    before = float(np.mean(loop.costs[:1000]))
    return before, float(np.mean(loop.costs[1000:])), float(c[s == 0].mean()), float(c[s != 0].mean())


def pid_windows(cfg, steps: int = 8000, window: int = 200) -> tuple[float, float, float, float]:
    loop = Loop(cfg.replace(**{"edge.actor_steps": 0}))
    for _ in range(steps):
        loop.step()
    c, lv = np.array(loop.costs), np.array(loop.levels)
    r = [c[i : i + window].sum() / lv[i : i + window].sum() for i in range(0, steps, window)]
    m = [c[i : i + window].mean() for i in range(0, steps, window)]
    return min(r), max(r), min(m), max(m)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    args = ap.parse_args()
    base = load_config(condition="load1-60hz")
    for seed in range(args.seeds):
        cfg = base.replace(seed=seed)
        for r in sequence(cfg):
            ratio = f"{r['ratio']:.3f}" if r["ratio"] is not None else "-"
            print(f"seed {seed} v{r['version']} {r['kind']!s:>4}: steps to trip {r['steps_to_trip']}, "
                  f"window R {ratio}, threshold {r['threshold']:.3f}")
        before, after, classical, actor = slots(cfg)
        print(f"seed {seed} +5, guard off: cost {before:.4f} -> {after:.4f}; "
              f"after classical slots {classical:.4f}, after actor slots {actor:.4f}")
        lo, hi, mlo, mhi = pid_windows(cfg)
        print(f"seed {seed} PID alone, 200-step windows: R {lo:.3f}-{hi:.3f}, mean cost {mlo:.3f}-{mhi:.3f}")


if __name__ == "__main__":
    main()
