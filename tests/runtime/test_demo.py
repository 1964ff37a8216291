"""End to end: the three real role processes on loopback, lockstep, counters reconcile."""

from __future__ import annotations

import json

import pytest

from crl2rt.runtime.demo import run_demo

pytest.importorskip("torch")


@pytest.mark.slow
def test_three_processes_run_lockstep_and_the_counters_reconcile(tmp_path):
    # publish often so a few thousand steps see several weight versions installed
    report = run_demo(3000, tmp_path / "demo", sets=["runner.publish_every=20"])
    assert report["exit_codes"] == {"plant": 0, "edge": 0, "cloud": 0}
    assert report["steps"] == 3000
    assert report["weights_installed"] >= 1
    for name, c in report["links"].items():
        assert c["sent"] == c["received"] + c["rejected"] + c["lost"], name
        assert c["received"] > 0 and c["rejected"] == 0, name
        assert 0 <= c["lost"] <= 20, name  # only the tail the receiver no longer read
    assert report["links"]["plant->edge"]["received"] >= 3000
    assert report["damage_events"] == 0
    saved = json.loads((tmp_path / "demo" / "report.json").read_text())
    assert saved["steps"] == 3000 and (tmp_path / "demo" / "edge_steps.npz").exists()
    for key in ("steps", "control_hz", "weights_installed", "cost_last_quarter"):
        assert key in report
