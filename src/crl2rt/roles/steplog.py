"""The edge's per-row record: step, who acted, weight version, cost and action of every row it made.

Preallocated for ``capacity`` rows (rows past it are counted, not stored); each row's first
four fields (step, source, version, cost: protocol/rows.py) and its last four (the action in
the actor's terms: the deviation from the controller's action in residual mode) are kept by
two copies. The first
``MAX_EVENTS`` damage events are kept with what led to each: the weight version, the source of
that step and how many of the ``RECENT`` steps before it the actor had. Sans-IO.
"""

from __future__ import annotations

from pathlib import Path

import numba
import numpy as np

from crl2rt.protocol import rows as tr

MAX_EVENTS = 100
KEPT = 4  # the row's leading fields kept: step, source, version, cost (in that order)
ACTION = slice(KEPT, KEPT + tr.N_ACTIONS)  # then the row's action, its last fields
RECENT = 400  # control steps before a damage event whose sources are counted in its record


@numba.njit(cache=True)
def _keep(table: np.ndarray, i: int, row: np.ndarray) -> None:
    """The row's first ``KEPT`` fields and its action (its last fields) into ``table[i]``."""
    for j in range(KEPT):
        table[i, j] = row[j]
    for j in range(tr.N_ACTIONS):
        table[i, KEPT + j] = row[row.shape[0] - tr.N_ACTIONS + j]


class StepLog:
    def __init__(self, capacity: int) -> None:
        self.table = np.zeros((capacity, KEPT + tr.N_ACTIONS), np.float64)
        _keep(np.zeros((1, KEPT + tr.N_ACTIONS)), 0, np.zeros(KEPT + tr.N_ACTIONS))  # compiled now
        self.n = 0
        self.overflow = 0  # rows made past the capacity
        self.damage_events: list[dict] = []

    def add(self, row: np.ndarray) -> None:
        i = self.n
        if i == len(self.table):
            self.overflow += 1
            return
        _keep(self.table, i, row)  # one compiled call: two NumPy slice copies took 1.3 µs
        self.n = i + 1

    def damage(self, row: np.ndarray, control_step: int, cloud_silent: bool, shielded: int) -> None:
        """Record the damage event of ``row`` (the newest row added)."""
        if len(self.damage_events) >= MAX_EVENTS:
            return
        n = self.n
        recent = self.table[max(0, n - RECENT) : n, tr.SOURCE]
        self.damage_events.append({
            "step": int(row[tr.STEP]), "control_step": control_step, "version": int(row[tr.VERSION]),
            "source": int(row[tr.SOURCE]), "cloud_silent": cloud_silent,
            f"actor_steps_of_last_{RECENT}": int((recent == tr.SOURCE_ACTOR).sum()),
            "shielded_so_far": shielded})

    def recent_cost(self, rows: int = 2000) -> float | None:
        n = self.n
        return float(self.table[max(0, n - rows) : n, tr.COST].mean()) if n else None

    def arrays(self) -> dict[str, np.ndarray]:
        t = self.table[: self.n]
        return {"cost": t[:, tr.COST].copy(), "source": t[:, tr.SOURCE].astype(np.int8),
                "version": t[:, tr.VERSION].astype(np.int64), "step": t[:, tr.STEP].astype(np.int64),
                "action": t[:, ACTION].astype(np.float32)}

    def save(self, path: str | Path) -> None:
        np.savez_compressed(path, **self.arrays())
