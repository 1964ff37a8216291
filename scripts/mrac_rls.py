"""MRAC alone over a long life: its cost, RLS covariance health and b estimate, block by block.

Usage: python scripts/mrac_rls.py [CONDITION] [STEPS] [BLOCK]   (default load1-20hz 200000 5000)

Per block of BLOCK steps: the mean cost, the least eigenvalue of the four wings' covariances P
(it must stay > 0), the range of the identified input gain b (near 0.084 on our plant) and the
number of covariance resets. Before P was updated symmetrically it drifted indefinite after
about 25 000 steps at load1-20hz and the cost burst 10-35x (docs/plant-model.md). 200 000
steps take about 20 s here.
"""

from __future__ import annotations

import sys

import numpy as np

from crl2rt.config import load_config
from crl2rt.drivers.classical import advance
from crl2rt.edge.node import EdgeNode
from crl2rt.plant.simulator import Plant
from crl2rt.protocol.rows import COST


def main(condition: str = "load1-20hz", steps: int = 200_000, block: int = 5_000) -> None:
    cfg = load_config(condition=condition)
    plant, node = Plant(cfg), EdgeNode(cfg, controller="mrac", classical_only=True)
    mrac = node.controller
    cap = 0.9 * mrac.cfg.rls_init_cov * mrac.dim
    phi = plant.reset()
    node.reset(phi)
    costs = np.empty(steps)
    least_eig, b_lo, b_hi, resets = np.inf, np.inf, -np.inf, 0
    trace = np.trace(mrac.cov, axis1=1, axis2=2)
    print(f"MRAC alone, {condition}, {steps} steps, blocks of {block}")
    print(f"{'from step':>9} {'cost':>8} {'least eig P':>12} {'b min':>8} {'b max':>8} {'resets':>6}")
    for k in range(steps):
        phi = advance(plant, node, node.step(k, phi, 0.0), k)
        costs[k] = node.transition[COST]
        new_trace = np.trace(mrac.cov, axis1=1, axis2=2)
        resets += int(np.sum((new_trace >= cap) & (new_trace > 10 * trace)))
        trace = new_trace
        if k % 250 == 249:
            least_eig = min(least_eig, float(np.min(np.linalg.eigvalsh(mrac.cov))))
            b = mrac.theta[:, mrac.order]
            b_lo, b_hi = min(b_lo, float(b.min())), max(b_hi, float(b.max()))
        if k % block == block - 1:
            print(f"{k + 1 - block:9d} {costs[k + 1 - block : k + 1].mean():8.4f} {least_eig:12.3g} "
                  f"{b_lo:8.4f} {b_hi:8.4f} {resets:6d}")
            least_eig, b_lo, b_hi, resets = np.inf, np.inf, -np.inf, 0
    print(f"last quarter cost {costs[-max(1, steps // 4):].mean():.5f}")


if __name__ == "__main__":
    args = sys.argv[1:]
    main(*(args[:1] or ["load1-20hz"]), *(int(a) for a in args[1:3]))
