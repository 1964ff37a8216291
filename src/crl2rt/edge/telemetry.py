"""Per-stage latency telemetry: fixed log-spaced histograms, cheap enough to leave on.

Each stage (sensor unpack, CPG, state, cost, classical, actor inference, weight install,
action pack, transition pack, send, and the total) has a histogram of ``BINS`` log-spaced bins
from 100 ns to 100 ms plus an exact maximum. On the per-reading path a stage's duration is
written into ``pending`` (nanoseconds; one array store) and ``flush`` bins every pending stage
in one compiled call (nine or ten Python ``record`` calls a reading were up to 13 % of the
edge's path: docs/edge.md). ``record`` bins one duration at once, for the rarer measures.
Neither allocates; quantiles are read from the bins (the bin's upper edge, so they never
under-report) and the slowest control frequency is 1 / p99.9 of the total.
"""

from __future__ import annotations

import math

import numba
import numpy as np

STAGES = ("sensor_unpack", "cpg", "state", "cost", "classical", "actor", "weight_install",
          "action_pack", "transition_pack", "send", "total")
BINS = 400
LOW_S = 1e-7
HIGH_S = 1e-1
_LOG_LOW = math.log(LOW_S)
_SCALE = BINS / (math.log(HIGH_S) - _LOG_LOW)
NONE = -1  # a stage with nothing pending


@numba.njit(cache=True)  # compiled (or loaded) by the first StageTelemetry, before any loop
def _bin(counts: np.ndarray, maxima: np.ndarray, stage: int, seconds: float) -> None:
    if not seconds > LOW_S:  # NaN too: the underflow bin, never an index out of range
        b = 0
    elif seconds >= HIGH_S:
        b = BINS + 1
    else:
        b = 1 + int((math.log(seconds) - _LOG_LOW) * _SCALE)
    counts[stage, b] += 1
    if seconds > maxima[stage]:
        maxima[stage] = seconds


@numba.njit(cache=True)
def _bin_pending(counts: np.ndarray, maxima: np.ndarray, pending: np.ndarray) -> None:
    for stage in range(pending.shape[0]):
        if pending[stage] != NONE:
            _bin(counts, maxima, stage, pending[stage] * 1e-9)
            pending[stage] = NONE


class StageTelemetry:
    """Histograms of per-step durations for each stage in ``STAGES``."""

    def __init__(self, stages: tuple[str, ...] = STAGES) -> None:
        self.stages = stages
        self.index = {name: i for i, name in enumerate(stages)}
        self.counts = np.zeros((len(stages), BINS + 2), dtype=np.int64)  # under, bins, over
        self.maxima = np.zeros(len(stages))
        self.edges = np.exp(_LOG_LOW + np.arange(BINS + 1) / _SCALE)
        # this reading's durations in ns by stage, not binned yet (NONE: nothing)
        self.pending = np.full(len(stages), NONE, dtype=np.int64)
        # the kernels compiled now, not at a role's first datagram (an import stays light)
        _bin(self.counts, self.maxima, 0, LOW_S)
        _bin_pending(self.counts, self.maxima, self.pending)
        self.reset()

    def reset(self) -> None:
        self.counts[:] = 0
        self.maxima[:] = 0.0
        self.pending[:] = NONE

    def record(self, stage: int, seconds: float) -> None:
        """Add one duration to stage number ``stage`` (``self.index[name]``)."""
        _bin(self.counts, self.maxima, stage, seconds)

    def flush(self) -> None:
        """Bin the pending durations; a stage written twice between flushes keeps the last."""
        _bin_pending(self.counts, self.maxima, self.pending)

    def quantile(self, stage: int, q: float) -> float:
        """Upper edge of the bin holding quantile q (seconds); exact maximum for q = 1."""
        self.flush()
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
        self.flush()
        return {"edges_us": (self.edges * 1e6).tolist(), "counts": self.counts[stage, 1:-1].tolist()}

    def summary(self) -> dict[str, dict[str, float]]:
        """Per stage: count, median, p99, p99.9 and max in µs; plus the slowest control frequency."""
        self.flush()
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
