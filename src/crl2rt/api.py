"""The Python API: load a config, run one condition, run the demo, run the paper's matrix.

Every argument is a keyword with the CLI's name and default, so ``run(condition="load2-40hz")``
cannot be mistaken for a path. What each returns is what the command prints with ``--json``.

    from crl2rt import api
    cfg = api.load(condition="load2-40hz", overrides={"sim.integrator": "radau"})
    log = api.run(condition="load1-60hz", controller="pid", steps=20_000)
    log.cost_last_quarter(), log.summary()["updates"]
    report = api.demo(steps=20_000, out="runs/demo")        # three processes over loopback
    rows = api.matrix(preset="smoke", out="runs/smoke")      # Table 11 cells, resumable
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from crl2rt.config import Config, load_config
from crl2rt.paper import CONDITIONS, MATRIX_CONTROLLERS


def load(*, condition: str = "load1-60hz", config: str | Path | None = None,
         overrides: dict[str, Any] | None = None, controller: str | None = None,
         seed: int | None = None) -> Config:
    """The effective config: ``config`` (default: the shipped one), the condition's overlay,
    dotted ``overrides`` (e.g. ``{"learner.actor_lr": 1e-5}``), the controller in the loop."""
    cfg = load_config(config, condition=condition, overrides=overrides)
    if controller is not None:
        cfg = cfg.for_controller(controller)
    return cfg if seed is None else cfg.replace(seed=seed)


def run(*, condition: str = "load1-60hz", controller: str = "pid", steps: int = 100_000,
        pacing: str = "sync", classical_only: bool = False, seed: int | None = None,
        overrides: dict[str, Any] | None = None, faults: str | None = None, fault_seed: int = 0,
        device: str | None = None, config: str | Path | None = None):
    """``crl2rt run``: the three role cores in one process; a ``RunLog`` (drivers/runlog.py)."""
    from crl2rt.drivers import inprocess
    from crl2rt.protocol.faults import FaultSpec

    cfg = load(condition=condition, config=config, overrides=overrides, controller=controller,
               seed=seed)
    spec = FaultSpec.parse(faults) if faults else None
    return inprocess.run(cfg, controller, steps, pacing=pacing, classical_only=classical_only,
                         device=device, faults=spec, fault_seed=fault_seed)


def demo(*, steps: int = 16_000, out: str | Path = "runs/demo", condition: str = "load1-60hz",
         controller: str = "pid", pacing: str = "sync", sets: Sequence[str] = (),
         faults: str | None = None) -> dict[str, Any]:
    """``crl2rt demo``: the three role processes on 127.0.0.1; the joined report."""
    from crl2rt.ops.demo import run_demo

    return run_demo(steps, Path(out), condition, controller, pacing, list(sets), faults=faults)


def matrix(*, preset: str = "quick", out: str | Path = "runs/experiment",
           seeds: Sequence[int] = (0,), conditions: Sequence[str] = CONDITIONS,
           controllers: Sequence[str] = MATRIX_CONTROLLERS, rl: Sequence[str] = (),
           workers: int | None = None, progress: bool = False) -> list[dict[str, Any]]:
    """``crl2rt experiment``: the cells' rows (finished cells in ``out`` are read back)."""
    from crl2rt.experiment.cells import cells_for
    from crl2rt.experiment.engine import run_matrix

    cells = cells_for(preset, tuple(seeds), tuple(conditions), tuple(controllers), tuple(rl))
    return run_matrix(cells, out, workers, progress=progress)
