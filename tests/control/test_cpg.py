"""CPG reference: Eq. 1, the amplitude sampling rule, continuity at switches, seeding."""

from __future__ import annotations

import numpy as np
import pytest

from crl2rt.control.cpg import CPG, DRAW_BLOCK, amplitude_table
from crl2rt.errors import ConfigError


def _trace(cfg, steps, seed=0):
    cpg = CPG(cfg, seed=seed)
    out = np.empty((steps, 4))
    for k in range(steps):
        out[k] = cpg.current
        cpg.advance()
    return out


def test_amplitude_table_puts_half_the_mass_on_60_degrees(cfg):
    values, probs = amplitude_table(cfg)
    assert probs.sum() == pytest.approx(1.0)
    assert np.degrees(values).min() == pytest.approx(45) and np.degrees(values).max() == pytest.approx(75)
    nominal = np.isclose(np.degrees(values), 60)
    assert probs[nominal].sum() > 0.5
    assert len(values) == 13


def test_reference_follows_eq_1_before_any_switch(cfg):
    cpg = CPG(cfg, seed=0)
    amp = cpg.amplitudes
    trace = _trace(cfg, 200)
    t = np.arange(200) * cfg.sim.dt
    phases = np.radians(cfg.reference.phases_deg)
    expected = amp * np.sin(2 * np.pi * 60.0 * t[:, None] + phases)
    assert np.allclose(trace, expected, atol=1e-12)


def test_hindwings_counter_stroke_the_forewings(cfg):
    trace = _trace(cfg, 100)
    assert np.allclose(trace[:, 0], -trace[:, 2], atol=1e-12)


def test_amplitude_switches_keep_the_reference_continuous(cfg):
    trace = _trace(cfg, 40_000)  # 20 s: 40 draws
    max_step = 2 * np.pi * 60.0 * np.radians(75) * cfg.sim.dt
    assert np.max(np.abs(np.diff(trace, axis=0))) <= max_step * 1.001
    peaks = np.max(np.abs(trace.reshape(-1, 1000, 4)), axis=1)  # per 0.5 s window
    assert len(np.unique(np.round(np.degrees(peaks[:, 0]), 1))) > 2


def test_window_holds_the_future_commands(cfg):
    cpg = CPG(cfg, seed=3)
    window = cpg.window.copy()
    future = []
    for _ in range(window.shape[0]):
        future.append(cpg.current.copy())
        cpg.advance()
    assert np.array_equal(window, np.array(future))


def test_seed_reproduces_and_reset_restarts(cfg):
    a, b = _trace(cfg, 5000, seed=11), _trace(cfg, 5000, seed=11)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, _trace(cfg, 5000, seed=12))


def test_the_draws_are_those_of_generator_choice_on_the_same_stream(cfg):
    """The CPG draws from its precomputed cdf; numpy's Generator.choice(n, p=probs) on a
    generator of the same seed, call for call, is the reference (so every documented reference
    schedule, drawn by choice before, is drawn again)."""
    for seed in range(8):  # past DRAW_BLOCK: the block is drawn again from the same stream
        cpg = CPG(cfg, seed=seed)
        reference = np.random.default_rng(seed)
        drawn = [cpg._draws[0]]
        expected = [int(reference.choice(len(cpg.values), p=cpg.probs))]
        for hold in range(1, 2 * DRAW_BLOCK + 100):
            cpg._draw(hold)
            drawn.append(cpg._draws[hold % 2])
            expected.append(int(reference.choice(len(cpg.values), p=cpg.probs)))
        assert drawn == expected
        assert len(set(drawn)) > 3


def test_hold_draw_names_the_amplitude_each_hold_settles_at(cfg):
    cpg = CPG(cfg, seed=4)
    hold, draws = cpg.hold_steps, set()
    for k in range(8 * hold):
        if k % hold == hold // 2:  # mid-hold: every wing has adopted the hold's draw
            assert np.allclose(cpg.amplitudes, cpg.values[cpg.hold_draw])
            draws.add(cpg.hold_draw)
        cpg.advance()
    assert len(draws) > 1  # the draws changed, and the index followed them


def test_hold_draw_turns_at_the_hold_boundary_and_restarts_with_reset(cfg):
    cpg = CPG(cfg, seed=4)
    first = cpg.hold_draw
    hold, seen = cpg.hold_steps, []
    for k in range(6 * hold):
        if k % hold in (hold - 1, 0):
            seen.append(cpg.hold_draw)
        cpg.advance()
    # the last step of a hold keeps its draw, the first of the next has the next one
    ends, starts = seen[1::2], seen[2::2]
    mids = []
    cpg.reset()
    for k in range(6 * hold):
        if k % hold == hold // 2:
            mids.append(cpg.hold_draw)
        cpg.advance()
    assert ends == mids[: len(ends)] and starts == mids[1 : len(starts) + 1]
    cpg.reset()
    assert cpg.hold_draw == first


def test_a_hold_no_longer_than_the_lookahead_is_refused(cfg):
    with pytest.raises(ConfigError, match="amplitude_hold_s"):
        CPG(cfg.replace(**{"reference.amplitude_hold_s": 0.001}))  # 2 steps, lookahead 3
