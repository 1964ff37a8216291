"""One CRL2RT life segment by segment: what the policy composer saw and what it decided.

Usage: python scripts/composer_trace.py [CONDITION] [CONTROLLER] [SEED] [STEPS] [KEY=VALUE ...]
(default load1-20hz pid 0 450000, with the paper preset's overrides; KEY=VALUE as ``--set``)

Runs the controller alone and inside CRL2RT on the same seed (the same reference) and prints,
per composer segment: the cost of each over the segment, their ratio, the branch the composer
took at the segment's end and the relative Q-bar it judged by against the best so far. This is
how docs/learning.md reads why a 20 Hz cell loses: which segments cost more than the controller
alone, and which branch put those weights there. 450 000 steps take about 4 min here.
"""

from __future__ import annotations

import sys

import numpy as np

from crl2rt.cli.args import overrides as parse_sets
from crl2rt.cloud.learner import Learner
from crl2rt.config import load_config
from crl2rt.experiment.cells import PRESETS
from crl2rt.runtime.runner import run


def main(condition="load1-20hz", controller="pid", seed=0, steps=450_000, sets=()) -> None:
    overrides = dict(PRESETS["paper"].overrides)
    overrides.update(parse_sets(list(sets)))
    cfg = load_config(condition=condition, overrides=overrides).replace(seed=seed)
    learner = Learner(cfg, "cpu")
    decisions = []
    end_segment = learner.composer.end_segment

    def traced(costs, theta_end):
        best = learner.composer.best_q
        d = end_segment(costs, theta_end)
        decisions.append((d.branch, d.stats.q_mean, best))
        return d

    learner.composer.end_segment = traced
    alone = run(cfg, controller, steps, classical_only=True).costs
    crl = run(cfg, controller, steps, learner=learner).costs
    L = cfg.composer.segment_steps
    n = steps // L
    a, c = alone[: n * L].reshape(n, L).mean(1), crl[: n * L].reshape(n, L).mean(1)
    print(f"{condition} {controller} seed {seed}: {steps} steps, segments of {L}")
    print(f"{'seg':>4} {'alone':>8} {'crl2rt':>8} {'ratio':>6}  {'branch at end':<9} "
          f"{'Q-bar':>8} {'best before':>11}")
    for j in range(n):
        branch, q, best = decisions[j] if j < len(decisions) else ("", np.nan, np.nan)
        print(f"{j:4d} {a[j]:8.4f} {c[j]:8.4f} {c[j] / a[j]:6.2f}  {branch:<9} {q:8.4f} {best:11.4f}")
    q4 = steps // 4
    print(f"last quarter: alone {alone[-q4:].mean():.5f} crl2rt {crl[-q4:].mean():.5f} "
          f"({(1 - crl[-q4:].mean() / alone[-q4:].mean()) * 100:+.1f} %)")
    counts = {b: sum(1 for d in decisions if d[0] == b) for b in {d[0] for d in decisions}}
    print("branches:", counts)


if __name__ == "__main__":
    args = sys.argv[1:]
    pos = [a for a in args if "=" not in a]
    main(*pos[:2], *(int(a) for a in pos[2:4]), sets=[a for a in args if "=" in a])
