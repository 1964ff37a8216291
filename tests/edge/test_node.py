"""The edge node: interleaving schedule, TICP, fallback, hot-load/rollback, state, allocations."""

from __future__ import annotations

import time
import tracemalloc

import numpy as np
import pytest

from crl2rt.control.actor import NumpyActor, constant_blob, decode_blob, encode_blob, xavier_weights
from crl2rt.control.controllers import make_controller
from crl2rt.control.cpg import CPG
from crl2rt.edge.hygiene import realtime_loop
from crl2rt.edge.node import EdgeNode
from crl2rt.errors import ConfigError, WeightBlobError
from crl2rt.protocol import rows as tr


@pytest.fixture
def cfg(cfg):
    """The shipped config with the error shield off (these readings are random, not tracking),
    and the paper's literal reading: the actor's output is the action, ε_TICP an offset. The
    residual actor and the relative ε_TICP (the defaults) have their own tests below."""
    return cfg.replace(**{"edge.shield_deg": 0.0, "edge.actor_mode": "direct",
                          "edge.ticp_mode": "additive"})


def _blob(node: EdgeNode, seed: int = 0, gain: float = 1.0) -> bytes:
    return encode_blob(*xavier_weights(node.shape, seed, gain))


def _readings(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (n, 4))


def _run(node: EdgeNode, phis: np.ndarray, start: int = 0) -> list[np.ndarray]:
    rows = []
    for k, phi in enumerate(phis, start):
        node.step(k, phi, 0.0)
        rows.append(node.transition.copy())
    return rows


def test_paper_schedule_even_classical_odd_actor(cfg):
    node = EdgeNode(cfg)
    node.offer_weights(_blob(node), 1)
    rows = _run(node, _readings(40))
    sources = [int(r[tr.SOURCE]) for r in rows]
    assert sources == [tr.SOURCE_CLASSICAL, tr.SOURCE_ACTOR] * 20
    assert node.counters.classical == node.counters.actor == 20
    assert [int(r[tr.STEP]) for r in rows] == list(range(40))


def test_configurable_ratio(cfg):
    node = EdgeNode(cfg.replace(**{"edge.classical_steps": 2, "edge.actor_steps": 3}))
    node.offer_weights(_blob(node), 1)
    sources = [int(r[tr.SOURCE]) for r in _run(node, _readings(20))]
    assert sources == [0, 0, 1, 1, 1] * 4


def test_waiting_and_forced_classical_only_modes(cfg):
    node = EdgeNode(cfg)
    assert node.mode == "waiting"  # the classical controller alone: no ε_TICP without weights
    assert all(r[tr.SOURCE] == tr.SOURCE_ALONE for r in _run(node, _readings(10)))
    node.offer_weights(_blob(node), 1)
    node.step(10, np.zeros(4), 0.0)
    assert node.mode == "interleaved" and node.version == 1
    node.force_classical(True)
    assert node.mode == "classical-only"
    rows = _run(node, _readings(10), start=11)
    assert all(r[tr.SOURCE] == tr.SOURCE_ALONE for r in rows)
    assert all(r[tr.VERSION] == 1 for r in rows)  # weights stay installed meanwhile
    node.force_classical(False)
    assert node.mode == "interleaved"


def test_classical_only_equals_the_bare_controller_every_step(cfg):
    node = EdgeNode(cfg, controller="mrac", classical_only=True)
    bare = make_controller("mrac", cfg.controllers)
    cpg = CPG(cfg)
    out = np.zeros(4)
    for k, phi in enumerate(_readings(200)):
        action = node.step(k, phi, 0.0)
        bare.measure(phi)
        bare.act(cpg.current, cpg.next, phi, cfg.sim.dt, out)
        bare.observe(out)
        cpg.advance()
        assert np.array_equal(action, out)


def _exploring(cfg) -> EdgeNode:
    """A node with a zero-correction residual actor in force: the controller runs every step, as
    the plain one does, with ε_TICP on its classical slots; the guard off (no probe hold)."""
    node = EdgeNode(cfg.replace(**{"edge.actor_mode": "residual", "edge.guard_window_steps": 0}))
    node.offer_weights(constant_blob(node.shape, 0.0), 1)
    return node


def _classical_slots(perturbed: EdgeNode, plain: EdgeNode, phis: np.ndarray):
    """(perturbed, plain) actions on the perturbed node's classical slots, step by step."""
    for k, phi in enumerate(phis):
        a, b = perturbed.step(k, phi, 0.0).copy(), plain.step(k, phi, 0.0)
        if perturbed.transition[tr.SOURCE] == tr.SOURCE_CLASSICAL:
            yield a, b


def test_ticp_offsets_classical_actions_within_epsilon(cfg):
    eps = cfg.edge.ticp
    perturbed, plain = _exploring(cfg), EdgeNode(cfg, classical_only=True)
    phis = _readings(800) * 0.05  # small errors: the PID output stays inside the clamp
    offsets = []
    for a, b in _classical_slots(perturbed, plain, phis):
        offsets.extend(a - b)
    offsets = np.asarray(offsets)
    assert offsets.min() >= -eps - 1e-12 and offsets.max() <= eps + 1e-12
    assert len(offsets) == 4 * 400  # the even steps of 800
    assert offsets.std() == pytest.approx(eps / np.sqrt(3), rel=0.1)  # uniform on [-ε, ε]
    assert abs(offsets.mean()) < eps / 10


def test_relative_ticp_scales_the_controllers_action(cfg):
    eps = cfg.edge.ticp
    rel = cfg.replace(**{"edge.ticp_mode": "relative"})  # the default
    perturbed, plain = _exploring(rel), EdgeNode(rel, classical_only=True)
    ratios = []
    for a, b in _classical_slots(perturbed, plain, _readings(800) * 0.05):
        assert np.all(np.abs(a - b) <= eps * np.abs(b) + 1e-12)  # a = b (1 + u), |u| <= ε
        ratios.extend((a / b - 1.0)[np.abs(b) > 1e-6])
    assert np.std(ratios) == pytest.approx(eps / np.sqrt(3), rel=0.1)


def _beside_the_plain_controller(cfg, seed: int, n: int):
    """A node with seeded weights and the bare controller on the same small readings, step by
    step: (node, its action, the controller's own action, the reference actor's mu on the
    actor's steps or None on the classical ones)."""
    node, plain = EdgeNode(cfg), EdgeNode(cfg, classical_only=True)
    node.offer_weights(_blob(node, seed=seed), 1)
    weights = decode_blob(_blob(node, seed=seed), node.shape)
    ref, out = NumpyActor(node.shape), np.zeros(4)
    for k, phi in enumerate(_readings(n) * 0.05):
        action = node.step(k, phi, 0.0).copy()
        base = plain.step(k, phi, 0.0)  # the controller runs every step in both
        on_actor = node.transition[tr.SOURCE] == tr.SOURCE_ACTOR
        yield node, action, base, ref.infer(weights, node.state, out) if on_actor else None


def test_residual_actor_adds_to_the_controller_and_rows_carry_the_deviation(cfg):
    res = cfg.replace(**{"edge.actor_mode": "residual", "edge.ticp_mode": "relative"})  # defaults
    for node, action, base, mu in _beside_the_plain_controller(res, seed=3, n=60):
        if mu is not None:
            assert np.array_equal(action, np.clip(base + mu, -1.0, 1.0))
        else:
            assert np.all(np.abs(action - base) <= cfg.edge.ticp + 1e-12)
        assert np.allclose(node.transition[node.layout.action], action - base, atol=1e-12)
    assert node.counters.actor == 30


def test_residual_actor_falls_back_to_the_plain_controller(cfg):
    res = cfg.replace(**{"edge.actor_mode": "residual", "network.actor_output": "linear"})
    node, plain = EdgeNode(res), EdgeNode(res, classical_only=True)
    w, b, a = xavier_weights(node.shape)
    b[-2][:] = 20.0
    w[-1][:] = 3e38  # the actor's output overflows to inf
    node.offer_weights(encode_blob(w, b, a), 1)
    with realtime_loop():
        for k, phi in enumerate(_readings(20) * 0.05):
            action = node.step(k, phi, 0.0).copy()
            base = plain.step(k, phi, 0.0)
            if k % 2:
                assert node.transition[tr.SOURCE] == tr.SOURCE_FALLBACK
                assert np.array_equal(action, base)
                assert not np.any(node.transition[node.layout.action])
    assert node.counters.fallbacks == 10


def test_actor_steps_run_the_numpy_actor_on_the_state(cfg):
    node = EdgeNode(cfg)
    node.offer_weights(_blob(node, seed=3), 1)
    weights = decode_blob(_blob(node, seed=3), node.shape)
    ref = NumpyActor(node.shape)
    out = np.zeros(4)
    for k, phi in enumerate(_readings(10)):
        action = node.step(k, phi, 0.0)
        if node.transition[tr.SOURCE] == tr.SOURCE_ACTOR:
            assert np.array_equal(action, ref.infer(weights, node.state, out))


def test_non_finite_actor_output_falls_back_to_classical(cfg):
    linear = cfg.replace(**{"network.actor_output": "linear"})
    node = EdgeNode(linear)
    w, b, a = xavier_weights(node.shape)
    b[-2][:] = 20.0  # last hidden layer saturates at +1 ...
    w[-1][:] = 3e38  # ... and 64 finite float32 products of 3e38 overflow to inf
    node.offer_weights(encode_blob(w, b, a), 1)
    with realtime_loop():
        rows = _run(node, _readings(20))
    assert node.counters.fallbacks == 10 and node.counters.actor == 0
    assert [int(r[tr.SOURCE]) for r in rows[1::2]] == [tr.SOURCE_FALLBACK] * 10
    assert all(np.all(np.abs(r[node.layout.action]) <= 1.0) for r in rows)


def test_actions_are_always_clamped(cfg):
    node = EdgeNode(cfg.replace(**{"network.actor_output": "linear"}))
    node.offer_weights(_blob(node, gain=50.0), 1)
    for r in _run(node, _readings(50)):
        assert np.all(np.abs(r[node.layout.action]) <= 1.0)


@pytest.mark.parametrize("damage", ["wrong_shape", "nan", "truncated", "stale_version"])
def test_bad_blob_is_rejected_and_old_weights_stay(cfg, damage):
    node = EdgeNode(cfg)
    node.offer_weights(_blob(node, seed=1), 1)
    _run(node, _readings(4))
    before = node.active
    w, b, a = xavier_weights(node.shape, 2)
    version = 2
    if damage == "wrong_shape":
        blob = encode_blob(*xavier_weights(((80, 32, "tanh"), (32, 4, "tanh")), 2))
    elif damage == "nan":
        w[1][3, 5] = np.nan
        blob = encode_blob(w, b, a)
    elif damage == "truncated":
        blob = encode_blob(w, b, a)[:-7]
    else:
        blob, version = encode_blob(w, b, a), 1
    with pytest.raises(WeightBlobError):
        node.offer_weights(blob, version)
    rows = _run(node, _readings(4), start=4)
    assert node.active is before and node.version == 1 and node.pending is None
    assert all(r[tr.VERSION] == 1 for r in rows)
    assert node.counters.rejected_blobs == 1


def test_install_happens_only_in_a_classical_slot(cfg):
    node = EdgeNode(cfg)
    node.offer_weights(_blob(node, seed=1), 1)
    _run(node, _readings(3))  # steps 0 (install v1), 1, 2
    node.offer_weights(_blob(node, seed=2), 2)  # offered before actor step 3
    rows = _run(node, _readings(4), start=3)
    assert [(int(r[tr.STEP]), int(r[tr.SOURCE]), int(r[tr.VERSION])) for r in rows] == [
        (3, 1, 1), (4, 0, 2), (5, 1, 2), (6, 0, 2)]
    assert node.counters.installs == 2
    report = node.report()
    assert report["weight_version"] == 2 and report["counters"]["installs"] == 2


def test_rollback_reinstalls_the_previous_version(cfg):
    node = EdgeNode(cfg)
    assert not node.rollback()
    node.offer_weights(_blob(node, seed=1), 1)
    _run(node, _readings(2))
    node.offer_weights(_blob(node, seed=2), 2)
    _run(node, _readings(2), start=2)
    assert node.version == 2
    assert node.rollback()
    rows = _run(node, _readings(2), start=4)
    assert node.version == 1 and rows[1][tr.VERSION] == 1
    v1 = decode_blob(_blob(node, seed=1), node.shape)
    assert np.array_equal(node.active.weights[0], v1.weights[0])


def test_state_layout_matches_eq_76(cfg):
    node = EdgeNode(cfg)
    scale = cfg.task.angle_scale_rad
    phis, actions = _readings(12), []
    for k, phi in enumerate(phis):
        node.step(k, phi, 0.0)
        actions.append(node.action.copy())
    # the state of the last step: pairs (o^n, a^n) oldest first, a^n the action that led to o^n
    s = node.state
    m = cfg.task.history
    for j in range(m + 1):
        n = len(phis) - 1 - m + j
        block = s[8 * j : 8 * j + 8]
        assert np.allclose(block[:4], phis[n] / scale)
        assert np.allclose(block[4:], actions[n - 1])
    cpg = CPG(cfg)
    for _ in range(len(phis) - 1):
        cpg.advance()
    assert np.allclose(s[8 * (m + 1) :], cpg.window.reshape(-1) / scale)


def test_bad_sensor_values_and_stale_steps_are_counted_not_fatal(cfg):
    node = EdgeNode(cfg)
    node.step(0, np.array([0.1, 0.2, 0.3, 0.4]), 0.0)
    action = node.step(1, np.array([np.nan, 0.2, np.inf, 0.4]), 0.0)
    assert node.counters.bad_sensor == 2 and np.all(np.isfinite(action))
    assert np.all(np.isfinite(node.state))
    last = action.copy()
    assert np.array_equal(node.step(1, np.zeros(4), 0.0), last)  # duplicate
    assert node.counters.stale_steps == 1
    node.step(5, np.zeros(4), 0.0)  # steps 2..4 lost: the reference stays in time
    assert node.counters.skipped_steps == 3 and node.cpg.step == 6
    action = node.step(2**63, np.zeros(4), 0.0)  # absurd jump: a restart, not 2^63 CPG steps
    assert node.counters.resyncs == 1 and np.all(np.isfinite(action))


def test_damage_is_flagged_and_counted(cfg):
    node = EdgeNode(cfg)
    node.step(0, np.array([0.0, 0.0, 2.0, 0.0]), 0.0)  # 2 rad = 115 deg from a zero reference
    assert node.transition[tr.DAMAGE] == 1.0 and node.counters.damage == 1


@pytest.mark.parametrize(("controller", "actor_mode", "ticp_mode"),
                         [("pid", "direct", "additive"), ("apid", "direct", "additive"),
                          ("mrac", "direct", "additive"), ("pid", "residual", "relative")])
def test_steps_allocate_nothing(cfg, controller, actor_mode, ticp_mode):
    long_hold = cfg.replace(**{"reference.amplitude_hold_s": 1000.0,  # no amplitude draw inside
                               "edge.actor_mode": actor_mode, "edge.ticp_mode": ticp_mode})
    node = EdgeNode(long_hold, controller=controller, timer=time.perf_counter_ns)
    node.offer_weights(_blob(node), 1)
    phis = _readings(15_000)
    steps = list(range(len(phis)))
    held = np.full(4, 0.25)  # the plant reports a held action on every third step

    def step(k: int) -> None:
        if k % 3 == 0:
            node.take_applied(steps[k], held)
        node.step(steps[k], phis[k], 0.0)

    for k in range(5000):  # long enough to fill the guard's windows (rings of Python floats)
        step(k)
    tracemalloc.start()
    try:
        for k in range(5000, 5100):  # counters (Python ints) are now objects made while tracing
            step(k)
        start, _ = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        for k in range(5100, 15_000):
            step(k)
        end, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    # a step that kept even one small object would keep 9 900 of them (over 270 kB). What may
    # differ is a few blocks in CPython's free lists (floats, tuples), which tracemalloc counts
    # as held where they were first made: so bound the growth rather than list the files (the
    # file-by-file form failed now and then when the machine was loaded, for that reason)
    assert end - start < 1024
    # only CPython's own short-lived objects (iterators, frames) come and go: bounded, not per step
    assert peak - start < 4096


def test_realtime_loop_freezes_and_restores_the_collector():
    import gc

    assert gc.isenabled()
    with realtime_loop():
        assert not gc.isenabled() and gc.get_freeze_count() > 0
        assert np.geterr()["over"] == "ignore"
    assert gc.isenabled() and gc.get_freeze_count() == 0


def test_shield_gives_the_actors_turn_to_the_classical_controller(cfg):
    shielded = cfg.replace(**{"edge.shield_deg": 45.0})
    node = EdgeNode(shielded)
    node.offer_weights(_blob(node), 1)
    node.step(0, np.zeros(4), 0.0)
    near = node.step(1, np.zeros(4), 0.0).copy()  # reference ~0 at the start: small errors
    assert node.transition[tr.SOURCE] == tr.SOURCE_ACTOR
    node.step(2, np.zeros(4), 0.0)
    node.step(3, np.array([0.0, 0.0, np.radians(50), 0.0]), 0.0)  # 50 deg error on wing 3
    assert node.transition[tr.SOURCE] == tr.SOURCE_FALLBACK
    assert node.counters.shielded == 1 and node.counters.fallbacks == 0
    assert np.all(np.isfinite(near))


def test_warm_up_leaves_the_node_as_if_fresh(cfg):
    warmed, fresh = EdgeNode(cfg), EdgeNode(cfg)
    warmed.warm_up()
    assert warmed.counters == fresh.counters and warmed.active is None and warmed.version == 0
    for k, phi in enumerate(_readings(50)):
        assert np.array_equal(warmed.step(k, phi, 0.0), fresh.step(k, phi, 0.0))


def test_gain_mode_scales_the_controller_and_needs_relative_ticp(cfg):
    with pytest.raises(ConfigError, match=r"edge\.ticp_mode"):
        EdgeNode(cfg.replace(**{"edge.actor_mode": "gain"}))  # the fixture's additive ε_TICP
    gain = cfg.replace(**{"edge.actor_mode": "gain", "edge.ticp_mode": "relative"})
    for node, action, base, mu in _beside_the_plain_controller(gain, seed=2, n=40):
        u = node.transition[node.layout.action]  # the row carries the gain change
        if mu is not None:
            assert np.allclose(u, mu)
        else:
            assert np.all(np.abs(u) <= cfg.edge.ticp)
        assert np.allclose(action, np.clip(base * (1.0 + u), -1.0, 1.0))


# -- the plant's applied action (SENSOR, protocol 3) -------------------------------------------
def _newest_pair_action(node: EdgeNode) -> np.ndarray:
    pairs = node.cfg.task.history + 1
    return node.state[(pairs - 1) * 8 + 4 : pairs * 8]  # Eq. 76: the newest pair's a^n


@pytest.mark.parametrize("actor_mode", ["direct", "residual"])
def test_a_held_action_goes_into_the_history_and_the_amended_row(cfg, actor_mode):
    from crl2rt.edge.applied import AMENDED, AS_CHOSEN

    node = EdgeNode(cfg.replace(**{"edge.actor_mode": actor_mode}))
    phis = _readings(3)
    node.step(0, phis[0], 0.0)
    held = node.action.copy()
    assert node.take_applied(1, held) == AS_CHOSEN  # applied as chosen: nothing to amend
    node.step(1, phis[1], 0.0)
    chosen, base = node.action.copy(), node._base.copy()
    np.testing.assert_array_equal(_newest_pair_action(node), held)
    # step 1's ACTION missed its deadline: the plant held step 0's action
    assert node.take_applied(2, held) == AMENDED and node.counters.unapplied == 1
    want = held if actor_mode == "direct" else held - base
    np.testing.assert_allclose(node.amended_action, want, atol=1e-15)
    assert not np.allclose(chosen, held)
    node.step(2, phis[2], 0.0)
    np.testing.assert_array_equal(_newest_pair_action(node), held)  # not the chosen one


def test_invalid_applied_actions_are_ignored_and_a_new_life_has_nothing_to_amend(cfg):
    from crl2rt.edge.applied import AS_CHOSEN, INVALID

    node = EdgeNode(cfg)
    node.step(0, _readings(1)[0], 0.0)
    chosen = node.action.copy()
    for bad in ((np.nan, 0.0, 0.0, 0.0), (2.0, 0.0, 0.0, 0.0), (0.0, 0.0, -np.inf, 0.0)):
        assert node.take_applied(1, bad) == INVALID
    assert node.counters.bad_applied == 3 and node.counters.unapplied == 0
    np.testing.assert_array_equal(node._last_action, chosen)
    assert node.take_applied(0, (0.5,) * 4) == AS_CHOSEN  # a stale reading
    node.reset(np.zeros(4), 7)
    assert node.take_applied(7, (0.5,) * 4) == AS_CHOSEN  # the first reading of a life
    assert node.counters.unapplied == 0


def test_the_gain_actor_cannot_write_an_applied_action_on_a_zero_base(cfg):
    from crl2rt.edge.applied import UNWRITABLE

    node = EdgeNode(cfg.replace(**{"edge.actor_mode": "gain", "edge.ticp_mode": "relative"}))
    node.step(0, np.zeros(4), 0.0)
    node._base[:] = (0.0, 0.2, 0.2, 0.2)  # the controller's own action on wing 1 was zero
    assert node.take_applied(1, (0.1, 0.1, 0.1, 0.1)) == UNWRITABLE


def test_the_mrac_model_learns_from_the_applied_action(cfg):
    node = EdgeNode(cfg, controller="mrac")
    node.step(0, _readings(1)[0], 0.0)
    held = np.array([0.3, -0.3, 0.1, 0.0])
    node.take_applied(1, held)
    np.testing.assert_array_equal(node.controller.regressor[:, node.controller.order], held)


def test_across_lost_readings_the_last_row_is_amended_up_to_a_bound(cfg):
    from crl2rt.edge.applied import AMENDED, AS_CHOSEN, MAX_AMEND_GAP

    node = EdgeNode(cfg)
    phis = _readings(2)
    node.step(0, phis[0], 0.0)
    node.step(1, phis[1], 0.0)
    held = np.full(4, 0.125)
    # readings 2-4 lost: reading 5 says the plant held another action, so ACTION 1 never applied
    assert node.take_applied(5, held) == AMENDED and node.amended_step == 1
    node.step(5, phis[0], 0.0)
    # past the bound the plant's watchdog may have put zero torque in between: the row stays,
    # the history still takes what the plant integrated last
    assert node.take_applied(6 + MAX_AMEND_GAP, np.zeros(4)) == AS_CHOSEN
    assert node.counters.unapplied == 2
    np.testing.assert_array_equal(node._last_action, np.zeros(4))


# -- what the cloud sends: versions, and what the plant reads --------------------------------
@pytest.mark.parametrize(("version", "ok"), [(0, False), (1, True), (2**31 - 1, True),
                                             (2**31, False), (2**32 - 1, False),
                                             (2**64 - 1, False), (-1, False)])
def test_weight_versions_outside_1_to_2_31_minus_1_are_refused(cfg, version, ok):
    node = EdgeNode(cfg)
    if ok:
        node.offer_weights(_blob(node), version)
        _run(node, _readings(2))
        assert node.version == version and node.transition[tr.VERSION] == version
        return
    with pytest.raises(WeightBlobError, match=r"outside 1\.\.2147483647"):
        node.offer_weights(_blob(node), version)
    assert node.counters.rejected_blobs == 1 and node.pending is None


def test_a_rolled_back_version_is_not_taken_again(cfg):
    node = EdgeNode(cfg)
    for v in (1, 2):
        node.offer_weights(_blob(node, seed=v), v)
        _run(node, _readings(2), start=2 * v)
    assert node.rollback()
    _run(node, _readings(2), start=6)
    assert node.version == 1
    with pytest.raises(WeightBlobError, match="not newer than 2"):
        node.offer_weights(_blob(node, seed=2), 2)
    node.offer_weights(_blob(node, seed=3), 3)


def test_angles_beyond_two_turns_hold_the_last_good_reading(cfg):
    node = EdgeNode(cfg)
    node.step(0, np.array([0.1, 0.2, 0.3, 0.4]), 0.0)
    node.step(1, np.array([1e300, -1e300, 13.0, 0.4]), 0.0)
    assert node.counters.bad_sensor == 3
    assert np.isfinite(node.transition[tr.COST]) and node.transition[tr.COST] < 1.0
    np.testing.assert_array_equal(node._phi, [0.1, 0.2, 0.3, 0.4])


def test_the_guard_is_in_the_report_and_window_zero_turns_it_off(cfg):
    node = EdgeNode(cfg)
    report = node.report()
    assert report["counters"]["guard_trips"] == 0 and report["guard"]["trips"] == []
    assert report["guard"]["armed"] is False and report["guard"]["holding"] is False
    off = EdgeNode(cfg.replace(**{"edge.guard_window_steps": 0}))
    off.offer_weights(_blob(off, gain=50.0), 1)
    rows = _run(off, _readings(600))  # a wild actor on random readings, never judged
    assert off.counters.guard_probes == 0 and rows[-1][tr.SOURCE] == tr.SOURCE_ACTOR


def test_a_life_starting_on_an_invalid_reading_starts_at_rest(cfg):
    """A huge or non-finite first reading of a life is not taken into the state (its float32
    row would be refused by the cloud): the node starts at rest and counts it."""
    node = EdgeNode(cfg)
    node.reset(np.array([1e300, 0.1, np.nan, -0.2]), 7)
    assert node.counters.bad_sensor == 1
    node.step(7, np.array([1e300, 0.1, np.nan, -0.2]), 0.0)
    row = node.transition
    assert np.isfinite(row.astype(np.float32)).all()


def test_stage_timing_keeps_one_sample_per_step_of_each_stage(cfg):
    node = EdgeNode(cfg, timer=time.perf_counter_ns)
    node.offer_weights(_blob(node), 1)
    _run(node, _readings(400))
    s = node.telemetry.summary()
    assert s["cpg"]["count"] == s["state"]["count"] == s["cost"]["count"] == 400
    assert s["classical"]["count"] + s["actor"]["count"] == 400 and s["actor"]["count"] > 100
    assert s["weight_install"]["count"] == 1
    untimed = EdgeNode(cfg)
    _run(untimed, _readings(10))
    assert all(v["count"] == 0 for v in untimed.telemetry.summary().values())
