"""Dynamics: analytic Jacobian, rest, energy loss, left/right symmetry and the yaw load."""

from __future__ import annotations

import numpy as np
import pytest

from crl2rt.plant import dynamics
from crl2rt.plant.params import pack_params, spring_stiffness
from crl2rt.plant.simulator import Plant


def _random_state(rng):
    return np.concatenate([rng.normal(0, 0.8, 4), rng.normal(0, 0.5, 4),
                           rng.normal(0, 300, 4), rng.normal(0, 500, 4)])


@pytest.mark.parametrize("condition", ["load1-60hz", "load2-20hz"])
def test_jacobian_matches_finite_differences(condition):
    from crl2rt.config import load_config
    p = pack_params(load_config(condition=condition))
    rng = np.random.default_rng(3)
    for _ in range(5):
        x = _random_state(rng)
        x[4], x[5] = 0.79, -0.5  # inside the stop's smooth step and the yaw contact
        u = rng.uniform(-1, 1, 4)
        jac = dynamics.jacobian(0.0, x, u, p)
        num = np.empty_like(jac)
        for j in range(16):
            e = np.zeros(16)
            e[j] = 1e-7 * max(1.0, abs(x[j]))
            num[:, j] = (dynamics.rhs(0, x + e, u, p) - dynamics.rhs(0, x - e, u, p)) / (2 * e[j])
        assert np.max(np.abs(jac - num)) <= 1e-6 * np.max(np.abs(jac))


def test_spring_stiffness_follows_eq_16(cfg):
    assert spring_stiffness(60.0, 1.7e-7) == pytest.approx(4 * np.pi**2 * 3600 * 1.7e-7)
    assert pack_params(cfg)[0] == pytest.approx(spring_stiffness(60.0, 1.7e-7))


def test_zero_input_at_rest_stays_at_rest(cfg):
    plant = Plant(cfg)
    for _ in range(200):
        plant.step(np.zeros(4))
    assert np.all(plant.x == 0.0)


def test_free_motion_loses_energy(cfg):
    plant = Plant(cfg)
    x0 = np.zeros(16)
    x0[0:4] = 0.6
    plant.reset(x0)
    e0 = dynamics.mechanical_energy(plant.x, plant.params)
    energies = []
    for _ in range(40):
        for _ in range(50):
            plant.step(np.zeros(4))
        energies.append(dynamics.mechanical_energy(plant.x, plant.params))
    assert energies[-1] < 0.5 * e0
    assert max(energies) < e0


def _drive(cfg, steps=400):
    plant = Plant(cfg)
    t = np.arange(steps) * cfg.sim.dt
    for k in range(steps):
        plant.step(0.3 * np.sin(2 * np.pi * cfg.condition.frequency_hz * t[k]) * np.ones(4))
    return plant


def test_load1_left_and_right_wings_move_alike(cfg):
    plant = _drive(cfg)
    assert np.allclose(plant.x[[0, 2, 4, 6]], plant.x[[1, 3, 5, 7]], atol=1e-9)


def test_load2_yaw_mechanism_breaks_the_symmetry(cfg_load2):
    plant = _drive(cfg_load2)
    assert np.max(np.abs(plant.theta[[0, 2]] - plant.theta[[1, 3]])) > 1e-2


def test_pitch_stays_near_the_membrane_stop(cfg):
    plant = _drive(cfg, 1000)
    assert np.max(np.abs(plant.theta)) < cfg.plant.membrane.theta_lim + 0.3
