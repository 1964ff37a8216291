"""The loopback demo: the three roles as separate processes on 127.0.0.1, watched and reported.

Checks the config first, then starts ``crl2rt-cloud``, waits for it to listen, starts
``crl2rt-edge``, waits for the edge's handshake with the cloud, then starts ``crl2rt-plant`` for
``steps`` steps, in ``sync`` pacing by default (the trainer sets the pace, so the actor learns
as it would in process). Reads each role's JSON status lines for live progress; stops all of
them when the plant is done, on Ctrl-C, or as soon as one dies. Then runs the classical
controller alone in process on the same seed and reference (seconds). The report joins the
three roles' reports: the cost against the classical controller alone, control rate, the
edge's per-stage latency table, cost by controller, weight versions installed, and per-link
packet counters (sent by one end, received / rejected by the other, the rest lost).
"""

from __future__ import annotations

import contextlib
import json
import os
import selectors
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from crl2rt.config.record import run_record, write_config
from crl2rt.errors import Crl2rtError
from crl2rt.ops import scheduling
from crl2rt.protocol import rows as tr

LINKS = (("plant", "edge"), ("edge", "plant"), ("edge", "cloud"), ("cloud", "edge"))


class DemoError(Crl2rtError):
    """A role failed to start, died, or did not answer in time."""


def free_ports(n: int) -> list[int]:
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(n)]
    try:
        for s in socks:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


class Role:
    def __init__(self, name: str, argv: list[str], run_dir: Path, prefix: list[str] | None = None) -> None:
        self.name = name
        self.stderr = open(run_dir / f"{name}.log", "w")  # noqa: SIM115 - closed in stop()
        cmd = [*(prefix or []), sys.executable, "-m", "crl2rt.cli.roles", name, *argv]
        self.proc = subprocess.Popen(cmd,
                                     stdout=subprocess.PIPE, stderr=self.stderr, text=True,
                                     bufsize=1, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.status: dict[str, Any] = {}
        os.set_blocking(self.proc.stdout.fileno(), False)
        self._partial = ""

    def read(self) -> None:
        chunk = self.proc.stdout.read() or ""
        lines = (self._partial + chunk).split("\n")
        self._partial = lines.pop()
        for line in lines:
            if line.strip():
                with contextlib.suppress(json.JSONDecodeError):  # a stray line is not fatal
                    self.status = json.loads(line)

    def stop(self, grace: float = 0.0, timeout: float = 30.0) -> int:
        """Let it finish on its own for ``grace`` s (it has the peer's BYE), then SIGINT."""
        try:
            self.proc.wait(grace)
        except subprocess.TimeoutExpired:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.stderr.close()
        return self.proc.returncode


def _wait_for(roles: list[Role], sel, until, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not until():
        for r in roles:
            if r.proc.poll() is not None:
                raise DemoError(f"crl2rt-{r.name} exited with {r.proc.returncode} while {what}; "
                                f"see {r.stderr.name}")
        if time.monotonic() > end:
            raise DemoError(f"timed out after {timeout:g} s {what}")
        for key, _ in sel.select(0.1):
            key.data.read()


def run_demo(steps: int, run_dir: Path, condition: str = "load1-60hz", controller: str = "pid",
             pacing: str = "sync", sets: list[str] | None = None, progress=None,
             edge_args: tuple[str, ...] = (), plant_args: tuple[str, ...] = (),
             cloud_args: tuple[str, ...] = (), faults: str | None = None,
             rt: bool = False, hosts: dict[str, tuple[list[str], str]] | None = None,
             common_args: tuple[str, ...] = (), config: str | None = None) -> dict[str, Any]:
    """``hosts``: per role, a command prefix and its HOST:PORT (e.g. ``ip netns exec`` in a
    namespace), instead of free ports on 127.0.0.1; ``common_args`` go to every role."""
    if rt:  # the real-time layout (scheduling.rt_layout) ahead of any caller-given arguments
        if not scheduling.can_realtime():
            raise DemoError("--rt needs SCHED_FIFO: run as root or give python CAP_SYS_NICE "
                            "(setcap cap_sys_nice+ep on the interpreter), or drop --rt")
        layout = scheduling.rt_layout()
        plant_args, edge_args = (*layout["plant"], *plant_args), (*layout["edge"], *edge_args)
        cloud_args = (*layout["cloud"], *cloud_args)
    if pacing == "sync":  # the trainer sets the pace: a niced one would only slow the run down
        cloud_args = ("--nice", "0", *cloud_args)
    run_dir.mkdir(parents=True, exist_ok=True)
    if hosts is None:
        addr = {r: f"127.0.0.1:{port}" for r, port in zip(("plant", "edge", "cloud"), free_ports(3),
                                                           strict=True)}
    else:
        addr = {r: hosts[r][1] for r in ("plant", "edge", "cloud")}
    from crl2rt.cli.args import overrides
    from crl2rt.config import load_config

    cfg = load_config(config, condition=condition,
                      overrides=overrides(sets or [])).for_controller(controller)
    common = ["--condition", condition, "--controller", controller, "--status", *common_args]
    if config is not None:
        common += ["--config", str(Path(config).resolve())]
    if faults:
        common += ["--faults", faults]
    for s in sets or []:
        common += ["--set", s]
    sel = selectors.DefaultSelector()
    roles: list[Role] = []

    def start(name: str, argv: list[str]) -> Role:
        role = Role(name, [*common, "--bind", addr[name], "--report", str(run_dir / f"{name}.json"),
                           *argv], run_dir, hosts[name][0] if hosts else None)
        sel.register(role.proc.stdout, selectors.EVENT_READ, role)
        roles.append(role)
        return role

    started = time.monotonic()
    try:
        cloud = start("cloud", ["--edge", addr["edge"], "--checkpoint", str(run_dir / "learner.pt"),
                                *cloud_args])
        _wait_for(roles, sel, lambda: bool(cloud.status), 120, "waiting for the cloud to start")
        edge = start("edge", ["--plant", addr["plant"], "--cloud", addr["cloud"], "--pacing", pacing,
                              "--log", str(run_dir / "edge_steps.npz"), *edge_args])
        _wait_for(roles, sel, lambda: edge.status.get("cloud_ready", False), 60,
                  "waiting for the edge-cloud handshake")
        plant = start("plant", ["--edge", addr["edge"], "--steps", str(steps), "--pacing", pacing,
                                *plant_args])
        while plant.proc.poll() is None:
            for r in roles:  # exit 0 is a clean stop on the plant's BYE; anything else a death
                if r is not plant and r.proc.poll() not in (None, 0):
                    raise DemoError(f"crl2rt-{r.name} died (exit {r.proc.returncode}); "
                                    f"see {r.stderr.name}")
            for key, _ in sel.select(0.2):
                key.data.read()
            if progress is not None:
                progress({r.name: r.status for r in roles})
        if plant.proc.returncode != 0:
            raise DemoError(f"crl2rt-plant exited with {plant.proc.returncode}; see {plant.stderr.name}")
    finally:
        grace = 10.0 if roles and roles[-1].name == "plant" and roles[-1].proc.poll() == 0 else 0.0
        codes = {r.name: r.stop(grace) for r in reversed(roles)}
        sel.close()
    report = build_report(run_dir)
    if report["steps"] < steps:
        raise DemoError(f"the plant stopped after {report['steps']} of {steps} steps; "
                        f"see the logs in {run_dir}")
    report["wall_s"] = time.monotonic() - started
    report.update(classical_comparison(cfg, controller, steps, report, run_dir))
    report = {**run_record(cfg, overrides(sets or [])), "rt_layout": rt, **report}
    write_config(run_dir, cfg)
    report["exit_codes"] = codes
    (run_dir / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    return report


def build_report(run_dir: Path) -> dict[str, Any]:
    reports = {r: json.loads((run_dir / f"{r}.json").read_text()) for r in ("plant", "edge", "cloud")}
    links = {}
    for src, dst in LINKS:
        sent = reports[src]["links"][dst]["sent"]
        recv = reports[dst]["links"][src]
        lost = sent - recv["received"] - recv["rejected"]
        injected = recv.get("injected", {})
        lost += injected.get("duplicated", 0)  # a duplicate is one more datagram to account for
        links[f"{src}->{dst}"] = {"sent": sent, "received": recv["received"],
                                  "rejected": recv["rejected"], "lost": lost,
                                  "duplicated": injected.get("duplicated", 0),
                                  "injected": injected,
                                  "rejected_by_reason": recv["rejected_by_reason"]}
    transitions = account_transitions(reports["edge"], reports["cloud"])
    log = np.load(run_dir / "edge_steps.npz")
    cost, source, version = log["cost"], log["source"], log["version"]
    n = len(cost)
    q = cost[-max(1, n // 4) :] if n else cost
    edge = reports["edge"]["edge"]
    return {
        "steps": reports["plant"]["steps"], "pacing": reports["plant"]["pacing"],
        "sync": reports["edge"].get("sync", {}),
        "weights_in_flight_us": reports["edge"].get("weights_in_flight_us", {}),
        "control_hz": reports["plant"]["control_hz"],
        "missed_deadlines": reports["plant"]["missed_deadlines"],
        "overruns": reports["plant"]["overruns"],
        "longest_miss_run": reports["plant"]["longest_miss_run"],
        "damage_after_stall": reports["plant"]["resets_after_stall"],
        "weights_installed": edge["counters"]["installs"],
        "final_weight_version": edge["weight_version"],
        "cost_last_quarter": float(q.mean()) if n else None,
        "cost_by_source": {name: float(cost[source == i].mean()) if np.any(source == i) else None
                           for i, name in enumerate(tr.SOURCE_NAMES)},
        "damage_events": edge["counters"]["damage"],
        "updates": reports["cloud"]["updates"], "dropped_updates": reports["cloud"]["dropped_updates"],
        "updates_per_step": reports["cloud"]["updates"] / max(1, reports["plant"]["steps"]),
        "latency_us": edge["latency"], "links": links, "transitions": transitions,
        "scheduling": {r: reports[r].get("scheduling", {}) for r in reports},
        "versions_seen": sorted({int(v) for v in np.unique(version)}) if n else [],
    }



def classical_comparison(cfg, controller: str, steps: int, report: dict, run_dir: Path) -> dict:
    """The classical controller alone, in process, on the same seed and reference: its
    last-quarter cost beside the demo's (written to classical_steps.npz for cost.png)."""
    from crl2rt.drivers.classical import run_classical

    alone = run_classical(cfg, controller, steps)
    np.savez_compressed(run_dir / "classical_steps.npz", cost=alone.costs)
    ours, theirs = report["cost_last_quarter"], alone.cost_last_quarter()
    return {"classical_cost_last_quarter": theirs, "classical_damage_events": alone.damage_events,
            "improvement_pct": 100.0 * (1.0 - ours / theirs) if ours is not None and theirs else None}


def account_transitions(edge: dict, cloud: dict) -> dict[str, Any]:
    """Every transition row: made by the edge = sent + unsent (no cloud link yet) + dropped (the
    plant held another action over its step, which the row could not express; ``amended`` rows
    were rewritten to it and sent); sent = received by the cloud + not received (in TRANSITIONS
    datagrams lost or rejected: the link counters give those by reason; a corrupted datagram's
    rows cannot be counted by the cloud, so rows are split no further); received = trained on
    (observed by the learner's replay)."""
    rows = edge["rows"]
    made, sent, unsent = rows["made"], edge["transitions_sent"], rows["unsent"]
    dropped = rows.get("dropped", 0)
    received, trained = cloud["rows"], cloud["trained_on"]
    return {"made": made, "sent": sent, "unsent": unsent, "dropped": dropped,
            "amended": rows.get("amended", 0), "received": received,
            "not_received": sent - received, "trained_on": trained,
            "reconciled": (made == sent + unsent + dropped and received == trained
                           and 0 <= received <= sent)}
