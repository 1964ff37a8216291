"""The fast integrator agrees with SciPy Radau; bad actions are refused before integration."""

from __future__ import annotations

import numpy as np
import pytest

from crl2rt.bench.plant import closed_loop
from crl2rt.config import load_config
from crl2rt.errors import ConfigError, PlantInputError
from crl2rt.plant.integrators import make_integrator
from crl2rt.plant.simulator import Plant


@pytest.mark.slow
@pytest.mark.parametrize("condition", ["load1-60hz", "load2-40hz"])
def test_fast_integrator_matches_radau_reference_in_closed_loop(condition):
    cfg = load_config(condition=condition)
    fast, _ = closed_loop(cfg, "fast", 300)
    ref, _ = closed_loop(cfg, "radau", 300)
    assert np.max(np.abs(fast[:, 0:4] - ref[:, 0:4])) <= 1e-4
    assert np.max(np.abs(fast[:, 4:8] - ref[:, 4:8])) <= 1e-3


def test_more_substeps_converge_towards_the_reference(cfg):
    ref, _ = closed_loop(cfg.replace(**{"sim.substeps": 64}), "fast", 100)
    coarse, _ = closed_loop(cfg.replace(**{"sim.substeps": 4}), "fast", 100)
    fine, _ = closed_loop(cfg.replace(**{"sim.substeps": 16}), "fast", 100)
    assert np.max(np.abs(fine - ref)[:, :4]) < np.max(np.abs(coarse - ref)[:, :4])


@pytest.mark.parametrize("bad", [[np.nan, 0, 0, 0], [0, np.inf, 0, 0], [0, 0, 0, -np.inf]])
def test_non_finite_action_is_refused_and_state_untouched(cfg, bad):
    plant = Plant(cfg)
    plant.step(np.full(4, 0.5))
    before = plant.x.copy()
    with pytest.raises(PlantInputError, match="non-finite"):
        plant.step(np.array(bad, dtype=float))
    assert np.array_equal(plant.x, before) and plant.step_index == 1


def test_misshapen_action_is_refused(cfg):
    with pytest.raises(PlantInputError, match="shape"):
        Plant(cfg).step(np.zeros(3))


def test_out_of_range_action_is_clamped(cfg):
    a, b = Plant(cfg), Plant(cfg)
    a.step(np.full(4, 5.0))
    b.step(np.full(4, 1.0))
    assert np.array_equal(a.x, b.x)


def test_unknown_integrator_names_the_valid_ones(cfg):
    with pytest.raises(ConfigError, match="fast"):
        make_integrator(cfg.sim, np.zeros(40), "euler")


def test_fast_plant_step_does_not_grow_memory(cfg):
    import tracemalloc

    plant = Plant(cfg)
    action = np.full(4, 0.3)
    for _ in range(50):
        plant.step(action)
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    for _ in range(2000):
        plant.step(action)
    grown = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    assert grown < 1024
