"""Results files, the Table 11 analog with the paper beside it, the RL table, the figures."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from crl2rt.experiment import tables
from crl2rt.experiment.cells import Cell, run_cell, save_cell
from crl2rt.paper import TABLE11


def _row(condition, controller, mode, cost, damage=0, seed=0):
    return {"cell": f"{condition}-{controller}-{mode}-s{seed}", "condition": condition,
            "controller": controller, "mode": mode, "seed": seed, "steps": 1000,
            "cost_last_quarter": cost, "cost_mean": cost, "damage_events": damage, "updates": 0,
            "wall_s": 1.0}


def test_table11_improvement_and_the_targets_rule():
    pa, pb = TABLE11["pid"]["load1-60hz"]
    paper_imp = (pa - pb) / pa
    rows = [_row("load1-60hz", "pid", "classical", 0.2), _row("load1-60hz", "pid", "crl2rt", 0.05),
            _row("load1-20hz", "pid", "classical", 0.02), _row("load1-20hz", "pid", "crl2rt", 0.03),
            _row("load1-40hz", "pid", "classical", 0.1), _row("load1-40hz", "pid", "crl2rt", 0.01, damage=1)]
    md, rec = tables.table11(rows)
    by = {r["condition"]: r for r in rec}
    assert by["load1-60hz"]["improvement"] == pytest.approx(0.75)
    assert by["load1-60hz"]["paper_improvement"] == pytest.approx(paper_imp)
    assert by["load1-60hz"]["target_met"]  # 75 % beats the paper's 52 %
    assert not by["load1-20hz"]["target_met"]  # worse than the classical at 20 Hz
    assert not by["load1-40hz"]["target_met"]  # a damage event fails the cell
    assert "+75.0 %" in md and f"{pa:.4f}" in md


def test_seeds_are_averaged():
    rows = [_row("load2-40hz", "mrac", "classical", 0.1, seed=s) for s in (0, 1)]
    rows += [_row("load2-40hz", "mrac", "crl2rt", c, seed=s) for s, c in ((0, 0.04), (1, 0.06))]
    _, rec = tables.table11(rows)
    assert rec[0]["crl2rt"] == pytest.approx(0.05) and rec[0]["seeds"] == 2


def test_mrac_paper_is_compared_with_the_papers_mrac_row():
    rows = [_row("load1-40hz", k, mode, c) for k in ("mrac", "mrac-paper")
            for mode, c in (("classical", 0.08), ("crl2rt", 0.06))]
    md, rec = tables.table11(rows)
    by = {r["controller"]: r for r in rec}
    assert list(by) == ["mrac", "mrac-paper"]  # its own row, after mrac's
    assert by["mrac-paper"]["paper_improvement"] == by["mrac"]["paper_improvement"]
    pa, pb = TABLE11["mrac"]["load1-40hz"]
    assert by["mrac-paper"]["paper_improvement"] == pytest.approx((pa - pb) / pa)
    assert "| MRAC-PAPER | load1-40hz |" in md


def test_lives_table_ratio_bound_and_spread_over_seeds():
    guard = {"trips": 3, "regressions": 2, "audits": 1, "held_fraction": 0.4}
    rows = [_row("load1-60hz", "pid", "classical", c, seed=s) for s, c in ((0, 0.2), (1, 0.5))]
    rows += [dict(_row("load1-60hz", "pid", "crl2rt", 0.05, seed=0), guard=guard),
             _row("load1-60hz", "pid", "crl2rt", 0.51, seed=1)]  # exactly 1.02: within
    rows += [_row("load1-20hz", "apid", "classical", 0.02),
             _row("load1-20hz", "apid", "crl2rt", 0.0206, damage=1),
             _row("load2-20hz", "apid", "crl2rt", 0.01, seed=1)]  # no life alone on seed 1: no pair
    md, rec = tables.lives_table(rows)
    by = {(r["controller"], r["condition"]): r for r in rec}
    assert set(by) == {("pid", "load1-60hz"), ("apid", "load1-20hz")}
    pid = by[("pid", "load1-60hz")]
    assert [v["ratio"] for v in pid["lives"]] == [0.25, 1.02]
    assert pid["mean_improvement"] == pytest.approx(36.5)
    sd = np.std([75.0, -2.0], ddof=1)
    assert pid["sd"] == pytest.approx(sd) and pid["largest_ratio"] == 1.02
    assert by[("apid", "load1-20hz")]["sd"] is None  # one seed: no spread
    # seed 0 with its guard report, seed 1 without one; a cell without seed 1 shows a dash
    assert (f"| PID | load1-60hz | 0.250 · held 40 % · 3 (2) trips · 1 audit | 1.020 | +36.5 % | "
            f"{sd:.1f} | 1.020 |") in md
    assert "| APID | load1-20hz | **1.030** | — | -3.0 % | — | **1.030** |" in md
    assert md.rstrip().endswith(
        "2 of 3 lives within 1.02 of the controller alone (the largest 1.030); 1 damaged the plant; "
        f"standard deviation of the improvement over seeds {sd:.1f} points in the mean over 1 cell.")


def test_lives_table_prints_no_negative_zero():
    rows = [_row("load1-20hz", "pid", "classical", 0.02), _row("load1-20hz", "pid", "crl2rt", 0.0200001)]
    md, _ = tables.lives_table(rows)
    assert "| +0.0 % |" in md and "-0.0" not in md


def test_rl_table_ratio_against_the_best_crl2rt_cell():
    rows = [_row("load1-60hz", "pid", "crl2rt", 0.05), _row("load1-60hz", "mrac", "crl2rt", 0.02),
            _row("load1-60hz", "td3", "rl", 0.2, damage=30)]
    md = tables.rl_table(rows)
    assert "CRL2RT(MRAC) | 0.0200 | 10.0x" in md and "| 30 |" in md


def test_results_files_and_figures_from_real_cells(tmp_path):
    rows = []
    for mode in ("classical",):
        for k in ("pid", "apid"):
            cell = Cell("load1-60hz", k, mode, 0, 1500)
            row, curve = run_cell(cell)
            save_cell(cell, row, curve, tmp_path / "cells")
            rows.append(row)
    tables.write_results(rows, tmp_path, {"preset": "test"})
    saved = json.loads((tmp_path / "results.json").read_text())
    assert saved["meta"]["preset"] == "test" and len(saved["cells"]) == 2
    with open(tmp_path / "results.csv") as f:
        csv_rows = list(csv.DictReader(f))
    assert [r["controller"] for r in csv_rows] == ["pid", "apid"]
    assert set(csv_rows[0]) == set(tables.COLUMNS)
    paths = tables.figures(rows, tmp_path / "cells", tmp_path)
    assert [p.name for p in paths] == ["fig-pid.png", "fig-apid.png"]
    assert all(p.stat().st_size > 10_000 for p in paths)
