"""The performance guard: trips on weights clearly worse than the classical controller, holds
the actor off until a newer version, and leaves the classical controller's own behaviour and
a zero-correction actor alone. Unit tests on synthetic costs, then a real plant and EdgeNode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from crl2rt.control.actor import constant_blob
from crl2rt.edge.guard import (
    ALLOW_MARGIN,
    AUDIT,
    BACKOFF_GROWTH,
    EARLY_FROM,
    MAX_RECORDS,
    NONE,
    PROBE,
    REGRESS,
    RELEASE,
    TRIP,
    Guard,
)
from crl2rt.edge.node import EdgeNode
from crl2rt.plant.simulator import Plant
from crl2rt.protocol import rows as tr

W, SETTLE, HOLD = 20, 5, 50


def _guard() -> Guard:
    return Guard(W, SETTLE, margin=0.25, margin_abs=0.02, hold=HOLD)


def _feed(g: Guard, n: int, ratio: float, in_force: bool, version: int = 1, start: int = 0,
          key: int = 0) -> list[int]:
    return [g.observe(ratio, 1.0, in_force, version, start + k, key) for k in range(n)]


FULL_LIMIT = 0.36 * 1.25 + 0.02  # _guard()'s threshold over a full window, baseline 0.36


def _early_limit(base: float, n: int) -> float:
    widen = math.sqrt(W / n)
    return base * (1.0 + 0.25 * widen) + 0.02 * widen


def test_a_window_clearly_worse_than_classical_trips_after_settle_plus_window():
    g = _guard()
    _feed(g, 100, 0.36, in_force=False)
    worse = 0.36 * 1.25 + 0.021  # beyond the full window's margin, within every wider one
    events = _feed(g, 100, worse, in_force=True, version=3, start=100)
    assert events.index(TRIP) == SETTLE + W - 1 and events.count(TRIP) == 1
    assert g.holding and g.condemned == 3
    (record,) = g.report()["trips"]
    assert record["version"] == 3 and record["step"] == 100 + SETTLE + W - 1
    assert record["ratio"] == pytest.approx(worse) and record["baseline"] == pytest.approx(0.36)
    assert record["threshold"] == pytest.approx(FULL_LIMIT)


@pytest.mark.parametrize("ratio", [0.5, 0.6, 0.8, 2.0])
def test_a_stretch_is_judged_before_its_window_fills_with_widened_margins(ratio):
    g = _guard()
    _feed(g, 100, 0.36, in_force=False)
    events = _feed(g, 100, ratio, in_force=True, start=100)
    first = math.ceil(W / EARLY_FROM)
    n = next(n for n in range(first, W + 1)
             if ratio > (_early_limit(0.36, n) if n < W else FULL_LIMIT))
    assert events.index(TRIP) == SETTLE + n - 1
    assert g.report()["trips"][0]["threshold"] == pytest.approx(
        _early_limit(0.36, n) if n < W else FULL_LIMIT)


def test_a_window_within_the_margins_never_trips():
    g = _guard()
    _feed(g, 100, 0.36, in_force=False)
    assert TRIP not in _feed(g, 5000, 0.36 * 1.25 + 0.019, in_force=True, start=100)
    assert g.trips == 0 and not g.holding


def test_the_hold_lasts_its_steps_and_ends_only_with_a_newer_version():
    g = _guard()
    _feed(g, 100, 0.36, in_force=False)
    _feed(g, SETTLE + W, 0.9, in_force=True, version=4)
    assert g.holding
    assert RELEASE not in _feed(g, 3 * HOLD, 0.36, in_force=True, version=4)  # no newer version
    assert g.tripped  # the hold after a trip: the rows say so (source 4, protocol/rows.py)
    events = _feed(g, HOLD, 0.36, in_force=True, version=5)
    assert events == [RELEASE] + [NONE] * (HOLD - 1) and not g.holding and not g.tripped


def test_trips_in_a_row_lengthen_the_hold_without_a_bound():
    g = _guard()
    _feed(g, 100, 0.36, in_force=False)
    holds, version = [], 1
    for _ in range(6):
        while g.observe(0.9, 1.0, True, version, 0) != TRIP:
            pass
        version += 1
        held = 1
        while g.observe(0.36, 1.0, True, version, 0) != RELEASE:  # a newer version at once
            held += 1
        holds.append(held)
    assert holds == [BACKOFF_GROWTH ** k * HOLD for k in range(6)] and g.trips == 6
    _feed(g, SETTLE + HOLD, 0.36, in_force=True, version=version)  # a clean run resets the streak
    assert g.streak == 0


def test_weights_before_any_baseline_are_probed_then_judged():
    g = _guard()
    events = _feed(g, SETTLE + W, 0.36, in_force=True)  # weights from the first step
    assert events[-1] == PROBE and g.holding and g.probes == 1
    events = _feed(g, SETTLE + W, 0.36, in_force=True)  # the classical controller measured
    assert events[-1] == RELEASE and not g.holding and g.trips == 0
    bad = _guard()
    _feed(bad, SETTLE + W, 0.9, in_force=True)
    assert _feed(bad, SETTLE + W, 0.36, in_force=True)[-1] == TRIP and bad.condemned == 1


def test_window_zero_turns_the_guard_off():
    g = Guard(0, SETTLE, 0.25, 0.02, HOLD)
    assert not g.enabled and set(_feed(g, 500, 9.0, in_force=True)) == {NONE}


def test_the_first_trips_are_recorded_and_all_are_counted():
    g = Guard(W, 0, 0.25, 0.02, hold=1)
    _feed(g, W, 0.36, in_force=False)
    for version in range(1, MAX_RECORDS + 10):
        _feed(g, 2, 0.36, in_force=True, version=version)  # the hold ends: a newer version
        _feed(g, W, 0.9, in_force=True, version=version)
    assert g.trips == MAX_RECORDS + 9 and len(g.report()["trips"]) == MAX_RECORDS
    assert [r["version"] for r in g.report()["trips"]][:3] == [1, 2, 3]


SLOW, EVERY, AUDIT_STEPS = 100, 400, 60


def _two_tier() -> Guard:
    return Guard(W, SETTLE, margin=0.25, margin_abs=0.02, hold=HOLD, regress_window=SLOW,
                 regress_margin=0.05, audit_every=EVERY, audit_steps=AUDIT_STEPS)


def test_a_regime_slightly_worse_trips_the_no_regression_tier_not_the_fast_one():
    g = _two_tier()
    _feed(g, 100, 0.36, in_force=False)
    events = _feed(g, 300, 0.36 * 1.07, in_force=True, version=2, start=100)
    # 7 % worse: over the margin 0.05 sqrt(SLOW / n) once n > 51; under the fast tier's 25 %
    assert events.index(TRIP) == SETTLE + 52 - 1 and g.regressions == 1 and g.condemned == 2
    (record,) = g.report()["trips"]
    # the tier's ratio is to the classical controller's cost at the same amplitude
    assert record["tier"] == REGRESS and record["ratio"] == pytest.approx(1.07)


def _allowing(allowance: int) -> Guard:
    """A fast tier at 2x (MRAC's margin_abs is several times its R), an allowance."""
    g = Guard(W, SETTLE, margin=1.0, margin_abs=0.02, hold=HOLD, regress_window=SLOW,
              regress_margin=0.05, allowance=allowance)
    _feed(g, 100, 0.36, in_force=False)
    return g


def test_the_learning_allowance_judges_its_steps_with_the_wider_margin():
    g = _allowing(150)
    events = _feed(g, 400, 0.36 * 1.07, in_force=True, version=2, start=100)
    # 7 % worse passes the allowance's margin; the window it filled meanwhile trips right after
    assert events.index(TRIP) == SETTLE + 150 and g.regressions == 1 and g.acted == 151
    g = _allowing(10_000)
    assert TRIP not in _feed(g, 2000, 0.36 * (1 + ALLOW_MARGIN - 0.01), in_force=True, start=100)
    g = _allowing(10_000)  # beyond it: tripped inside the allowance
    events = _feed(g, 2000, 0.36 * (1 + ALLOW_MARGIN + 0.05), in_force=True, start=100)
    assert TRIP in events and g.regressions == 1
    assert g.report()["trips"][0]["threshold"] > 1 + ALLOW_MARGIN


def test_the_allowance_counts_actor_steps_over_the_run_not_per_stretch():
    g = _allowing(150)
    assert TRIP not in _feed(g, SETTLE + 100, 0.36 * 1.07, in_force=True, start=100)
    _feed(g, 3 * SETTLE, 0.36, in_force=False, start=300)  # a break: the windows start again
    events = _feed(g, SETTLE + 100, 0.36 * 1.07, in_force=True, start=400)
    # per stretch it would wait for step 151 of this one; over the run it is spent at its 51st
    assert events.index(TRIP) == SETTLE + 51 and g.acted == 152


def _stream_events(allowance: int, seed: int) -> tuple[list[int], Guard]:
    """Noisy costs within 5 % of the classical ones, with bursts at 10x every 700 steps under the actor (fast
    trips), audits, amplitudes; a new version after each trip, as a cloud would send."""
    g = Guard(W, SETTLE, margin=0.25, margin_abs=0.02, hold=HOLD, regress_window=SLOW,
              regress_margin=0.05, audit_every=EVERY, audit_steps=AUDIT_STEPS, keys=2,
              allowance=allowance)
    rng = np.random.default_rng(seed)
    ratios = 0.36 * rng.uniform(0.92, 1.04, 6000)
    burst = np.arange(6000) % 700 < 40
    events, version = [], 1
    for k, r in enumerate(ratios):
        acting = k >= 200 and not g.holding
        r = r * 10.0 if acting and burst[k] else r  # bad weights: the fast tier's at once
        events.append(g.observe(r, 1.0, k >= 200, version, k, (k // 250) % 2))
        version += events[-1] == TRIP
    return events, g


@pytest.mark.parametrize("seed", range(4))
def test_where_no_regression_trips_without_an_allowance_it_changes_nothing(seed):
    """A wider margin can only remove trips: a stream that never trips the no-regression tier
    without the allowance gets the same decisions, step for step, with it."""
    strict, g0 = _stream_events(0, seed)
    allowed, g1 = _stream_events(10_000, seed)
    assert g0.regressions == 0 and g0.trips >= 3 and g0.audits >= 1  # fast trips, audits
    assert allowed == strict and g1.trips == g0.trips


def test_a_regime_inside_the_no_regression_margin_never_trips():
    g = _two_tier()
    _feed(g, 100, 0.36, in_force=False)
    events = _feed(g, 5000, 0.36 * 1.049, in_force=True, start=100)
    assert TRIP not in events and g.trips == 0


def test_a_short_regime_is_judged_with_a_margin_that_narrows_as_steps_come_in():
    g = _two_tier()
    _feed(g, 100, 0.36, in_force=False)
    # 1.09 trips the full window (margin 0.05) but not a quarter of it (margin 0.10)
    events = _feed(g, SETTLE + SLOW // 4, 0.36 * 1.09, in_force=True, start=100)
    assert TRIP not in events
    assert TRIP in _feed(g, SLOW, 0.36 * 1.09, in_force=True, start=300)


def test_audits_measure_the_classical_controller_again_and_give_the_actor_back():
    g = _two_tier()
    _feed(g, 100, 0.36, in_force=False)
    events = _feed(g, SETTLE + SLOW, 0.36, in_force=True)
    assert events[-1] == AUDIT and g.holding and g.audits == 1  # the first once the window filled
    assert not g.tripped  # an audit's hold is no verdict on the weights
    held = _feed(g, SETTLE + AUDIT_STEPS, 0.30, in_force=True)  # the same version: no trip owed
    assert held[-1] == RELEASE and not g.holding and g.trips == 0
    assert g.baseline < 0.36  # the classical controller got better: the baseline follows
    events = _feed(g, SETTLE + EVERY, g.baseline, in_force=True)
    assert events[-1] == AUDIT and g.audits == 2  # then every EVERY steps under the actor


def test_with_both_tiers_the_streak_ends_after_twice_the_window_clean():
    g = _two_tier()
    _feed(g, 100, 0.36, in_force=False)
    _feed(g, SETTLE + SLOW, 0.36, in_force=True)  # the first audit
    _feed(g, SETTLE + AUDIT_STEPS, 0.36, in_force=True)
    _feed(g, SETTLE + W + HOLD, 0.9, in_force=True, version=2)  # a trip, held past its hold
    assert _feed(g, 1, 0.36, in_force=True, version=3) == [RELEASE]  # a newer version acts
    assert g.trips == 1 and g.streak == 1 and not g.holding
    _feed(g, SETTLE + 2 * SLOW - 1, 0.36, in_force=True, version=3)
    assert g.streak == 1
    _feed(g, 1, 0.36, in_force=True, version=3)
    assert g.streak == 0 and g.trips == 1  # a clean run of 2 SLOW steps ends the streak


def test_no_audit_while_the_actor_is_far_better_than_the_baseline():
    g = _two_tier()
    _feed(g, 100, 0.36, in_force=False)
    _feed(g, SETTLE + SLOW, 0.36, in_force=True)
    _feed(g, SETTLE + AUDIT_STEPS, 0.36, in_force=True)  # the first audit always runs
    events = _feed(g, 5 * EVERY, 0.36 * 0.5, in_force=True)
    assert AUDIT not in events and g.audits == 1 and not g.holding


def _two_amplitudes(keys: int = 2) -> Guard:
    """The classical controller measured at two amplitudes: 0.30 a step at key 0, 0.36 at key 1
    (the fast tier, on the mean of both, lets either pass)."""
    g = Guard(W, SETTLE, margin=0.25, margin_abs=0.02, hold=HOLD, regress_window=SLOW,
              regress_margin=0.05, audit_every=10 * EVERY, audit_steps=AUDIT_STEPS, keys=keys)
    _feed(g, 100, 0.30, in_force=False, key=0)
    _feed(g, 100, 0.36, in_force=False, key=1, start=100)
    return g


def test_the_no_regression_tier_compares_steps_of_the_same_amplitude():
    g = _two_amplitudes()
    # 10 % worse at the cheap amplitude, still cheaper than the mean of both: the tier sees it
    events = _feed(g, 200, 0.33, in_force=True, version=2, start=200, key=0)
    assert TRIP in events and g.regressions == 1 and g.report()["trips"][0]["tier"] == REGRESS


def test_costs_that_follow_the_amplitude_as_the_classical_ones_do_never_trip():
    g = _two_amplitudes()
    events = []
    for hold in range(40):  # alternating amplitudes, the actor as good as the controller at each
        key = hold % 2
        events += _feed(g, 50, (0.30, 0.36)[key], in_force=True, start=200 + 50 * hold, key=key)
    assert TRIP not in events and g.trips == 0 and g.audits >= 1  # the first audit always runs


def test_an_amplitude_never_measured_is_audited_after_a_quarter_window_at_it():
    g = _two_amplitudes(keys=3)  # key 2 not measured
    events = _feed(g, SETTLE + SLOW // 4, 0.36, in_force=True, start=200, key=2)
    assert events[-1] == AUDIT and g.audits == 1 and g.trips == 0
    _feed(g, SETTLE + AUDIT_STEPS, 0.30, in_force=True, start=400, key=2)  # measured there now
    assert not g.holding
    assert TRIP in _feed(g, SLOW, 0.36, in_force=True, version=2, start=500, key=2)  # judged


def test_after_the_first_audit_a_new_amplitude_is_audited_for_two_windows():
    g = _two_amplitudes(keys=3)
    _feed(g, SETTLE + SLOW, 0.30, in_force=True, start=200, key=0)  # the first audit is due
    assert g.audits == 1 and g.holding
    _feed(g, SETTLE + AUDIT_STEPS, 0.30, in_force=True, start=400, key=0)  # it measures key 0
    assert not g.holding
    events = _feed(g, SETTLE + SLOW // 4, 0.30, in_force=True, start=600, key=2)
    assert events[-1] == AUDIT and g.audits == 2
    held = 0
    while g.observe(0.30, 1.0, True, 1, 700 + held, 2) != RELEASE:
        held += 1
    assert held + 1 == 2 * W + SETTLE and g.trips == 0


def test_a_window_longer_than_the_amplitude_memory_still_lets_amplitudes_be_known():
    g = Guard(1200, SETTLE, margin=0.25, margin_abs=0.02, hold=HOLD, regress_window=2000,
              regress_margin=0.05, audit_every=0, audit_steps=0, keys=1)
    _feed(g, 1300, 0.30, in_force=False)  # 1 300 steps weigh 727 in a memory of 1 000
    events = _feed(g, SETTLE + 2000, 0.30 * 1.1, in_force=True, start=1300)
    assert TRIP in events and g.regressions == 1


# -- a real plant and a real EdgeNode -----------------------------------------------------------
def _blob(shape, kind) -> bytes:
    """Every weight and bias +5, -5, ±9 alternating, or 0 (a zero residual)."""
    return constant_blob(shape, kind)


def _loop(node: EdgeNode, plant: Plant, start: int, n: int, phi: np.ndarray) -> np.ndarray:
    """``n`` closed-loop steps; a damage event starts a new life, as the runners do."""
    for k in range(start, start + n):
        action = node.step(k, phi, k * node.dt)
        if node.transition[tr.DAMAGE]:
            phi = plant.reset()
            node.reset(phi, k + 1)
        else:
            phi = plant.step(action)
    return phi


def _node_and_plant(cfg, seed=0):
    cfg = cfg.replace(seed=seed)
    node, plant = EdgeNode(cfg), Plant(cfg)
    phi = plant.reset()
    node.reset(phi)
    return node, plant, phi


def test_the_node_gives_its_guard_the_configured_allowance(cfg):
    assert EdgeNode(cfg).guard.allowance == cfg.edge.guard_allow_steps == 4000
    assert EdgeNode(cfg.replace(**{"edge.guard_allow_steps": 0})).guard.allowance == 0


@pytest.mark.parametrize("kind", [5.0, -5.0, "alt"])
def test_saturating_weights_go_classical_before_a_full_window(cfg, kind):
    node, plant, phi = _node_and_plant(cfg)
    phi = _loop(node, plant, 0, 600, phi)  # the classical controller measured
    node.offer_weights(_blob(node.shape, kind), 1)
    for k in range(600, 1100):
        phi = _loop(node, plant, k, 1, phi)
        if node.counters.guard_trips:
            break
    # the settle and a full window are 250 steps: the early verdict stops them sooner
    assert node.counters.guard_trips == 1 and k - 600 < cfg.edge.guard_settle_steps + 150
    assert node.mode == "classical-only" and node.guard.condemned == 1
    (trip,) = node.report()["guard"]["trips"]
    assert trip["version"] == 1 and trip["ratio"] > trip["threshold"]
    acted = node.counters.actor
    _loop(node, plant, k + 1, 200, phi)
    assert node.counters.actor == acted and node.transition[tr.SOURCE] == tr.SOURCE_HELD


def test_a_trip_gives_the_controller_back_what_it_had_adapted_alone(cfg):
    """MRAC's plant model, bent by condemned weights, is restored to what it was when they began."""
    node, plant, phi = _node_and_plant(cfg.replace(**{"edge.controller": "mrac"}))
    mrac = node.controller
    phi = _loop(node, plant, 0, 600, phi)
    node.offer_weights(_blob(node.shape, 5.0), 1)
    k = 600
    while node.counters.actor == 0:  # the install, then the actor's first slot
        before = mrac.theta.copy()
        phi = _loop(node, plant, k, 1, phi)
        k += 1
    at_start = mrac.theta.copy()  # within a step or two of what was saved
    while not node.counters.guard_trips:
        bent = mrac.theta.copy()
        phi = _loop(node, plant, k, 1, phi)
        k += 1
    drift = np.abs(bent - at_start).max()
    assert drift > 1e-3 and not np.allclose(before, at_start)
    # back within the few RLS updates about the save and the restore
    assert np.abs(mrac.theta - at_start).max() < 0.05 * drift


def test_each_saturating_version_trips_and_a_zero_correction_one_brings_the_actor_back(cfg):
    node, plant, phi = _node_and_plant(cfg.replace(**{"edge.guard_hold_steps": 200}), seed=1)
    k = 600
    phi = _loop(node, plant, 0, k, phi)
    for version, kind in enumerate([5.0, -5.0, "alt", 0.0], 1):
        node.offer_weights(_blob(node.shape, kind), version)
        while node.mode != "interleaved":  # held off until the hold ends
            phi = _loop(node, plant, k, 1, phi)
            k += 1
        acted_at, trips, acted = k, node.counters.guard_trips, node.counters.actor
        while node.counters.guard_trips == trips and k - acted_at < 1500:
            phi = _loop(node, plant, k, 1, phi)
            k += 1
        if kind != 0.0:
            assert node.counters.guard_trips == version and k - acted_at <= 500, kind
    # the zero correction ran its 1 500 steps untripped (audits of the controller alone aside)
    assert node.counters.guard_trips == 3 and node.version == 4 and node.counters.actor > acted + 300
    assert [t["version"] for t in node.report()["guard"]["trips"]] == [1, 2, 3]


def test_a_zero_correction_actor_never_trips(cfg):
    node, plant, phi = _node_and_plant(cfg, seed=2)
    node.offer_weights(_blob(node.shape, 0.0), 1)  # from the first step: probed first
    _loop(node, plant, 0, 4000, phi)
    assert node.counters.guard_trips == 0 and node.counters.guard_probes == 1
    # audits alone: the first (1 000 steps) once the no-regression window has filled, then two
    # of 400 at amplitudes not measured since
    assert node.counters.guard_audits == 3 and node.guard.held_steps < 1050 + 2 * 450 + 400
    assert node.guard.condemned == 0 and node.counters.actor > 800  # never condemned


def test_the_classical_controllers_own_costs_never_trip(cfg):
    """PID's own 5000 steps (2.5 s, five amplitude draws) judged as if an actor had run them."""
    node, plant, phi = _node_and_plant(cfg.replace(**{"edge.actor_steps": 0}), seed=3)
    costs, levels, keys = np.empty(5000), np.empty(5000), np.empty(5000, dtype=int)
    for k in range(5000):
        levels[k] = cfg.task.cost_scale * np.abs(node.cpg.current).sum()
        keys[k] = node.cpg.hold_draw
        phi = _loop(node, plant, k, 1, phi)
        costs[k] = node.transition[tr.COST]
    e = cfg.edge
    g = Guard(e.guard_window_steps, e.guard_settle_steps, e.guard_margin, e.guard_margin_abs,
              e.guard_hold_steps, e.guard_regress_window_steps, e.guard_regress_margin,
              e.guard_audit_every_steps, e.guard_audit_steps, keys=len(node.cpg.values))
    events = [g.observe(c, lv, k >= 300, 1, k, key) for k, (c, lv, key) in
              enumerate(zip(costs, levels, keys, strict=True))]
    # audits: the first, and one at an amplitude not measured since it
    assert g.armed and TRIP not in events and PROBE not in events and g.audits == 2
