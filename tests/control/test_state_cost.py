"""State vector layout (Eq. 76) and the tracking cost / damage rule (Eq. 17)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crl2rt.control.cost import damage_limit_rad, is_damage, tracking_cost
from crl2rt.control.state import StateBuilder


def test_state_layout_is_pairs_oldest_first_then_commands(cfg):
    sb = StateBuilder(cfg.task)
    assert sb.dim == 80
    sb.reset(np.zeros(4))
    scale = cfg.task.angle_scale_rad
    for n in range(1, 11):
        sb.push(np.full(4, 0.01 * n), np.full(4, -0.1 * n))
    commands = np.arange(16, dtype=float).reshape(4, 4) * 0.1
    s = sb.build(commands, np.empty(80))
    pairs = s[:64].reshape(8, 8)
    # the last 8 pushes are n = 3..10, oldest first
    assert np.allclose(pairs[:, 0] * scale, 0.01 * np.arange(3, 11))
    assert np.allclose(pairs[:, 4], -0.1 * np.arange(3, 11))
    assert np.allclose(s[64:] * scale, commands.reshape(-1))


def test_state_build_does_not_allocate(cfg):
    import tracemalloc
    sb = StateBuilder(cfg.task)
    sb.reset(np.zeros(4))
    phi, act, cmds, out = np.zeros(4), np.zeros(4), np.zeros((4, 4)), np.empty(80)
    sb.push(phi, act)
    sb.build(cmds, out)
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    for _ in range(1000):
        sb.push(phi, act)
        sb.build(cmds, out)
    grown = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    assert grown < 1024


def test_cost_of_90_degrees_on_all_wings_is_one(cfg):
    ref = np.full(4, math.pi / 2)
    assert tracking_cost(ref, np.zeros(4), cfg.task.cost_scale) == pytest.approx(1.0)
    assert tracking_cost(ref, ref, cfg.task.cost_scale) == 0.0


def test_damage_beyond_90_degrees_or_non_finite(cfg):
    lim = damage_limit_rad(cfg.task.damage_deg)
    assert not is_damage(np.zeros(4), np.array([0, 0, 0, math.radians(89.9)]), lim)
    assert is_damage(np.zeros(4), np.array([0, math.radians(-90.1), 0, 0]), lim)
    assert is_damage(np.zeros(4), np.array([0, np.nan, 0, 0]), lim)
