"""The classical-only fast path (drivers/classical.py, what the experiment matrix runs for the
controllers alone) computes what the three role cores compute in process, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from crl2rt.config import load_config
from crl2rt.drivers import inprocess
from crl2rt.drivers.classical import run_classical
from crl2rt.protocol import rows as tr

STEPS = 1500


@pytest.mark.parametrize("controller", ["pid", "mrac"])
@pytest.mark.parametrize("damage_deg", [None, 20], ids=["no-damage", "damage-at-20deg"])
def test_the_fast_path_equals_the_role_cores_step_for_step(controller, damage_deg):
    """At a 20° damage limit each life ends in damage within a few steps (hundreds of resets):
    the new life's plant at rest, controller and CPG reset, the same in both."""
    overrides = {"task.damage_deg": damage_deg} if damage_deg else None
    cfg = load_config(condition="load1-60hz", overrides=overrides)
    fast = run_classical(cfg, controller, STEPS)
    cores = inprocess.run(cfg, controller, STEPS, classical_only=True, pacing="lockstep")
    np.testing.assert_array_equal(cores.costs, fast.costs)  # bit for bit
    np.testing.assert_array_equal(cores.steps_of_rows, np.arange(STEPS))  # one row a step
    assert cores.damage_events == fast.damage_events
    assert (fast.damage_events > 100) == bool(damage_deg)
    assert cores.wire["plant"]["resets"] == fast.damage_events
    assert cores.updates == 0 and np.all(cores.versions == 0)
    assert np.all(cores.sources == tr.SOURCE_ALONE)  # the classical controller alone
    assert cores.cost_last_quarter() == fast.cost_last_quarter()


@pytest.mark.parametrize("pacing", ["sync", "realtime"])
def test_without_a_cloud_or_faults_every_pacing_is_the_same_loop(pacing):
    """No cloud to wait for and an edge that answers at once: sync holds nothing and realtime
    misses no deadline, so both are the classical loop too."""
    cfg = load_config(condition="load1-60hz")
    fast = run_classical(cfg, "apid", 1000)
    cores = inprocess.run(cfg, "apid", 1000, classical_only=True, pacing=pacing)
    np.testing.assert_array_equal(cores.costs, fast.costs)
    plant = cores.wire["plant"]
    assert plant["missed_deadlines"] == 0 and plant["resends"] == 0
    assert cores.wire["sync"]["held"] == 0
