"""The Python API: keyword arguments only, the same results as the drivers they call."""

from __future__ import annotations

import numpy as np
import pytest

from crl2rt import api
from crl2rt.drivers.classical import run_classical


def test_arguments_are_keywords_only():
    with pytest.raises(TypeError):
        api.load("load2-40hz")  # a condition cannot be taken for a config path


def test_load_applies_condition_overrides_controller_and_seed():
    cfg = api.load(condition="load2-40hz", overrides={"learner.actor_lr": 1e-5},
                   controller="mrac", seed=7)
    assert cfg.condition.name == "load2-40hz" and cfg.learner.actor_lr == 1e-5
    assert cfg.edge.controller == "mrac" and cfg.seed == 7


def test_run_classical_only_is_the_classical_controller_alone():
    log = api.run(condition="load1-40hz", controller="apid", steps=600, classical_only=True,
                  pacing="lockstep", seed=2)
    alone = run_classical(api.load(condition="load1-40hz", seed=2), "apid", 600)
    np.testing.assert_array_equal(log.costs, alone.costs)
    assert log.summary()["updates"] == 0
