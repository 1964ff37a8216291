"""One CRL2RT life segment by segment: what the policy composer saw and what it decided.

Usage: python scripts/composer_trace.py [CONDITION] [CONTROLLER] [SEED] [STEPS] [KEY=VALUE ...]
(default load1-20hz pid 0 450000, with the paper preset's overrides; KEY=VALUE as ``--set``)

Runs the controller alone and inside CRL2RT on the same seed (the same reference) and prints,
per composer segment (cut short where the composer aborted it): the cost of each over the
segment, their ratio, the branch the composer took at the segment's end and the relative Q-bar
it judged by against the best so far. This is
how docs/learning.md reads why a 20 Hz cell loses: which segments cost more than the controller
alone, and which branch put those weights there. 450 000 steps take about 4 min here.
"""

from __future__ import annotations

import sys
from collections import Counter

from crl2rt.cli.args import overrides as parse_sets
from crl2rt.cloud.learner import Learner
from crl2rt.config import load_config
from crl2rt.drivers.inprocess import run
from crl2rt.experiment.cells import PRESETS


def main(condition="load1-20hz", controller="pid", seed=0, steps=450_000, sets=()) -> None:
    overrides = dict(PRESETS["paper"].overrides)
    overrides.update(parse_sets(list(sets)))
    cfg = load_config(condition=condition, overrides=overrides).replace(seed=seed).for_controller(controller)
    learner = Learner(cfg, "cpu")
    comp = learner.composer
    decisions = []  # (rows seen when decided, branch, Q-bar judged, best Q-bar before)

    def traced(method):
        def decide(costs, *theta):
            best = comp.best_q
            d = method(costs, *theta)
            decisions.append((learner.counters.rows, d.branch, d.stats.q_mean, best))
            return d
        return decide

    comp.end_segment, comp.abort_segment = traced(comp.end_segment), traced(comp.abort_segment)
    alone = run(cfg, controller, steps, classical_only=True).costs
    crl = run(cfg, controller, steps, learner=learner).costs
    print(f"{condition} {controller} seed {seed}: {steps} steps, segments of "
          f"{cfg.composer.segment_steps}, abort margin {cfg.composer.abort_margin}")
    print(f"{'from step':>9} {'steps':>6} {'alone':>8} {'crl2rt':>8} {'ratio':>6}  "
          f"{'branch at end':<9} {'Q-bar':>8} {'best before':>11}")
    start = 0
    for end, branch, q, best in decisions:
        a, c = alone[start:end].mean(), crl[start:end].mean()
        print(f"{start:9d} {end - start:6d} {a:8.4f} {c:8.4f} {c / a:6.2f}  {branch:<9} {q:8.4f} "
              f"{best:11.4f}")
        start = end
    q4 = steps // 4
    print(f"last quarter: alone {alone[-q4:].mean():.5f} crl2rt {crl[-q4:].mean():.5f} "
          f"({(1 - crl[-q4:].mean() / alone[-q4:].mean()) * 100:+.1f} %)")
    print("branches:", dict(sorted(Counter(d[1] for d in decisions).items())))


if __name__ == "__main__":
    args = sys.argv[1:]
    pos = [a for a in args if "=" not in a]
    main(*pos[:2], *(int(a) for a in pos[2:4]), sets=[a for a in args if "=" in a])
