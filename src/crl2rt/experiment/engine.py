"""Running the matrix: finished cells skipped, the rest on a local process pool or on Ray.

Local: a spawn-context pool of ``workers`` processes (one per core by default); each worker
reports progress through a queue, so the parent shows a bar per running cell and one overall.
Ray (``address``: "auto", "local" or a cluster's address; the ``ray`` extra): each cell a
``ray.remote`` task, one CPU each, the same cell function and the same files; the bar moves
as cells finish. Either way ``on_row(row)`` is called as each cell finishes, and Ctrl-C stops
the workers and propagates KeyboardInterrupt. ``out_dir_lock`` holds an output directory for
one run, so that a second run on it refuses instead of computing the same cells again.
"""

from __future__ import annotations

import fcntl
import multiprocessing
import os
import queue
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from crl2rt.errors import Crl2rtError
from crl2rt.experiment.cells import Cell, finished, run_cell, save_cell
from crl2rt.experiment.pool import interruptible_pool
from crl2rt.extras import require_extras

# relative wall time per step on this machine (crl2rt experiment, quick preset): for ordering
COST_PER_STEP = {"rl": 3.0, "crl2rt": 1.0, "classical": 0.03}


def _job(args) -> dict[str, Any]:
    cell, out_dir, q = args
    q.put(("start", cell.name, cell.steps))
    row, curve = run_cell(cell, lambda n: q.put(("step", cell.name, n)))
    save_cell(cell, row, curve, out_dir)
    q.put(("done", cell.name, 0))
    return row


class _Bars:
    """One tqdm bar for the whole matrix (in steps) and one per running cell."""

    def __init__(self, total_steps: int, cells: int, enabled: bool) -> None:
        from tqdm import tqdm

        self._tqdm, self.enabled = tqdm, enabled
        self.overall = tqdm(total=total_steps, desc=f"matrix ({cells} cells)", unit="step",
                            disable=not enabled, position=0, dynamic_ncols=True)
        self.cells: dict[str, Any] = {}

    def event(self, kind: str, name: str, n: int) -> None:
        if kind == "start":
            self.cells[name] = self._tqdm(total=n, desc=name, unit="step", leave=False,
                                          disable=not self.enabled, position=len(self.cells) + 1)
        elif kind == "step":
            self.cells[name].update(n)
            self.overall.update(n)
        elif kind == "done":
            bar = self.cells.pop(name)
            self.overall.update(bar.total - bar.n)
            bar.close()

    def close(self) -> None:
        for bar in self.cells.values():
            bar.close()
        self.overall.close()


def _split(cells: list[Cell], cells_dir: Path) -> tuple[dict[str, dict], list[Cell]]:
    """The rows of the finished cells by name, and the cells still to run."""
    rows, todo = {}, []
    for cell in cells:
        row = finished(cell, cells_dir)
        if row is None:
            todo.append(cell)
        else:
            rows[cell.name] = row
    return rows, todo


@contextmanager
def out_dir_lock(out_dir: str | Path) -> Iterator[None]:
    """``out_dir`` held by this process (an flock on ``out_dir/.lock``, which names its pid);
    Crl2rtError if another holds it. The lock ends with the block, or with the process."""
    with open(Path(out_dir) / ".lock", "a+") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            holder = f.read().strip() or "its pid unknown"
            raise Crl2rtError(f"{out_dir} is in use by another crl2rt experiment ({holder}); "
                              "wait for it to end, or give another --out") from None
        f.truncate(0)
        f.write(f"pid {os.getpid()}\n")
        f.flush()
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def pending(cells: list[Cell], out_dir: str | Path) -> list[Cell]:
    """The cells with no finished result in ``out_dir``: those ``run_matrix`` will run."""
    return _split(cells, Path(out_dir) / "cells")[1]


def run_matrix(cells: list[Cell], out_dir: str | Path, workers: int | None = None,
               ray_address: str | None = None, progress: bool = True, on_row=None) -> list[dict]:
    """Rows of every cell, in the order given; finished cells are read back, not re-run."""
    out_dir = Path(out_dir)
    (out_dir / "cells").mkdir(parents=True, exist_ok=True)
    rows, todo = _split(cells, out_dir / "cells")
    bars = _Bars(sum(c.steps for c in todo), len(todo), progress)

    def done(row: dict) -> None:
        rows[row["cell"]] = row
        if on_row:
            on_row(row)

    try:
        if not todo:
            pass
        elif ray_address is not None:
            _run_ray(todo, out_dir / "cells", ray_address, bars, done)
        else:
            _run_local(todo, out_dir / "cells", workers, bars, done)
    finally:
        bars.close()
    return [rows[c.name] for c in cells]


def _run_local(todo: list[Cell], cells_dir: Path, workers: int | None, bars: _Bars, done) -> None:
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo)))
    # longest first, so the pool does not end on one long cell
    order = sorted(todo, key=lambda c: -c.steps * COST_PER_STEP[c.mode])
    with multiprocessing.get_context("spawn").Manager() as manager, \
            interruptible_pool(workers, maxtasksperchild=1) as pool:
        q = manager.Queue()
        pending = pool.imap_unordered(_job, [(c, cells_dir, q) for c in order])
        remaining = len(order)
        while remaining:
            try:
                row = pending.next(timeout=0.2)
            except multiprocessing.TimeoutError:
                row = None
            _drain(q, bars)
            if row is not None:
                remaining -= 1
                done(row)
        _drain(q, bars)


def _drain(q, bars: _Bars) -> None:
    while True:
        try:
            bars.event(*q.get_nowait())
        except queue.Empty:
            return


def _run_ray(todo: list[Cell], cells_dir: Path, address: str, bars: _Bars, done) -> None:
    require_extras("crl2rt experiment --ray", "ray")
    import ray

    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=None if address == "local" else address, include_dashboard=False,
                 log_to_driver=False)
    remote = ray.remote(num_cpus=1)(run_cell)
    try:
        futures = {remote.remote(c): c for c in todo}
        while futures:
            ready, _ = ray.wait(list(futures), num_returns=1)
            cell = futures.pop(ready[0])
            row, curve = ray.get(ready[0])
            save_cell(cell, row, curve, cells_dir)  # on the driver's disk, wherever it ran
            bars.event("start", cell.name, cell.steps)
            bars.event("done", cell.name, 0)
            done(row)
    except BaseException:
        for f in futures:
            ray.cancel(f, force=True)
        raise
    finally:
        if started_here:
            ray.shutdown()
