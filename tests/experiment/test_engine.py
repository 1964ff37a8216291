"""The matrix engines: a local pool that resumes, and Ray (a local instance started here)."""

from __future__ import annotations

import json
import os

import pytest

from crl2rt.errors import Crl2rtError
from crl2rt.experiment.cells import Cell
from crl2rt.experiment.engine import out_dir_lock, run_matrix

CELLS = [Cell(c, k, "classical", 0, 1000) for c in ("load1-20hz", "load2-60hz") for k in ("pid", "mrac")]


def test_local_pool_runs_every_cell_and_a_rerun_skips_the_finished(tmp_path):
    rows = run_matrix(CELLS, tmp_path, workers=2, progress=False)
    assert [r["cell"] for r in rows] == [c.name for c in CELLS]
    first = (tmp_path / "cells" / CELLS[0].name / "summary.json").stat().st_mtime_ns
    ran = []
    again = run_matrix(CELLS, tmp_path, workers=2, progress=False, on_row=ran.append)
    assert ran == [] and again == rows  # read back, not re-run
    assert (tmp_path / "cells" / CELLS[0].name / "summary.json").stat().st_mtime_ns == first


def test_an_interrupted_matrix_resumes_where_it_stopped(tmp_path):
    run_matrix(CELLS[:2], tmp_path, workers=1, progress=False)
    ran = []
    rows = run_matrix(CELLS, tmp_path, workers=2, progress=False, on_row=ran.append)
    assert sorted(r["cell"] for r in ran) == sorted(c.name for c in CELLS[2:])
    assert len(rows) == len(CELLS)


@pytest.mark.slow
def test_ray_gives_the_same_results_files_as_the_local_pool(tmp_path):
    pytest.importorskip("ray")
    local = run_matrix(CELLS[:2], tmp_path / "local", workers=2, progress=False)
    remote = run_matrix(CELLS[:2], tmp_path / "ray", ray_address="local", progress=False)
    assert [r["cost_last_quarter"] for r in remote] == [r["cost_last_quarter"] for r in local]
    cell_dir = tmp_path / "ray" / "cells" / CELLS[0].name
    saved = json.loads((cell_dir / "summary.json").read_text())
    assert saved["cell"] == CELLS[0].name and (cell_dir / "curve.npy").exists()


def test_an_output_directory_is_held_by_one_run_at_a_time(tmp_path):
    with out_dir_lock(tmp_path):
        assert (tmp_path / ".lock").read_text() == f"pid {os.getpid()}\n"
        held = f"in use by another crl2rt experiment \\(pid {os.getpid()}\\)"
        with pytest.raises(Crl2rtError, match=held), out_dir_lock(tmp_path):
            pass
    with out_dir_lock(tmp_path):  # released at the end of the block
        pass
