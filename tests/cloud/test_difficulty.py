"""The online fit of the level exponent p in cost ~ level^p (cloud/difficulty.py)."""

from __future__ import annotations

import numpy as np
import pytest

from crl2rt.cloud.difficulty import MIN_GROUPS, P_MAX, LevelExponent

BLOCK, GROUP = 10, 4


def _feed(fit: LevelExponent, p: float, groups: int, drift: float = 0.0, seed: int = 0) -> None:
    """Blocks of constant level from 0.4 to 0.6, cost = a_g level^p with a_g drifting per group."""
    rng = np.random.default_rng(seed)
    for g in range(groups):
        scale = 0.1 * (1.0 + drift) ** g
        for _ in range(GROUP):
            level = rng.uniform(0.4, 0.6)
            for _ in range(BLOCK):
                fit.add(scale * level ** p, level)


def test_p_is_one_until_enough_groups_are_in():
    fit = LevelExponent(BLOCK, GROUP)
    _feed(fit, 1.5, MIN_GROUPS - 1)
    assert fit.value == 1.0
    _feed(fit, 1.5, 1, seed=1)
    assert fit.groups == MIN_GROUPS and fit.value == pytest.approx(1.5, abs=1e-9)


@pytest.mark.parametrize("p", [0.7, 1.24, 1.54])
def test_recovers_p_while_the_cost_drifts_from_group_to_group(p):
    """A learning actor or an adapting controller moves the cost between groups; p stays."""
    fit = LevelExponent(BLOCK, GROUP)
    _feed(fit, p, 20, drift=-0.05)
    assert fit.value == pytest.approx(p, abs=1e-9)
    spanning = LevelExponent(BLOCK, 10 * GROUP)  # groups spanning the drift: it leaks into p
    _feed(spanning, p, 20, drift=-0.05)
    assert spanning.groups == 2 and abs(spanning.value - p) > 1e-3


def test_fit_is_clipped_to_zero_and_p_max():
    falling = LevelExponent(BLOCK, GROUP)
    _feed(falling, -2.0, 5)
    assert falling.value == 0.0
    steep = LevelExponent(BLOCK, GROUP)
    _feed(steep, 5.0, 5)
    assert steep.value == P_MAX


def test_state_round_trip_mid_block_continues_exactly():
    a = LevelExponent(BLOCK, GROUP)
    _feed(a, 1.3, 3)
    a.add(0.05, 0.5)  # part of a block and of a group in flight
    b = LevelExponent(BLOCK, GROUP)
    b.load_state_dict(a.state_dict())
    for fit in (a, b):
        _feed(fit, 1.3, 2, seed=7)
    assert a.state_dict() == b.state_dict()


def test_bad_sizes_are_refused():
    with pytest.raises(ValueError, match="group_blocks"):
        LevelExponent(10, 1)
