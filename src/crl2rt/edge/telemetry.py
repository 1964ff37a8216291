"""Per-stage latency telemetry: fixed log-spaced histograms, cheap enough to leave on.

Each stage (sensor unpack, CPG, state, cost, classical, actor inference, weight install,
action pack, transition pack, send, and the total) has a histogram of ``BINS`` log-spaced bins
from 100 ns to 100 ms plus an exact maximum. ``record`` is a few integer operations and
allocates nothing; quantiles are read from the bins (the bin's upper edge, so they never
under-report) and the slowest control frequency is 1 / p99.9 of the total.
"""

from __future__ import annotations

import math

import numpy as np

STAGES = ("sensor_unpack", "cpg", "state", "cost", "classical", "actor", "weight_install",
          "action_pack", "transition_pack", "send", "total")
BINS = 400
LOW_S = 1e-7
HIGH_S = 1e-1
_LOG_LOW = math.log(LOW_S)
_SCALE = BINS / (math.log(HIGH_S) - _LOG_LOW)


class StageTelemetry:
    """Histograms of per-step durations for each stage in ``STAGES``."""

    def __init__(self, stages: tuple[str, ...] = STAGES) -> None:
        self.stages = stages
        self.index = {name: i for i, name in enumerate(stages)}
        self.counts = np.zeros((len(stages), BINS + 2), dtype=np.int64)  # under, bins, over
        self.maxima = np.zeros(len(stages))
        self.edges = np.exp(_LOG_LOW + np.arange(BINS + 1) / _SCALE)

    def reset(self) -> None:
        self.counts[:] = 0
        self.maxima[:] = 0.0

    def record(self, stage: int, seconds: float) -> None:
        """Add one duration to stage number ``stage`` (``self.index[name]``)."""
        if seconds <= LOW_S:
            b = 0
        elif seconds >= HIGH_S:
            b = BINS + 1
        else:
            b = 1 + int((math.log(seconds) - _LOG_LOW) * _SCALE)
        self.counts[stage, b] += 1
        if seconds > self.maxima[stage]:
            self.maxima[stage] = seconds

    def quantile(self, stage: int, q: float) -> float:
        """Upper edge of the bin holding quantile q (seconds); exact maximum for q = 1."""
        row = self.counts[stage]
        total = int(row.sum())
        if total == 0:
            return 0.0
        if q >= 1.0:
            return float(self.maxima[stage])
        rank = math.ceil(q * total)
        b = int(np.searchsorted(np.cumsum(row), max(rank, 1)))
        if b == 0:
            return LOW_S
        if b >= BINS + 1:
            return float(self.maxima[stage])
        return float(min(self.edges[b], self.maxima[stage]))

    def histogram(self, stage: int) -> dict[str, list]:
        """Bin edges (µs) and counts of one stage, without the under/overflow bins."""
        return {"edges_us": (self.edges * 1e6).tolist(), "counts": self.counts[stage, 1:-1].tolist()}

    def summary(self) -> dict[str, dict[str, float]]:
        """Per stage: count, median, p99, p99.9 and max in µs; plus the slowest control frequency."""
        out: dict[str, dict[str, float]] = {}
        for name, i in self.index.items():
            out[name] = {
                "count": int(self.counts[i].sum()),
                "median_us": self.quantile(i, 0.5) * 1e6,
                "p99_us": self.quantile(i, 0.99) * 1e6,
                "p999_us": self.quantile(i, 0.999) * 1e6,
                "max_us": self.quantile(i, 1.0) * 1e6,
            }
        if "total" in self.index:
            p999 = self.quantile(self.index["total"], 0.999)
            out["total"]["slowest_control_hz"] = 1.0 / p999 if p999 > 0 else 0.0
        return out
