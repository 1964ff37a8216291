"""Kill the cloud mid-run: the edge goes classical-only within 100 cycles and the plant keeps
its clock; a cloud restarted from its periodic checkpoint re-handshakes, new weights arrive,
and learning continues from where the checkpoint left it.

The plant and the edge run in realtime pacing (the edge is told so too: the handshake compares
them). The control loop runs in the real-time layout where the OS allows it (as `crl2rt demo --rt`).
Without it, the 2-core host can starve the edge for several milliseconds while the trainer
restarts: the plant then runs open loop on the held action for that long, and ten or more such
steps have pushed a wing past 90° (a CI run, 2026-12-16). Damage is still never allowed, except
right after such a stall, which the plant reports with it."""

from __future__ import annotations

import json
import selectors
import signal
import time

import pytest

from crl2rt.ops import scheduling
from crl2rt.ops.demo import Role, free_ports

pytest.importorskip("torch")


def _pump_until(sel, done, what, seconds=120.0):
    """Pump until ``done()``; a clear failure, not a hung suite, if it never comes."""
    deadline = time.monotonic() + seconds
    while not done():
        assert time.monotonic() < deadline, f"no {what} within {seconds:g} s"
        _pump(sel, 0.2)


def _pump(sel, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        for key, _ in sel.select(0.05):
            key.data.read()


@pytest.mark.slow
def test_killed_cloud_falls_back_then_resumes_from_its_checkpoint(tmp_path):
    p_plant, p_edge, p_cloud = free_ports(3)
    a = {"plant": f"127.0.0.1:{p_plant}", "edge": f"127.0.0.1:{p_edge}", "cloud": f"127.0.0.1:{p_cloud}"}
    common = ["--status", "--set", "runner.publish_every=5"]
    ckpt = tmp_path / "learner.pt"
    sel = selectors.DefaultSelector()
    roles = []
    layout = scheduling.rt_layout() if scheduling.can_realtime() else {}

    def start(name, argv):
        r = Role(name, [*common, *layout.get(name, ()), "--bind", a[name],
                        "--report", str(tmp_path / f"{name}.json"), *argv], tmp_path)
        sel.register(r.proc.stdout, selectors.EVENT_READ, r)
        roles.append(r)
        return r

    cloud_args = ["--edge", a["edge"], "--checkpoint", str(ckpt), "--checkpoint-every-s", "0.5"]
    try:
        cloud = start("cloud", cloud_args)
        _pump(sel, 0.1)
        _pump_until(sel, lambda: cloud.status, "status from the cloud")
        edge = start("edge", ["--plant", a["plant"], "--cloud", a["cloud"], "--pacing", "realtime"])
        _pump_until(sel, lambda: edge.status.get("cloud_ready"), "cloud handshake")
        plant = start("plant", ["--edge", a["edge"], "--pacing", "realtime", "--steps", "40000"])
        _pump_until(sel, lambda: edge.status.get("weight_version", 0) >= 2 and ckpt.exists(),
                    "second weight version and checkpoint (is the host too busy to train?)")
        cloud.proc.send_signal(signal.SIGKILL)
        cloud.proc.wait()
        _pump(sel, 2.5)
        assert edge.status["mode"] == "classical-only" and edge.status["cloud_silent"]
        version_before = edge.status["weight_version"]
        sel.unregister(cloud.proc.stdout)
        roles.remove(cloud)
        cloud = start("cloud", [*cloud_args, "--resume", str(ckpt)])
        # heard again, and a newer version installed; the mode may still be classical-only for a
        # while when the guard holds the actor off (a trip or an audit: edge/guard.py)
        _pump_until(sel, lambda: (edge.status.get("cloud_silent") is False
                                  and edge.status.get("weight_version", 0) > version_before),
                    "new weights from the restarted cloud", 60)
        plant.proc.wait(60)
    finally:
        for r in reversed(roles):
            r.stop(grace=10)
        sel.close()
    edge_report = json.loads((tmp_path / "edge.json").read_text())
    plant_report = json.loads((tmp_path / "plant.json").read_text())
    silences = [e for e in edge_report["cloud_events"] if e["silent"]]
    assert silences, edge_report["cloud_events"]
    assert silences[0]["steps_since_heard"] <= 100  # classical-only within 100 control cycles
    assert edge_report["links"]["cloud"]["sessions"] == 1  # the restart was seen as one
    assert plant_report["steps"] == 40000 and plant_report["watchdog_zero"] == 0
    if layout:
        assert plant_report["scheduling"]["policy"] == edge_report["scheduling"]["policy"] == "fifo"
    # no damage but one the plant puts down to a stall of the host just before it
    assert edge_report["edge"]["counters"]["damage"] == plant_report["resets"]
    assert all(e["after_miss_burst"] for e in plant_report["reset_events"]), (
        plant_report["reset_events"], edge_report["damage_events"])
