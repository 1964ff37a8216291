"""The record of one in-process run: per row the cost, who acted, the weight version, step and
action, plus the run's counters; its summary (summary.json) and ``save`` (steps.npz, summary.json)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from crl2rt.protocol import rows as tr


@dataclass
class RunLog:
    condition: str
    controller: str
    classical_only: bool
    costs: np.ndarray
    sources: np.ndarray
    versions: np.ndarray
    damage_events: int
    updates: int
    edge: dict[str, Any]
    learner: dict[str, Any]
    steps_of_rows: np.ndarray | None = None  # the plant step of each row (None: one row a step)
    pacing: str = "sync"
    wire: dict[str, Any] = field(default_factory=dict)  # plant, rows, links: what crossed
    actions: np.ndarray | None = None  # per row the action in the actor's terms (StepLog)

    @property
    def steps(self) -> int:
        return len(self.costs)

    def cost_last_quarter(self) -> float:
        return float(np.mean(self.costs[-max(1, self.steps // 4) :]))

    def summary(self) -> dict[str, Any]:
        by_source = {name: float(self.costs[self.sources == i].mean()) if np.any(self.sources == i)
                     else None for i, name in enumerate(tr.SOURCE_NAMES)}
        return {"condition": self.condition, "controller": self.controller,
                "classical_only": self.classical_only, "pacing": self.pacing, "steps": self.steps,
                "cost_last_quarter": self.cost_last_quarter(),
                "cost_mean": float(self.costs.mean()), "cost_by_source": by_source,
                "damage_events": self.damage_events, "updates": self.updates,
                "updates_per_step": self.updates / max(1, self.steps),
                "weights_installed": self.edge["counters"]["installs"],
                "final_weight_version": int(self.versions[-1]) if self.steps else 0,
                "edge": self.edge, "learner": self.learner, "wire": self.wire}

    def save(self, directory: str | Path, summary: dict[str, Any] | None = None) -> Path:
        """Write ``steps.npz`` (cost, source, version per row, and step and action where kept)
        and ``summary.json`` (``summary``, e.g. with the run's record, or this log's own)."""
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        kept = {name: a for name, a in (("step", self.steps_of_rows), ("action", self.actions))
                if a is not None}
        np.savez_compressed(out / "steps.npz", cost=self.costs, source=self.sources,
                            version=self.versions, **kept)
        (out / "summary.json").write_text(json.dumps(summary or self.summary(), indent=2) + "\n")
        return out
