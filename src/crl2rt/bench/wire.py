"""``crl2rt bench wire``: the three processes over loopback, lockstep rate and real-time deadlines.

1. lockstep: ``steps`` steps through plant -> edge -> plant over UDP with the cloud training;
   closed-loop steps/s, and one-way latency per hop from the links' histograms. Baseline in
   the same run: the same role cores in one process without sockets (drivers/inprocess.py,
   classical-only, so it measures the loop, not the trainer), as a ratio.
2. realtime: ``seconds`` of 2000 Hz wall-clock pacing with the trainer running; the fraction
   of steps whose ACTION missed its deadline, and overruns. Twice where the OS allows it: the
   default layout (every role where the OS puts it), then the real-time layout
   (``scheduling.rt_layout``: control loop pinned under SCHED_FIFO, the trainer elsewhere).
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path
from typing import Any

from crl2rt.config import load_config
from crl2rt.drivers import inprocess
from crl2rt.ops import scheduling
from crl2rt.ops.demo import run_demo

TARGETS = {"lockstep_steps_per_s": 4000.0, "realtime_missed_fraction": 0.001}


def _hops(run_dir: Path) -> dict[str, Any]:
    hops = {}
    for role in ("plant", "edge", "cloud"):
        r = json.loads((run_dir / f"{role}.json").read_text())
        for peer, link in r["links"].items():
            hops[f"{peer}->{role}"] = link["one_way_us"]
    return hops


def _realtime(seconds: float, condition: str, rt: bool, tmp: Path, progress) -> dict[str, Any]:
    run_dir = tmp / ("realtime-rt" if rt else "realtime")
    steps = int(round(seconds / load_config(condition=condition).sim.dt))
    r = run_demo(steps, run_dir, condition, pacing="realtime", progress=progress, rt=rt)
    return {"layout": "rt" if rt else "default", "steps": r["steps"], "control_hz": r["control_hz"],
            "missed_deadlines": r["missed_deadlines"],
            "missed_fraction": r["missed_deadlines"] / max(1, r["steps"]),
            "overruns": r["overruns"], "longest_miss_run": r["longest_miss_run"],
            "hops_us": _hops(run_dir), "updates": r["updates"],
            "weights_installed": r["weights_installed"], "edge_total_us": r["latency_us"]["total"],
            "weights_in_flight_us": r["weights_in_flight_us"]}


def run(steps: int = 20_000, seconds: float = 60.0, condition: str = "load1-60hz",
        progress=None, layouts: tuple[str, ...] | None = None) -> dict[str, Any]:
    """``layouts``: realtime layouts to measure, of "default" and "rt" (default: both where the
    OS allows SCHED_FIFO, else "default")."""
    if layouts is None:
        layouts = ("default", "rt") if scheduling.can_realtime() else ("default",)
    cfg = load_config(condition=condition)
    n = min(steps, 20_000)
    t0 = time.perf_counter()
    inprocess.run(cfg, "pid", n, pacing="lockstep", classical_only=True)
    in_process = n / (time.perf_counter() - t0)
    with tempfile.TemporaryDirectory() as tmp:
        lock_dir = Path(tmp) / "lockstep"
        lock = run_demo(steps, lock_dir, condition, pacing="lockstep", progress=progress)
        lock_hops = _hops(lock_dir)
        realtime = [_realtime(seconds, condition, layout == "rt", Path(tmp), progress)
                    for layout in layouts]
    return {
        "condition": condition,
        "lockstep_steps": lock["steps"], "lockstep_steps_per_s": lock["control_hz"],
        "in_process_steps_per_s": in_process,
        "lockstep_vs_in_process": lock["control_hz"] / in_process,
        "lockstep_hops_us": lock_hops, "lockstep_updates": lock["updates"],
        "lockstep_edge_total_us": lock["latency_us"]["total"],
        "lockstep_weights_in_flight_us": lock["weights_in_flight_us"],
        "realtime_seconds": seconds, "realtime": realtime,
        "targets": TARGETS,
    }
