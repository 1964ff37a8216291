"""The edge's per-row record: cost, who acted, weight version and step of every row it made.

Preallocated for ``capacity`` rows (rows past it are counted, not stored). The first
``MAX_EVENTS`` damage events are kept with what led to each: the weight version, the source of
that step and how many of the ``RECENT`` steps before it the actor had. Sans-IO.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from crl2rt.protocol import rows as tr

MAX_EVENTS = 100
RECENT = 400  # control steps before a damage event whose sources are counted in its record


class StepLog:
    def __init__(self, capacity: int) -> None:
        self.cost = np.zeros(capacity, np.float64)
        self.source = np.zeros(capacity, np.int8)
        self.version = np.zeros(capacity, np.int64)
        self.step = np.zeros(capacity, np.int64)
        self.n = 0
        self.overflow = 0  # rows made past the capacity
        self.damage_events: list[dict] = []

    def add(self, row: np.ndarray) -> None:
        i = self.n
        if i == len(self.cost):
            self.overflow += 1
            return
        self.cost[i], self.source[i] = row[tr.COST], row[tr.SOURCE]
        self.version[i], self.step[i] = row[tr.VERSION], row[tr.STEP]
        self.n = i + 1

    def damage(self, row: np.ndarray, control_step: int, cloud_silent: bool, shielded: int) -> None:
        """Record the damage event of ``row`` (the newest row added)."""
        if len(self.damage_events) >= MAX_EVENTS:
            return
        n = self.n
        recent = self.source[max(0, n - RECENT) : n]
        self.damage_events.append({
            "step": int(row[tr.STEP]), "control_step": control_step, "version": int(row[tr.VERSION]),
            "source": int(row[tr.SOURCE]), "cloud_silent": cloud_silent,
            f"actor_steps_of_last_{RECENT}": int((recent == tr.SOURCE_ACTOR).sum()),
            "shielded_so_far": shielded})

    def recent_cost(self, rows: int = 2000) -> float | None:
        n = self.n
        return float(self.cost[max(0, n - rows) : n].mean()) if n else None

    def arrays(self) -> dict[str, np.ndarray]:
        n = self.n
        return {"cost": self.cost[:n], "source": self.source[:n], "version": self.version[:n],
                "step": self.step[:n]}

    def save(self, path: str | Path) -> None:
        np.savez_compressed(path, **self.arrays())
