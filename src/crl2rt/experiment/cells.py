"""One experiment cell and the presets that enumerate them.

A cell is (condition, agent, mode, seed): agent a classical controller (pid, apid, mrac) run
``classical`` (alone) or ``crl2rt`` (interleaved with the learned actor), or an off-the-shelf
agent (td3, sac from stable-baselines3) run ``rl`` on the Gymnasium environment. Every cell is
one single life of ``steps`` control steps (a damage event is counted and the life restarts).
``run_cell`` returns the cell's row (of results.csv) and its curve (mean cost per ``CURVE_BIN``
steps); ``save_cell`` writes them to the cell's directory (``curve.npy``, ``summary.json``); a
directory with a summary of the same spec and config hash is a finished cell. The hash leaves
out the config sections the cell's mode never reads (``UNREAD``): a composer sweep re-runs the
CRL2RT cells and reuses the controllers alone.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from crl2rt.paper import CONDITIONS, MATRIX_CONTROLLERS

RL_AGENTS = ("td3", "sac")
CURVE_BIN = 500  # steps per point of the cost-over-training curve
# config sections a mode's run never reads (no learner alone; SB3 has its own): changing them
# leaves that mode's finished cells valid
UNREAD = {"classical": ("learner", "composer", "runner"), "rl": ("learner", "composer"), "crl2rt": ()}


@dataclass(frozen=True)
class Cell:
    condition: str
    agent: str  # pid | apid | mrac | td3 | sac
    mode: str  # classical | crl2rt | rl
    seed: int
    steps: int
    overrides: tuple[tuple[str, Any], ...] = ()

    @property
    def name(self) -> str:
        return f"{self.condition}-{self.agent}-{self.mode}-s{self.seed}"

    def config(self):
        """The effective config of the cell: defaults, the condition, overrides, seed, and its
        classical controller as ``edge.controller``."""
        from crl2rt.config import load_config

        cfg = load_config(condition=self.condition, overrides=dict(self.overrides)).replace(seed=self.seed)
        return cfg if self.mode == "rl" else cfg.for_controller(self.agent)

    def resume_hash(self) -> str:
        """Hash of the effective config without the sections this cell's mode never reads."""
        return self.config().hash(without=UNREAD[self.mode])


@dataclass(frozen=True)
class Preset:
    steps: int
    rl_steps: int
    rl_conditions: tuple[str, ...]
    overrides: tuple[tuple[str, Any], ...] = field(default=())
    about: str = ""


PRESETS = {
    # about 15 minutes on 2 cores: every Table 11 cell, the RL agents on one condition
    "quick": Preset(20_000, 20_000, ("load1-60hz",),
                    about="20 000 steps per cell; TD3/SAC on load1-60hz"),
    # the paper's 450 000-step single life; the learner at one update per 8 control steps
    # (the asynchronous cloud's rate on this machine) so that the matrix fits about an hour,
    # and composer segments of 8 000 steps: 1 000 gradient steps each, as in quick
    "paper": Preset(450_000, 450_000, ("load1-60hz",),
                    (("runner.updates_per_step", 0.125), ("composer.segment_steps", 8000)),
                    about="450 000 steps per cell, 1 learner update per 8 steps (TD3/SAC too), "
                    "segments of 1 000 updates, TD3/SAC on load1-60hz"),
    # seconds: for tests and a first look
    "smoke": Preset(2_000, 1_000, ("load1-60hz",), about="2 000 steps per cell"),
}


def cells_for(preset: str, seeds=(0,), conditions=CONDITIONS, controllers=MATRIX_CONTROLLERS,
              rl_agents=RL_AGENTS, steps: int | None = None,
              overrides: tuple[tuple[str, Any], ...] = ()) -> list[Cell]:
    """The preset's cells; ``overrides`` (config key, value) apply after the preset's own."""
    p = PRESETS[preset]
    n = steps or p.steps
    spec = tuple(dict((*p.overrides, *overrides)).items())
    cells = [Cell(c, k, mode, s, n, spec) for s in seeds for c in conditions
             for k in controllers for mode in ("classical", "crl2rt")]
    rl_n = min(steps, p.rl_steps) if steps else p.rl_steps
    rl_conditions = [c for c in p.rl_conditions if c in conditions]
    cells += [Cell(c, a, "rl", s, rl_n, spec) for s in seeds for c in rl_conditions
              for a in rl_agents]
    return cells


def _curve(costs: np.ndarray) -> np.ndarray:
    n = len(costs) // CURVE_BIN * CURVE_BIN
    return costs[:n].reshape(-1, CURVE_BIN).mean(axis=1) if n else costs[:1].copy()


def run_cell(cell: Cell, progress=None) -> tuple[dict[str, Any], np.ndarray]:
    """Run one cell: its row and its cost curve. ``progress(n)`` every 1000 steps."""
    started = time.perf_counter()
    cfg = cell.config()
    branches: dict[str, int] = {}
    guard: dict[str, Any] = {}
    exponent = None
    if cell.mode == "rl":
        from crl2rt.experiment.sb3 import run_sb3

        costs, damage, updates = run_sb3(cell.agent, cfg, cell.steps, cell.seed, progress)
    elif cell.mode == "classical":  # the fast path, equal to the cores' (tests/drivers/)
        from crl2rt.drivers.classical import run_classical

        alone = run_classical(cfg, cell.agent, cell.steps, progress=progress)
        costs, damage, updates = alone.costs, alone.damage_events, 0
    else:
        from crl2rt.drivers import inprocess

        log = inprocess.run(cfg, cell.agent, cell.steps, pacing="sync", device="cpu",
                            progress=(lambda n, _info: progress(n)) if progress else None)
        costs, damage, updates = log.costs, log.damage_events, log.updates
        branches = log.learner.get("branches", {})
        exponent = log.learner.get("level_exponent")
        guard = log.edge["guard"]
    row = {"cell": cell.name, "condition": cell.condition, "controller": cell.agent,
           "mode": cell.mode, "seed": cell.seed, "steps": len(costs),
           "cost_last_quarter": float(np.mean(costs[-max(1, len(costs) // 4) :])),
           "cost_mean": float(np.mean(costs)), "damage_events": int(damage), "updates": int(updates),
           "wall_s": time.perf_counter() - started, "config_hash": cfg.hash()}
    if branches:  # results.json only: how often each composer branch was taken, the level's p
        row["composer_branches"] = dict(sorted(branches.items()))
        row["level_exponent"] = exponent
    if cell.mode == "crl2rt":  # how often the guard fell back to the classical controller alone
        row["guard"] = {"trips": guard["trips_total"], "regressions": guard["regressions"],
                        "audits": guard["audits"], "held_fraction": guard["held_steps"] / len(costs),
                        # the step and tier (0 fast, 1 no-regression) of each of the first trips
                        "trip_steps": [[t["step"], t["tier"]] for t in guard["trips"]]}
    return row, _curve(np.asarray(costs))


def save_cell(cell: Cell, row: dict[str, Any], curve: np.ndarray, cells_dir: str | Path) -> None:
    """Write the cell's directory (the summary last: its presence marks the cell finished)."""
    out = Path(cells_dir) / cell.name
    out.mkdir(parents=True, exist_ok=True)
    np.save(out / "curve.npy", curve)
    tmp = out / "summary.json.tmp"
    saved = {**row, "cell_spec": asdict(cell), "resume_hash": cell.resume_hash()}
    tmp.write_text(json.dumps(saved, indent=2) + "\n")
    tmp.replace(out / "summary.json")


def load_curve(cell_name: str, cells_dir: str | Path) -> np.ndarray:
    return np.load(Path(cells_dir) / cell_name / "curve.npy")


def finished(cell: Cell, out_dir: str | Path) -> dict[str, Any] | None:
    """The row of a finished cell with the same spec and effective config (the sections its mode
    reads), or None."""
    path = Path(out_dir) / cell.name / "summary.json"
    if not path.exists():
        return None
    try:
        saved = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None
    spec, resume = saved.pop("cell_spec", None), saved.pop("resume_hash", None)
    if spec is None or spec["steps"] != cell.steps:
        return None  # another preset's cell under the same name: run it again
    if resume != cell.resume_hash():
        return None  # another effective config in the sections this mode reads: run it again
    return saved
