"""The policy composer, branch by branch (Alg. 2 as read in composer.py's docstring)."""

from __future__ import annotations

import numpy as np
import pytest

from crl2rt.cloud.composer import PolicyComposer, segment_stats

L = 100
GAMMA = 0.9


def _costs(level: float, slope: float = 0.0, spread: float = 0.0, seed: int = 0) -> np.ndarray:
    k = np.arange(L)
    noise = np.random.default_rng(seed).standard_normal(L)
    noise = (noise - noise.mean()) / noise.std() * spread if spread else 0.0
    return level + slope * k + noise


@pytest.fixture
def composer(cfg):
    c = PolicyComposer(cfg.composer, GAMMA, seed=0)
    c.begin(np.ones(6))
    return c


def test_segment_stats_slope_and_spread():
    k = np.arange(L)
    s = segment_stats(0.5 - 0.001 * k + 0.01 * (-1) ** k, GAMMA)
    assert s.slope == pytest.approx(-0.01, rel=1e-2)  # per step, in Q units (cost / (1 - gamma))
    assert s.spread == pytest.approx(0.1, rel=2e-2)
    assert s.q_mean == pytest.approx(np.mean(0.5 - 0.001 * k) / (1 - GAMMA), rel=1e-3)


def _prime(composer, level=1.0, slope=0.0, spread=0.01):
    """First segment (sets the best) and a worse second one (the reference for the next)."""
    assert composer.end_segment(_costs(level, slope, spread), np.full(6, 2.0)).branch == "first"
    d = composer.end_segment(_costs(level + 0.5, slope, spread, seed=1), np.full(6, 3.0))
    assert d.branch in ("accept", "partial", "slow", "explore")
    return d


def test_first_segment_keeps_its_updates_and_sets_the_best(composer):
    d = composer.end_segment(_costs(1.0), np.full(6, 2.0))
    assert d.branch == "first" and np.array_equal(d.theta, np.full(6, 2.0))
    assert np.array_equal(composer.best_theta, np.full(6, 2.0))


def test_improved_keeps_all_updates_and_starts_a_phase(composer):
    _prime(composer)
    phase = composer.phase
    d = composer.end_segment(_costs(0.5), np.full(6, 7.0))
    assert d.branch == "improved" and np.array_equal(d.theta, np.full(6, 7.0))
    assert np.array_equal(composer.best_theta, np.full(6, 7.0)) and composer.j == 0
    assert composer.phase == phase + 1


def test_accept_on_faster_descent_with_no_larger_spread(composer):
    _prime(composer, slope=0.0, spread=0.02)
    d = composer.end_segment(_costs(2.0, slope=-1e-3, spread=0.01), np.full(6, 5.0))
    assert d.branch == "accept" and np.array_equal(d.theta, np.full(6, 5.0))


def test_partial_update_on_faster_descent_with_larger_spread(composer):
    _prime(composer, spread=0.01)
    start = composer.theta_start.copy()
    d = composer.end_segment(_costs(2.0, slope=-1e-3, spread=0.2), np.full(6, 5.0))
    assert d.branch == "partial"
    beta = composer.cfg.beta
    expected = start + beta * (np.full(6, 5.0) - start)
    resid = d.theta - expected  # the noise: sd 0.064 * noise_scale * |theta_end|
    sd = composer.cfg.noise_partial * composer.cfg.noise_scale * 5.0
    assert not np.allclose(resid, 0) and np.all(np.abs(resid) < 6 * sd)


def test_noise_scale_multiplies_every_branch_noise(cfg):
    draws = {}
    for scale in (1.0, 0.25, 0.0):
        c = PolicyComposer(cfg.replace(**{"composer.noise_scale": scale}).composer, GAMMA, seed=0)
        draws[scale] = c.noise(0.2, np.full(1000, 5.0))
    assert np.allclose(draws[0.25], 0.25 * draws[1.0]) and np.std(draws[1.0]) == pytest.approx(1.0, rel=0.1)
    assert not np.any(draws[0.0])


def test_slow_drops_the_updates_and_adds_small_noise(composer):
    _prime(composer, slope=-1e-3, spread=0.2)
    start = composer.theta_start.copy()
    d = composer.end_segment(_costs(2.0, slope=0.0, spread=0.01), np.full(6, 5.0))
    assert d.branch == "slow"
    assert np.all(np.abs(d.theta - start) < 6 * 0.04 * 5.0) and not np.allclose(d.theta, start)


def test_explore_around_the_best_on_update_failure(composer):
    _prime(composer, slope=-1e-3, spread=0.01)
    d = composer.end_segment(_costs(2.0, slope=1e-3, spread=0.2), np.full(6, 5.0))
    assert d.branch == "explore"
    best = composer.best_theta
    assert np.all(np.abs(d.theta - best) < 6 * 0.2 * np.abs(best)) and not np.allclose(d.theta, best)


def test_reset_to_the_best_after_n_segments_without_improvement(composer):
    _prime(composer)
    n = composer.cfg.max_segments
    branches = [composer.end_segment(_costs(3.0, seed=s), np.full(6, 9.0)).branch
                for s in range(2, 2 + n)]
    assert "reset" in branches and "improved" not in branches
    reset_at = branches.index("reset")
    assert composer.j <= n - reset_at
    assert branches.count("reset") == 1


def test_reset_returns_exactly_the_best_weights(composer):
    _prime(composer)
    best = composer.best_theta.copy()
    for s in range(2, 40):
        d = composer.end_segment(_costs(3.0, seed=s), np.full(6, 9.0))
        if d.branch == "reset":
            assert np.array_equal(d.theta, best)
            return
    pytest.fail("no reset within 38 segments")


def test_state_round_trip_continues_identically(composer, cfg):
    _prime(composer)
    twin = PolicyComposer(cfg.composer, GAMMA, seed=123)
    twin.load_state_dict(composer.state_dict())
    for s in range(5):
        a = composer.end_segment(_costs(2.0, spread=0.1, seed=s), np.full(6, 4.0))
        b = twin.end_segment(_costs(2.0, spread=0.1, seed=s), np.full(6, 4.0))
        assert a.branch == b.branch and np.array_equal(a.theta, b.theta)


def test_abort_only_once_worse_than_the_best_by_the_margin(composer, cfg):
    assert not composer.should_abort(_costs(9.0))  # no best yet
    _prime(composer)  # best Q-bar: 1.0 / (1 - gamma)
    margin = composer.abort_margin(L // 4)
    assert margin > 0
    assert not composer.should_abort(_costs(1.0 + 0.9 * margin)[:L // 4])
    assert composer.should_abort(_costs(1.0 + 1.1 * margin)[:L // 4])
    off = PolicyComposer(cfg.replace(**{"composer.abort_margin": 0.0}).composer, GAMMA, seed=0)
    off.begin(np.ones(6))
    _prime(off)
    assert not off.should_abort(_costs(100.0))


def test_abort_margin_shrinks_with_the_steps_it_judges(cfg):
    flat = PolicyComposer(cfg.replace(**{"composer.abort_margin_fraction": 0}).composer, GAMMA, seed=0)
    assert flat.abort_margin(10) == flat.abort_margin(1000) == cfg.composer.abort_margin
    quarter = {"composer.segment_steps": 160, "composer.abort_margin_fraction": 0.25}
    scaled = PolicyComposer(cfg.replace(**quarter).composer, GAMMA, seed=0)  # the margin holds at 40 steps
    m = cfg.composer.abort_margin
    assert scaled.abort_margin(40) == pytest.approx(m)
    assert scaled.abort_margin(10) == pytest.approx(2 * m)  # a 4x shorter mean: 2x the noise
    assert scaled.abort_margin(160) == pytest.approx(m / 2)
    # a segment 1.5 margins worse is cut after 40 steps but not after 10
    scaled.begin(np.ones(6))
    _prime(scaled)
    worse = _costs(1.0 + 1.5 * m)
    assert scaled.should_abort(worse[:40]) and not scaled.should_abort(worse[:10])


def test_abort_returns_the_best_weights_and_starts_a_phase(composer):
    _prime(composer)
    best, phase = composer.best_theta.copy(), composer.phase
    d = composer.abort_segment(_costs(3.0)[:L // 4])
    assert d.branch == "abort" and np.array_equal(d.theta, best)
    assert composer.j == 0 and composer.phase == phase + 1 and composer.counts["abort"] == 1
    assert np.array_equal(composer.theta_start, best)
    # the next full segment is judged against the aborted one's statistics
    assert composer.end_segment(_costs(3.0, seed=4), np.full(6, 9.0)).branch != "first"


def test_a_trip_at_the_edge_returns_the_best_weights_and_starts_a_phase(composer):
    _prime(composer)
    best, phase = composer.best_theta.copy(), composer.phase
    d = composer.trip_segment(_costs(1.2)[: L // 3])
    assert d.branch == "tripped" and np.array_equal(d.theta, best)
    assert composer.phase == phase + 1 and composer.counts["tripped"] == 1
    assert composer.counts["abort"] == 0 and np.array_equal(composer.theta_start, best)


def test_a_trip_before_any_best_returns_the_weights_the_segment_began_from(composer):
    d = composer.trip_segment(_costs(1.2)[:10])
    assert d.branch == "tripped" and np.array_equal(d.theta, np.ones(6))
    assert composer.best_theta is None  # nothing was judged better yet


def test_old_state_without_abort_counts_loads(composer, cfg):
    _prime(composer)
    state = composer.state_dict()
    del state["counts"]["abort"]
    twin = PolicyComposer(cfg.composer, GAMMA, seed=1)
    twin.load_state_dict(state)
    assert twin.abort_segment(_costs(3.0)).branch == "abort"


def test_best_weights_mean_keeps_the_weights_the_segment_ran(cfg):
    c = PolicyComposer(cfg.replace(**{"composer.best_weights": "mean"}).composer, GAMMA, seed=0)
    c.begin(np.ones(6))
    d = c.end_segment(_costs(1.0), np.full(6, 2.0), np.full(6, 1.5))
    assert d.branch == "first" and np.array_equal(d.theta, np.full(6, 2.0))  # learning goes on
    assert np.array_equal(c.best_theta, np.full(6, 1.5))
    c.end_segment(_costs(1.5, seed=1), np.full(6, 3.0), np.full(6, 2.5))
    d = c.end_segment(_costs(0.5), np.full(6, 7.0), np.full(6, 6.0))
    assert d.branch == "improved" and np.array_equal(d.theta, np.full(6, 7.0))
    assert np.array_equal(c.best_theta, np.full(6, 6.0))
    # with "end" (the paper's rule) the end weights, whatever the segment ran
    e = PolicyComposer(cfg.replace(**{"composer.best_weights": "end"}).composer, GAMMA, seed=0)
    e.begin(np.ones(6))
    e.end_segment(_costs(1.0), np.full(6, 2.0), np.full(6, 1.5))
    assert np.array_equal(e.best_theta, np.full(6, 2.0))


def test_a_segment_is_judged_on_cost_over_level_to_the_power_p(composer):
    """Cost ~ level^1.5: a segment that drew a smaller reference is not better for it at p = 1.5,
    and looks better at p = 1 (the linear rule)."""
    composer.level_exponent = 1.5
    composer.end_segment(_costs(1.0), np.full(6, 2.0), level=1.0)
    composer.end_segment(_costs(2.0, seed=1), np.full(6, 3.0), level=1.0)
    easy = _costs(0.8 ** 1.5 * 1.001, seed=2)
    assert composer.end_segment(easy, np.full(6, 4.0), level=0.8).branch != "improved"
    linear = PolicyComposer(composer.cfg, GAMMA, seed=0)
    linear.begin(np.ones(6))
    linear.end_segment(_costs(1.0), np.full(6, 2.0), level=1.0)
    linear.end_segment(_costs(2.0, seed=1), np.full(6, 3.0), level=1.0)
    assert linear.end_segment(easy, np.full(6, 4.0), level=0.8).branch == "improved"


def test_a_new_exponent_re_judges_the_best_and_the_previous_segment(composer):
    composer.end_segment(_costs(0.5), np.full(6, 2.0), level=0.5)
    composer.end_segment(_costs(0.4, slope=1e-3), np.full(6, 3.0), level=0.4)
    assert composer.best_q == pytest.approx(10.0)  # Q-bar 5 at level 0.5, p = 1
    prev = composer.prev
    composer.level_exponent = 2.0
    assert composer.best_q == pytest.approx(20.0)
    assert composer.prev.q_mean == pytest.approx(prev.q_mean / 0.4)
    assert composer.prev.slope == pytest.approx(prev.slope / 0.4)
    # abort judges the running mean on the same footing: 0.5 at level 0.5 is the best at p = 2
    assert not composer.should_abort(_costs(0.5)[:L // 4], level=0.5)
    assert composer.should_abort(_costs(0.5)[:L // 4], level=0.3)
