"""The soak: the realtime loop for N minutes, judged on drift.

``SoakRecorder`` is sans-IO: it takes the roles' status lines (as the demo's progress callback
sees them) with ``now`` and cuts them into intervals of ``interval_s``: per interval the
edge's slowest SENSOR-to-ACTION step, the plant's missed deadlines and overruns, and each
role's resident memory at the interval's end. ``verdict`` judges the whole: memory growth per
role from the end of the first interval (start-up done) to the end (at most ``max_growth``,
5 %), and latency drift, the median of the interval maxima over the last third against the
first third (at most ``max_drift``, 1.5x; maxima are tails, so only a trend counts).
``run_soak`` runs it over the loopback demo.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

ROLES = ("plant", "edge", "cloud")


@dataclass
class Interval:
    start: float
    edge_max_us: float = 0.0
    missed: int = 0
    overruns: int = 0
    steps: int = 0
    rss_kb: dict[str, int] = field(default_factory=dict)


class SoakRecorder:
    def __init__(self, interval_s: float = 10.0) -> None:
        self.interval_s = interval_s
        self.intervals: list[Interval] = []
        self._seen: dict[str, int] = {}
        self._plant_last = {"missed_deadlines": 0, "overruns": 0, "steps": 0}
        self.skipped_status = 0  # status lines that arrived coalesced (their maxima folded in)

    def observe(self, statuses: dict[str, dict], now: float) -> None:
        """The newest status line of each role; each line is counted once (by its sequence)."""
        if not self.intervals:
            if "steps" not in statuses.get("plant", {}):
                return  # the loop has not started
            self.intervals.append(Interval(now))
        cur = self.intervals[-1]
        if now - cur.start >= self.interval_s:
            cur = Interval(now)
            self.intervals.append(cur)
        for role in ROLES:
            s = statuses.get(role) or {}
            seq = s.get("status_seq")
            if seq is None or seq == self._seen.get(role):
                continue
            self.skipped_status += max(0, seq - self._seen.get(role, seq - 1) - 1)
            self._seen[role] = seq
            if s.get("rss_kb") is not None:
                cur.rss_kb[role] = s["rss_kb"]
            if role == "edge":
                cur.edge_max_us = max(cur.edge_max_us, s.get("total_max_us_interval", 0.0))
            elif role == "plant":
                for key, attr in (("missed_deadlines", "missed"), ("overruns", "overruns"),
                                  ("steps", "steps")):
                    setattr(cur, attr, getattr(cur, attr) + s.get(key, 0) - self._plant_last[key])
                    self._plant_last[key] = s.get(key, 0)

    def verdict(self, max_growth: float = 0.05, max_drift: float = 1.5) -> dict[str, Any]:
        full = [iv for iv in self.intervals if iv.steps > 0]
        if len(full) < 3:
            return {"intervals": len(full), "ok": False, "why": "fewer than 3 intervals"}
        growth = {}
        for role in ROLES:
            series = [iv.rss_kb[role] for iv in full if role in iv.rss_kb]
            if len(series) >= 2:
                growth[role] = (series[-1] - series[0]) / series[0]
        third = max(1, len(full) // 3)
        maxima = np.array([iv.edge_max_us for iv in full])
        drift = float(np.median(maxima[-third:]) / max(np.median(maxima[:third]), 1e-9))
        missed = sum(iv.missed for iv in full)
        steps = sum(iv.steps for iv in full)
        ok_mem = all(g <= max_growth for g in growth.values())
        return {"intervals": len(full), "steps": steps, "missed_deadlines": missed,
                "missed_fraction": missed / max(1, steps),
                "overruns": sum(iv.overruns for iv in full),
                "memory_growth": growth, "memory_ok": ok_mem,
                "edge_max_us_first_third_median": float(np.median(maxima[:third])),
                "edge_max_us_last_third_median": float(np.median(maxima[-third:])),
                "latency_drift": drift, "latency_ok": drift <= max_drift,
                "ok": ok_mem and drift <= max_drift,
                "limits": {"max_growth": max_growth, "max_drift": max_drift}}

    def rows(self) -> list[dict[str, Any]]:
        t0 = self.intervals[0].start if self.intervals else 0.0
        return [{"t_s": iv.start - t0, "steps": iv.steps, "edge_max_us": iv.edge_max_us,
                 "missed": iv.missed, "overruns": iv.overruns,
                 **{f"rss_kb_{r}": iv.rss_kb.get(r) for r in ROLES}} for iv in self.intervals]


def run_soak(minutes: float, out_dir: Path, interval_s: float = 10.0, rt: bool = False,
             condition: str = "load1-60hz", progress=None) -> dict[str, Any]:
    import time

    from crl2rt.ops.demo import run_demo

    rec = SoakRecorder(interval_s)

    def watch(statuses: dict[str, dict]) -> None:
        rec.observe(statuses, time.monotonic())
        if progress is not None:
            progress(statuses, rec)

    steps = int(round(minutes * 60 * 2000))
    report = run_demo(steps, out_dir, condition, pacing="realtime", progress=watch, rt=rt)
    verdict = rec.verdict()
    result = {"minutes": minutes, "interval_s": interval_s, "layout": "rt" if rt else "default",
              "verdict": verdict, "intervals": rec.rows(), "skipped_status": rec.skipped_status,
              "demo": {k: report[k] for k in ("steps", "control_hz", "missed_deadlines", "overruns",
                                              "weights_installed", "updates", "transitions")}}
    (out_dir / "soak.json").write_text(json.dumps(result, indent=2) + "\n")
    return result
