"""Cells and presets: the matrix the issue asks for, runs that write what they say, resume keys."""

from __future__ import annotations

import json

import numpy as np
import pytest

from crl2rt.config import load_config
from crl2rt.experiment.cells import CURVE_BIN, PRESETS, Cell, cells_for, finished, run_cell, save_cell
from crl2rt.paper import CONDITIONS, MATRIX_CONTROLLERS


def test_the_quick_matrix_is_every_table11_cell_both_ways_plus_the_rl_agents():
    cells = cells_for("quick", seeds=[0, 1])
    table = [c for c in cells if c.mode != "rl"]
    assert len(table) == len(CONDITIONS) * len(MATRIX_CONTROLLERS) * 2 * 2
    assert {(c.condition, c.agent, c.mode) for c in table} == {
        (c, k, m) for c in CONDITIONS for k in MATRIX_CONTROLLERS for m in ("classical", "crl2rt")}
    rl = [c for c in cells if c.mode == "rl"]
    assert {c.agent for c in rl} == {"td3", "sac"} and all(c.steps == PRESETS["quick"].rl_steps for c in rl)
    assert len({c.name for c in cells}) == len(cells)


def test_the_paper_preset_runs_the_papers_450000_steps():
    assert all(c.steps == 450_000 for c in cells_for("paper"))


def test_overrides_join_the_presets_own_and_the_users_value_wins():
    cells = cells_for("paper", overrides=(("composer.segment_steps", 2000), ("learner.actor_lr", 1e-6)))
    assert dict(cells[0].overrides) == {"runner.updates_per_step": 0.125,
                                        "composer.segment_steps": 2000, "learner.actor_lr": 1e-6}
    assert cells_for("paper")[0].overrides == PRESETS["paper"].overrides  # old runs still resume


def test_a_classical_cell_runs_and_its_summary_marks_it_finished(tmp_path):
    cell = Cell("load1-60hz", "pid", "classical", 0, 2 * CURVE_BIN)
    row, curve = run_cell(cell)
    assert row["steps"] == cell.steps and row["damage_events"] == 0 and row["updates"] == 0
    assert curve.shape == (2,) and np.all(curve > 0)
    assert finished(cell, tmp_path) is None
    save_cell(cell, row, curve, tmp_path)
    assert finished(cell, tmp_path)["cost_last_quarter"] == pytest.approx(row["cost_last_quarter"])
    longer = Cell("load1-60hz", "pid", "classical", 0, 3 * CURVE_BIN)
    assert finished(longer, tmp_path) is None  # another spec: not the same cell's result
    summary = tmp_path / cell.name / "summary.json"
    saved = json.loads(summary.read_text())
    assert saved["config_hash"] == cell.config().hash()
    summary.write_text(json.dumps({**saved, "resume_hash": "0" * 16}))
    assert finished(cell, tmp_path) is None  # run under other defaults: run it again


def test_a_composer_change_reruns_crl2rt_cells_and_keeps_the_controller_alone(tmp_path):
    steps = 2 * CURVE_BIN
    before, after = (("composer.abort_margin", 0.25),), (("composer.abort_margin", 0.5),)
    alone = Cell("load1-60hz", "pid", "classical", 0, steps, before)
    row, curve = run_cell(alone)
    save_cell(alone, row, curve, tmp_path)
    reused = finished(Cell("load1-60hz", "pid", "classical", 0, steps, after), tmp_path)
    assert reused is not None and reused["cost_last_quarter"] == row["cost_last_quarter"]
    assert finished(Cell("load1-60hz", "pid", "classical", 0, steps, (("edge.ticp", 0.1),)), tmp_path) is None
    inside = Cell("load1-60hz", "pid", "crl2rt", 0, steps, before)
    save_cell(inside, row, curve, tmp_path)  # the resume check reads only the summary's keys
    assert finished(inside, tmp_path) is not None
    assert finished(Cell("load1-60hz", "pid", "crl2rt", 0, steps, after), tmp_path) is None
    # an override that sets what is now the default is the same cell as no override
    default = (("composer.abort_margin", load_config().composer.abort_margin),)
    save_cell(Cell("load1-60hz", "pid", "crl2rt", 0, steps, default), row, curve, tmp_path)
    assert finished(Cell("load1-60hz", "pid", "crl2rt", 0, steps), tmp_path) is not None


@pytest.mark.slow
def test_crl2rt_and_rl_cells_learn_and_count_updates():
    pytest.importorskip("torch")
    row, _ = run_cell(Cell("load1-60hz", "pid", "crl2rt", 0, 800, (("composer.segment_steps", 200),)))
    assert row["updates"] > 700
    branches = row["composer_branches"]  # every segment end or abort, counted once
    # segments are made of rows under the actor: not the ~60 before the first weights nor the
    # guard's probe of them (a window and its settle, 250 steps)
    assert row["guard"]["trips"] == 0 and 0.0 < row["guard"]["held_fraction"] < 0.5
    assert row["guard"]["trip_steps"] == []
    assert branches["first"] == 1 and sum(branches.values()) >= (800 - 60 - 250) // 200
    assert row["level_exponent"] == 1.0  # 600 steps: the fit needs two groups of 8 holds
    pytest.importorskip("stable_baselines3")
    row, _ = run_cell(Cell("load1-60hz", "td3", "rl", 0, 600))
    assert row["steps"] == 600 and row["updates"] > 0 and np.isfinite(row["cost_last_quarter"])
