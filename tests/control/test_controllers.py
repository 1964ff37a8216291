"""Classical controllers: clamp, anti-windup, MIT-rule direction, RLS identification, registry."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from crl2rt.control.controllers import CONTROLLERS, make_controller
from crl2rt.errors import ConfigError

DT = 0.0005


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_output_is_clamped_to_unit_box(cfg, name):
    ctrl = make_controller(name, cfg.controllers)
    out = np.empty(4)
    ref = np.array([3.0, -3.0, 1.0, -1.0])
    for _ in range(5):
        ctrl.act(ref, ref, np.zeros(4), DT, out)
        assert np.all(np.abs(out) <= 1.0)
    assert out[0] == 1.0 and out[1] == -1.0


def test_pid_terms_follow_table_2_gains(cfg):
    pid = make_controller("pid", cfg.controllers)
    out = np.empty(4)
    pid.act(np.full(4, 0.1), np.zeros(4), np.zeros(4), DT, out)  # first call: no derivative
    g = cfg.controllers.pid
    assert out[0] == pytest.approx(g.kp * 0.1 + g.ki * 0.1 * DT)
    pid.act(np.full(4, 0.2), np.zeros(4), np.zeros(4), DT, out)
    assert out[0] == pytest.approx(g.kp * 0.2 + g.ki * 0.3 * DT + g.kd * 0.1 / DT)


def test_integral_does_not_wind_up_while_saturated(cfg):
    pid = make_controller("pid", cfg.controllers)
    out = np.empty(4)
    for _ in range(10_000):
        pid.act(np.full(4, 5.0), np.zeros(4), np.zeros(4), DT, out)  # saturated at +1
    assert np.all(pid.core.integral == 0.0)  # frozen while saturated in the error's direction
    pid.act(np.zeros(4), np.zeros(4), np.full(4, 0.01), DT, out)
    pid.act(np.zeros(4), np.zeros(4), np.full(4, 0.01), DT, out)
    assert np.all(out < 0)  # recovers at once: no stored wind-up


def test_integral_is_bounded_by_its_limit(cfg):
    pid = make_controller("pid", dataclasses.replace(
        cfg.controllers,
        pid=cfg.controllers.pid.__class__(kp=0.0, ki=1e-6, kd=0.0, integral_limit=0.01)))
    out = np.empty(4)
    for _ in range(1000):
        pid.act(np.full(4, 1.0), np.zeros(4), np.zeros(4), DT, out)
    assert np.all(pid.core.integral == pytest.approx(0.01))


def test_apid_gains_grow_under_persistent_error(cfg):
    apid = make_controller("apid", cfg.controllers)
    out = np.empty(4)
    kp0 = apid.core.kp.copy()
    for _ in range(1000):
        apid.act(np.full(4, 0.3), np.zeros(4), np.zeros(4), DT, out)
    assert np.all(apid.core.kp > kp0)
    assert np.all(apid.core.ki > cfg.controllers.apid.ki)


def test_apid_gains_stay_bounded_and_reset(cfg):
    apid = make_controller("apid", cfg.controllers)
    apid.rate = 1e3
    out = np.empty(4)
    for _ in range(200):
        apid.act(np.full(4, 0.5), np.zeros(4), np.zeros(4), DT, out)
    factor = cfg.controllers.apid.gain_max_factor
    assert np.all(apid.core.kp <= factor * cfg.controllers.apid.kp + 1e-12)
    apid.reset()
    assert np.all(apid.core.kp == cfg.controllers.apid.kp)


def test_mrac_identifies_an_arx_plant_by_rls(cfg):
    mrac = make_controller("mrac", cfg.controllers)
    a0, a1, b, c = 1.9, -0.95, 0.05, 0.001
    rng = np.random.default_rng(0)
    y = np.zeros((3, 4))
    out = np.empty(4)
    for k in range(3000):
        ref = 0.5 * np.sin(2 * np.pi * k / 200) * np.ones(4)
        mrac.measure(y[0])
        mrac.act(ref, ref, y[0], DT, out)
        applied = np.clip(out + rng.normal(0, 0.05, 4), -1, 1)  # another controller's action
        mrac.observe(applied)
        y = np.roll(y, 1, axis=0)
        y[0] = a0 * y[1] + a1 * y[2] + b * applied + c
    assert np.allclose(mrac.theta, [a0, a1, b, c], atol=1e-3)


def test_mrac_covariance_stays_symmetric_and_positive_under_poor_excitation(cfg):
    """A pure sinusoid excites the AR model poorly: forgetting winds P up in the unexcited
    directions. P must stay symmetric and positive definite (it once drifted indefinite after
    about 25 000 steps and the estimate of b changed sign: a cost burst of 10-35x)."""
    mrac = make_controller("mrac", cfg.controllers)
    a0, a1, b, c = 1.9, -0.95, 0.05, 0.001
    y = np.zeros((3, 4))
    out = np.empty(4)
    worst_asym, least_eig = 0.0, np.inf
    for k in range(60_000):
        ref = 0.5 * np.sin(2 * np.pi * k / 100) * np.ones(4)
        mrac.measure(y[0])
        mrac.act(ref, ref, y[0], DT, out)
        mrac.observe(out)
        y = np.roll(y, 1, axis=0)
        y[0] = a0 * y[1] + a1 * y[2] + b * out + c
        if k % 500 == 499:
            p = mrac.cov
            worst_asym = max(worst_asym, float(np.max(np.abs(p - p.transpose(0, 2, 1)))))
            least_eig = min(least_eig, float(np.min(np.linalg.eigvalsh(p))))
    assert worst_asym == 0.0
    assert least_eig > 0.0
    assert np.allclose(mrac.theta[:, 2], b, rtol=0.05)


def test_mrac_on_the_plant_keeps_a_positive_definite_covariance():
    """The real plant at 20 Hz: the old update drove P indefinite within 30 000 steps."""
    from crl2rt.config import load_config
    from crl2rt.drivers.classical import advance
    from crl2rt.edge.node import EdgeNode
    from crl2rt.plant.simulator import Plant

    cfg = load_config(condition="load1-20hz")
    plant, node = Plant(cfg), EdgeNode(cfg, controller="mrac", classical_only=True)
    phi = plant.reset()
    node.reset(phi)
    least_eig, b_range = np.inf, [np.inf, -np.inf]
    for k in range(40_000):
        phi = advance(plant, node, node.step(k, phi, 0.0), k)
        if k % 250 == 249:
            least_eig = min(least_eig, float(np.min(np.linalg.eigvalsh(node.controller.cov))))
            b_est = node.controller.theta[:, node.controller.order]
            b_range = [min(b_range[0], b_est.min()), max(b_range[1], b_est.max())]
    assert least_eig > 0.0
    assert b_range[0] > 0.05 and b_range[1] < 0.15  # b near 0.084 throughout, never a burst


def test_unknown_controller_lists_the_registry(cfg):
    with pytest.raises(ConfigError, match="apid"):
        make_controller("lqr", cfg.controllers)


def test_the_registry_and_the_config_take_their_names_from_paper_controllers():
    from crl2rt.config.schema import EdgeConfig
    from crl2rt.paper import CONTROLLERS as NAMES

    assert tuple(CONTROLLERS) == NAMES
    # the paper's three by their class's name; mrac-paper is the MRAC class (tests/control/test_mrac_paper.py)
    assert all(CONTROLLERS[name].name == name for name in ("pid", "apid", "mrac"))
    assert CONTROLLERS["mrac-paper"] is CONTROLLERS["mrac"]
    field = next(f for f in dataclasses.fields(EdgeConfig) if f.name == "controller")
    assert field.metadata["choices"] == NAMES


def _drive(ctrl, steps: int) -> None:
    out, rng, phi = np.empty(4), np.random.default_rng(0), np.zeros(4)
    for k in range(steps):
        ref = np.full(4, 0.5 * np.sin(0.05 * k))
        ctrl.measure(phi)
        ctrl.act(ref, ref, phi, DT, out)
        ctrl.observe(out)
        phi = 0.9 * phi + 0.05 * out + 0.001 * rng.standard_normal(4)


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_adapted_names_live_state_that_the_life_moves(cfg, name):
    """What the edge restores after condemned weights: state the life moves, and the
    controller's own arrays (written into, the controller acts otherwise); PID adapts nothing."""
    restored, kept = (make_controller(name, cfg.controllers) for _ in range(2))
    start = [a.copy() for a in restored.adapted]
    _drive(restored, 200)
    _drive(kept, 200)
    moved = [not np.array_equal(a, s) for a, s in zip(restored.adapted, start, strict=True)]
    assert (name == "pid") == (len(moved) == 0) and all(moved)
    for live, saved in zip(restored.adapted, start, strict=True):
        np.copyto(live, saved)
    ref, phi, a, b = np.full(4, 0.3), np.full(4, 0.1), np.empty(4), np.empty(4)
    restored.act(ref, ref, phi, DT, a)
    kept.act(ref, ref, phi, DT, b)
    assert np.array_equal(a, b) == (name == "pid")
