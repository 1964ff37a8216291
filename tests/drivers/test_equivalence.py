"""The same seed, condition and controller in ``sync`` pacing: three processes over UDP and the
three role cores in one process compute the same thing, step for step, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from crl2rt.config import load_config
from crl2rt.drivers import inprocess
from crl2rt.ops.demo import run_demo

pytest.importorskip("torch")

SETS = ["runner.updates_per_step=0.5", "runner.publish_every=10", "seed=3"]


@pytest.mark.slow
def test_three_processes_over_udp_equal_the_cores_in_process(tmp_path):
    steps = 1500
    report = run_demo(steps, tmp_path, "load1-60hz", "pid", pacing="sync", sets=SETS)
    udp = np.load(tmp_path / "edge_steps.npz")
    cfg = load_config(condition="load1-60hz", overrides={
        "runner.updates_per_step": 0.5, "runner.publish_every": 10, "seed": 3})
    local = inprocess.run(cfg, "pid", steps, pacing="sync", device="cpu")
    assert report["steps"] == steps and len(udp["cost"]) == local.steps == steps
    np.testing.assert_array_equal(udp["step"], local.steps_of_rows)
    np.testing.assert_array_equal(udp["source"], local.sources)
    np.testing.assert_array_equal(udp["version"], local.versions)  # installed at the same steps
    np.testing.assert_array_equal(udp["cost"], local.costs)  # bit for bit
    assert local.versions[-1] >= 10  # weights went round many times
    assert report["sync"]["hold_timeouts"] == 0 and report["sync"]["held"] > 0


def test_a_silent_cloud_does_not_hang_a_sync_loop():
    """The cloud dies at step 300: the edge's watchdog releases the held ACTION, the edge goes
    classical-only, and the plant runs its every step."""
    from crl2rt.cloud.learner import Learner
    from crl2rt.drivers.inprocess import CLOUD, Stack

    cfg = load_config(condition="load1-60hz", overrides={"runner.publish_every": 10})
    stack = Stack(cfg, 1200, learner=Learner(cfg, "cpu"))
    stack.run_until(lambda: stack.plant.k >= 300)
    assert stack.edge.node.counters.installs > 0 and not stack.edge.cloud_silent
    del stack.net.cores[CLOUD]  # dead: what is sent to it is lost
    stack.run_until(lambda: stack.plant.finished)
    edge = stack.edge
    assert stack.plant.k == 1200 and stack.plant.failure is None
    assert edge.cloud_silent and edge.cloud_silent_events == 1
    assert edge.node.mode == "classical-only"
    assert edge.node.counters.steps == 1200 and edge.sync_counts["hold_timeouts"] == 0
