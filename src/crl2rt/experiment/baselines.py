"""The classical baselines matrix: PID, APID, MRAC alone on the six operating conditions.

Cells run in a process pool (one per core by default); results carry the paper's Table 11
"Traditional Control" figure beside ours. Ctrl-C stops the workers at once (they ignore SIGINT;
the parent terminates the pool) and propagates KeyboardInterrupt.
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from typing import Any

from crl2rt.config import load_config
from crl2rt.drivers.classical import run_classical
from crl2rt.experiment.pool import interruptible_pool
from crl2rt.paper import CONDITIONS, CONTROLLERS, paper_traditional_cost


@dataclass
class BaselineResult:
    condition: str
    controller: str
    cost: float
    paper_cost: float
    ratio_to_paper: float
    damage_events: int
    steps: int

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def run_cell(condition: str, controller: str, steps: int, integrator: str | None,
             overrides: dict[str, Any]) -> BaselineResult:
    """One (condition, controller) cell."""
    cfg = load_config(condition=condition, overrides=overrides)
    run = run_classical(cfg, controller, steps, integrator)
    paper = paper_traditional_cost(controller, condition)
    cost = run.cost_last_quarter()
    return BaselineResult(condition, controller, cost, paper, cost / paper, run.damage_events,
                          run.steps)


def run_baselines(steps: int, conditions=CONDITIONS, controllers=CONTROLLERS,
                  integrator: str | None = None, overrides: dict[str, Any] | None = None,
                  workers: int | None = None, on_done=None) -> list[BaselineResult]:
    """All cells, in the order of ``conditions`` x ``controllers``; ``on_done(result)`` per cell."""
    cells = [(c, k) for c in conditions for k in controllers]
    workers = workers or min(len(cells), os.cpu_count() or 1)
    jobs = [(c, k, steps, integrator, overrides or {}) for c, k in cells]
    results: dict[tuple[str, str], BaselineResult] = {}
    if workers == 1:
        for job in jobs:
            result = run_cell(*job)
            results[result.condition, result.controller] = result
            if on_done:
                on_done(result)
        return [results[cell] for cell in cells]
    with interruptible_pool(workers) as pool:
        for result in pool.imap_unordered(_run_job, jobs):
            results[result.condition, result.controller] = result
            if on_done:
                on_done(result)
    return [results[cell] for cell in cells]


def _run_job(job: tuple) -> BaselineResult:
    return run_cell(*job)
