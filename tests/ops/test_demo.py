"""End to end: the three real role processes on loopback, in sync (the demo's default),
lockstep and realtime pacing; counters reconcile; a config or pacing mismatch is refused."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from crl2rt.config import load_config
from crl2rt.ops import scheduling
from crl2rt.ops.demo import free_ports, run_demo

pytest.importorskip("torch")


def _reconciled(report: dict, tail: int = 20) -> None:
    for name, c in report["links"].items():
        assert c["sent"] == c["received"] + c["rejected"] + c["lost"], name
        assert c["received"] > 0 and c["rejected"] == 0, name
        assert 0 <= c["lost"] <= max(tail, c["sent"] // 50), name  # only a tail after shutdown


@pytest.mark.slow
def test_the_demo_runs_sync_by_default_and_reports_against_the_controller_alone(tmp_path):
    """At a few thousand steps the actor has not learned yet (issue 21's target is at the
    demo's default step count): here the keys, their types, and the trainer's real pace."""
    steps = 2000
    report = run_demo(steps, tmp_path / "demo")
    assert report["exit_codes"] == {"plant": 0, "edge": 0, "cloud": 0}
    assert report["pacing"] == "sync" and report["steps"] == steps
    for key in ("classical_cost_last_quarter", "cost_last_quarter", "improvement_pct",
                "updates_per_step"):
        assert isinstance(report[key], float) and report[key] == report[key], key  # not NaN
    assert report["classical_cost_last_quarter"] > 0 and report["cost_last_quarter"] > 0
    expected = 100 * (1 - report["cost_last_quarter"] / report["classical_cost_last_quarter"])
    assert report["improvement_pct"] == pytest.approx(expected)
    # in sync the cloud trains on every batch before the edge answers: the ratio asked for
    utd = load_config(condition="load1-60hz").runner.updates_per_step
    assert report["updates_per_step"] == pytest.approx(utd, abs=0.02)
    assert report["sync"]["held"] > 0 and report["sync"]["hold_timeouts"] == 0
    assert report["weights_installed"] >= 1 and report["damage_events"] == 0
    _reconciled(report)
    rows = report["transitions"]
    assert rows["reconciled"] and rows["trained_on"] == rows["received"]
    assert rows["not_received"] <= 2 * 4
    saved = json.loads((tmp_path / "demo" / "report.json").read_text())
    assert saved["improvement_pct"] == report["improvement_pct"]
    assert (tmp_path / "demo" / "classical_steps.npz").exists()


@pytest.mark.slow
def test_three_processes_run_lockstep_and_the_counters_reconcile(tmp_path):
    # publish often so a few thousand steps see several weight versions installed; the trainer
    # at its default nice 10 gets next to no CPU when something else keeps both cores busy
    # (a run beside this suite installed no weights in its 5000 steps), so here it runs at 0
    report = run_demo(5000, tmp_path / "demo", pacing="lockstep", sets=["runner.publish_every=5"],
                      cloud_args=("--nice", "0"))
    assert report["exit_codes"] == {"plant": 0, "edge": 0, "cloud": 0}
    assert report["steps"] == 5000 and report["pacing"] == "lockstep"
    assert report["weights_installed"] >= 1
    _reconciled(report)
    assert report["links"]["plant->edge"]["received"] >= 5000
    assert report["damage_events"] == 0
    rows = report["transitions"]
    assert rows["reconciled"] and rows["made"] in (5000, 5001)  # the reading after the last step
    assert rows["trained_on"] == rows["received"]
    assert rows["not_received"] <= 2 * 4  # at most the batches in flight at shutdown
    saved = json.loads((tmp_path / "demo" / "report.json").read_text())
    assert saved["steps"] == 5000 and (tmp_path / "demo" / "edge_steps.npz").exists()
    for key in ("steps", "control_hz", "weights_installed", "cost_last_quarter"):
        assert key in report


@pytest.mark.slow
def test_realtime_pacing_runs_on_the_wall_clock(tmp_path):
    report = run_demo(2000, tmp_path / "rt", pacing="realtime")
    assert report["steps"] == 2000 and report["pacing"] == "realtime"
    # 2000 steps at 2000 Hz take about a second of wall time, whatever the machine's speed
    assert 0.5 < 2000 / report["control_hz"] < 30
    assert report["missed_deadlines"] <= report["steps"]  # counted, not asserted: timing is noisy
    assert report["longest_miss_run"] <= report["missed_deadlines"]
    assert report["damage_after_stall"] <= report["damage_events"]
    for name, c in report["links"].items():
        assert c["sent"] == c["received"] + c["rejected"] + c["lost"], name


def _mismatch(plant_args: list[str], edge_args: list[str]):
    p_edge, p_plant = free_ports(2)
    common = [sys.executable, "-m", "crl2rt.cli.roles"]
    edge = subprocess.Popen([*common, "edge", "--bind", f"127.0.0.1:{p_edge}", "--plant",
                             f"127.0.0.1:{p_plant}", "--no-cloud", *edge_args],
                            stderr=subprocess.PIPE, text=True)
    plant = subprocess.run([*common, "plant", "--bind", f"127.0.0.1:{p_plant}", "--edge",
                            f"127.0.0.1:{p_edge}", "--steps", "100", *plant_args],
                           capture_output=True, text=True, timeout=120)
    edge_err = edge.communicate(timeout=60)[1]
    return plant.returncode, plant.stderr, edge.returncode, edge_err


def test_a_role_with_another_config_is_refused_on_both_sides():
    plant_code, plant_err, edge_code, edge_err = _mismatch(["--set", "seed=7"], [])
    assert plant_code == 2 and "config" in plant_err
    assert edge_code == 2 and "config" in edge_err


def test_a_plant_and_an_edge_paced_differently_are_refused_on_both_sides():
    plant_code, plant_err, edge_code, edge_err = _mismatch(["--pacing", "realtime"],
                                                           ["--pacing", "sync"])
    assert plant_code == 2 and "--pacing" in plant_err and "'sync'" in plant_err
    assert edge_code == 2 and "--pacing" in edge_err and "'realtime'" in edge_err


@pytest.mark.slow
def test_faults_on_every_link_are_rejected_counted_and_survived(tmp_path):
    faults = "loss=0.1,dup=0.05,reorder=0.05,corrupt=0.01"
    report = run_demo(3000, tmp_path / "faulty", pacing="lockstep", faults=faults,
                      sets=["runner.publish_every=5"])
    assert report["steps"] == 3000 and report["damage_events"] == 0
    assert report["weights_installed"] >= 1  # chunked weights get through a lossy link
    framing = ("crc", "length", "version", "magic", "type", "truncated", "oversize")
    for name, c in report["links"].items():
        inj, rej = c["injected"], c["rejected_by_reason"]
        assert sum(rej.get(r, 0) for r in framing) == inj.get("corrupted", 0), name  # none got in
        assert rej.get("duplicate", 0) <= inj.get("duplicated", 0), name
        # every datagram accounted for: sent + duplicates = received + rejected + lost
        assert c["sent"] + c["duplicated"] == c["received"] + c["rejected"] + c["lost"], name
        assert c["lost"] >= inj.get("dropped", 0), name
        assert c["lost"] - inj.get("dropped", 0) <= max(20, c["sent"] // 50), name  # the tail
    rows = report["transitions"]
    assert rows["reconciled"] and rows["made"] in (3000, 3001) and rows["not_received"] > 0  # lossy


@pytest.mark.skipif(not scheduling.can_realtime(), reason="SCHED_FIFO needs root or CAP_SYS_NICE")
def test_rt_layout_runs_the_control_loop_pinned_under_fifo(tmp_path):
    report = run_demo(2000, tmp_path / "rt", pacing="realtime", rt=True)
    sched = report["scheduling"]
    assert sched["plant"]["policy"] == sched["edge"]["policy"] == "fifo"
    assert sched["edge"]["priority"] > sched["plant"]["priority"]
    assert sched["plant"]["cpus"] == sched["edge"]["cpus"] and len(sched["plant"]["cpus"]) == 1
    assert sched["cloud"]["policy"] == "other" and sched["cloud"]["nice"] > 0
    if len(os.sched_getaffinity(0)) > 1:
        assert not set(sched["cloud"]["cpus"]) & set(sched["plant"]["cpus"])
