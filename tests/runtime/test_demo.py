"""End to end: the three real role processes on loopback, lockstep, counters reconcile."""

from __future__ import annotations

import json
import os

import pytest

from crl2rt.runtime import scheduling
from crl2rt.runtime.demo import run_demo

pytest.importorskip("torch")


@pytest.mark.slow
def test_three_processes_run_lockstep_and_the_counters_reconcile(tmp_path):
    # publish often so a few thousand steps see several weight versions installed; the trainer
    # at its default nice 10 gets next to no CPU when something else keeps both cores busy
    # (a run beside this suite installed no weights in its 5000 steps), so here it runs at 0
    report = run_demo(5000, tmp_path / "demo", sets=["runner.publish_every=5"],
                      cloud_args=("--nice", "0"))
    assert report["exit_codes"] == {"plant": 0, "edge": 0, "cloud": 0}
    assert report["steps"] == 5000
    assert report["weights_installed"] >= 1
    for name, c in report["links"].items():
        assert c["sent"] == c["received"] + c["rejected"] + c["lost"], name
        assert c["received"] > 0 and c["rejected"] == 0, name
        assert 0 <= c["lost"] <= max(20, c["sent"] // 50), name  # only a tail after shutdown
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


def test_a_role_with_another_config_is_refused_on_both_sides(tmp_path):
    import subprocess
    import sys

    from crl2rt.runtime.demo import free_ports

    p_edge, p_plant = free_ports(2)
    common = [sys.executable, "-m", "crl2rt.cli.roles"]
    edge = subprocess.Popen([*common, "edge", "--bind", f"127.0.0.1:{p_edge}", "--plant",
                             f"127.0.0.1:{p_plant}", "--no-cloud"], stderr=subprocess.PIPE, text=True)
    plant = subprocess.run([*common, "plant", "--bind", f"127.0.0.1:{p_plant}", "--edge",
                            f"127.0.0.1:{p_edge}", "--steps", "100", "--set", "seed=7"],
                           capture_output=True, text=True, timeout=120)
    edge_err = edge.communicate(timeout=60)[1]
    assert plant.returncode == 2 and "config" in plant.stderr
    assert edge.returncode == 2 and "config" in edge_err


@pytest.mark.slow
def test_faults_on_every_link_are_rejected_counted_and_survived(tmp_path):
    faults = "loss=0.1,dup=0.05,reorder=0.05,corrupt=0.01"
    report = run_demo(3000, tmp_path / "faulty", faults=faults, sets=["runner.publish_every=5"])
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
