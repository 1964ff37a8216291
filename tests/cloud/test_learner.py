"""Replay tuples (SARSA pairing), learner updates, export versions, checkpoint and resume."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from crl2rt.cloud import checkpoint  # noqa: E402
from crl2rt.cloud.learner import Learner  # noqa: E402
from crl2rt.cloud.replay import ReplayBuffer  # noqa: E402
from crl2rt.protocol import rows as tr  # noqa: E402


def _row(layout, step, cost, damage=0.0, value=None):
    row = np.zeros(layout.width)
    row[tr.STEP], row[tr.COST], row[tr.DAMAGE] = step, cost, damage
    row[layout.state] = step if value is None else value
    row[layout.action] = -step if value is None else value
    return row


def test_replay_pairs_consecutive_rows_into_sarsa_tuples(cfg):
    buf = ReplayBuffer(10, cfg.task.state_dim, torch.device("cpu"))
    lay = buf.layout
    assert not buf.observe(_row(lay, 0, 0.5))
    assert buf.observe(_row(lay, 1, 0.7))
    b = buf.sample(4)
    assert torch.all(b["s"] == 0) and torch.all(b["s2"] == 1) and torch.all(b["a2"] == -1)
    assert torch.allclose(b["r"], torch.tensor(0.7))  # r_k is the cost seen at k + 1
    assert torch.all(b["done"] == 0)


def test_replay_batches_hold_state_and_action_together_contiguous(cfg):
    buf = ReplayBuffer(10, cfg.task.state_dim, torch.device("cpu"))
    values = np.random.default_rng(0).uniform(-1, 1, 8).astype(np.float32)
    for k in range(8):
        buf.observe(_row(buf.layout, k, float(k), value=values[k]))
    b = buf.sample(16)
    for sa, s, a in (("sa", "s", "a"), ("sa2", "s2", "a2")):
        assert b[sa].is_contiguous() and torch.equal(b[sa], torch.cat((b[s], b[a]), 1))
    assert b["s"].data_ptr() == b["sa"].data_ptr()  # views, not copies
    k = b["r"].long() - 1  # the tuple (k, k + 1) has r = the cost of row k + 1 = k + 1
    assert torch.equal(b["s"][:, 0], torch.from_numpy(values)[k])
    assert torch.equal(b["a2"][:, 0], torch.from_numpy(values)[k + 1])


def test_replay_stores_a_tuple_rounded_to_float32_as_torch_rounds_it(cfg):
    buf = ReplayBuffer(4, cfg.task.state_dim, torch.device("cpu"))
    lay = buf.layout
    rows = [_row(lay, k, 0.1 + k / 3) for k in (0, 1)]
    rng = np.random.default_rng(1)
    for row in rows:
        row[lay.state] = rng.normal(0, 1e3, len(row[lay.state])) / 7
    buf.observe(rows[0])
    buf.observe(rows[1])
    expected = torch.from_numpy(np.stack(rows)).to(torch.float32)
    assert torch.equal(buf.state_dict()["rows"][0], expected)


def test_replay_breaks_chains_at_gaps_and_after_damage(cfg):
    buf = ReplayBuffer(10, cfg.task.state_dim, torch.device("cpu"))
    lay = buf.layout
    made = [buf.observe(_row(lay, k, 0.1, damage=1.0 if k == 2 else 0.0)) for k in (0, 1, 2, 3)]
    assert made == [False, True, True, False]  # 2 ends the life; 3 starts a new one
    assert buf.observe(_row(lay, 5, 0.1)) is False  # gap
    assert buf.size == 2
    b = buf.sample(64)
    assert set(b["done"].tolist()) == {0.0, 1.0}


def test_replay_ring_keeps_the_newest(cfg):
    buf = ReplayBuffer(3, cfg.task.state_dim, torch.device("cpu"))
    for k in range(10):
        buf.observe(_row(buf.layout, k, float(k)))
    assert buf.size == 3 and buf.added == 9
    assert set(buf.sample(200)["r"].tolist()) == {7.0, 8.0, 9.0}


def _feed(learner, n, start=0, seed=0):
    rng = np.random.default_rng(seed)
    lay = learner.replay.layout
    for k in range(start, start + n):
        learner.observe(_row(lay, k, float(rng.uniform(0, 1)), value=rng.uniform(-1, 1)))
        learner.update()


def test_updates_start_at_start_step_and_change_both_networks(cfg):
    learner = Learner(cfg, "cpu")
    actor0 = [p.detach().clone() for p in learner.actor.parameters()]
    critic0 = [p.detach().clone() for p in learner.critic.parameters()]
    _feed(learner, cfg.learner.start_step)  # start_step rows give start_step - 1 tuples
    assert learner.counters.updates == 0
    _feed(learner, 5, start=cfg.learner.start_step)
    assert learner.counters.updates == 5
    assert any(not torch.equal(a, b) for a, b in zip(actor0, learner.actor.parameters(), strict=True))
    assert any(not torch.equal(a, b) for a, b in zip(critic0, learner.critic.parameters(), strict=True))
    assert all(np.isfinite(learner.losses()))


def test_export_versions_increase(cfg):
    learner = Learner(cfg, "cpu")
    assert [learner.export()[1] for _ in range(3)] == [1, 2, 3]


def test_checkpoint_resume_continues_exactly(cfg, tmp_path):
    small = cfg.replace(**{"composer.segment_steps": 20, "learner.critic_batch": 32,
                           "reference.amplitude_hold_s": 0.002, "composer.level_rule": "fit",
                           "composer.level_fit_blocks": 2})
    a = Learner(small, "cpu")
    _feed(a, 50)  # the level fit: 6 groups of two 4-row blocks, and half a block
    path = checkpoint.save(a, tmp_path / "learner.pt")
    b = checkpoint.load(Learner(small, "cpu", seed=99), path)
    _feed(a, 30, start=50, seed=1)
    _feed(b, 30, start=50, seed=1)
    for pa, pb in zip(a.actor.parameters(), b.actor.parameters(), strict=True):
        assert torch.equal(pa, pb)
    assert a.counters == b.counters and a.export() == b.export()
    assert a.level_fit.state_dict() == b.level_fit.state_dict() and a.level_fit.groups == 10
    assert a.composer.state_dict()["best_q"] == b.composer.state_dict()["best_q"]


def test_checkpoint_refuses_another_config_and_garbage(cfg, tmp_path):
    path = checkpoint.save(Learner(cfg, "cpu"), tmp_path / "a.pt")
    other = cfg.replace(**{"learner.gamma": 0.8})
    with pytest.raises(checkpoint.CheckpointError, match="config"):
        checkpoint.load(Learner(other, "cpu"), path)
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(checkpoint.CheckpointError):
        checkpoint.load(Learner(cfg, "cpu"), junk)


def _feed_costs(learner, costs, start=0):
    lay = learner.replay.layout
    for k, cost in enumerate(costs, start):
        row = _row(lay, k, cost, value=0.1)
        row[learner.row_level.commands] = 1.0  # a steady reference level
        learner.observe(row)


def test_a_segment_much_worse_than_the_best_ends_at_the_first_check(cfg):
    c = cfg.replace(**{"composer.segment_steps": 400, "composer.abort_check_fraction": 0.25})
    learner = Learner(c, "cpu")
    _feed_costs(learner, [0.1] * 400)  # the first segment sets the best
    assert learner.counters.segments == 1 and learner.counters.segment_rows == 0
    margin = learner.composer.abort_margin  # of a mean over n steps: widest at the first check
    _feed_costs(learner, [0.1 * (1 + 2 * margin(100))] * 100, start=400)
    assert learner.branches().get("abort") == 1 and learner.counters.segment_rows == 0
    assert np.array_equal(learner._theta(), learner.composer.best_theta)
    # a segment within the margin runs its full length
    _feed_costs(learner, [0.1 * (1 + 0.5 * margin(400))] * 399, start=500)
    assert learner.counters.segments == 2 and learner.counters.segment_rows == 399
    _feed_costs(learner, [0.1], start=899)
    assert learner.counters.segments == 3 and learner.counters.segment_rows == 0


def test_without_a_margin_segments_run_their_full_length(cfg):
    c = cfg.replace(**{"composer.segment_steps": 400, "composer.abort_margin": 0.0})
    learner = Learner(c, "cpu")
    _feed_costs(learner, [0.1] * 400 + [1.0] * 399)
    assert learner.counters.segments == 1 and "abort" not in learner.branches()


def test_best_weights_mean_keeps_the_mean_of_the_weights_the_edge_ran(cfg):
    c = cfg.replace(**{"composer.segment_steps": 400})  # the default: the mean
    learner = Learner(c, "cpu")
    a, b = np.full_like(learner._theta(), 0.01), np.full_like(learner._theta(), 0.05)
    learner._set_theta(a)
    learner.export()  # the edge runs a for the first 100 rows ...
    _feed_costs(learner, [0.1] * 100)
    learner._set_theta(b)
    learner.export()  # ... and b for the other 300
    _feed_costs(learner, [0.1] * 300, start=100)
    assert learner.counters.segments == 1  # the first segment: its Q-bar and these weights
    np.testing.assert_allclose(learner.composer.best_theta, (100 * a + 300 * b) / 400, rtol=1e-6)
    assert np.array_equal(learner._theta(), b.astype(np.float32))  # learning goes on from the end
    end = Learner(cfg.replace(**{"composer.segment_steps": 400, "composer.best_weights": "end"}), "cpu")
    end._set_theta(a)
    end.export()
    _feed_costs(end, [0.1] * 400)
    np.testing.assert_allclose(end.composer.best_theta, a, rtol=1e-6)


@pytest.mark.parametrize("rule", ["fit", "linear"])
def test_the_level_exponent_is_fitted_from_the_rows_and_given_to_the_composer(cfg, rule):
    """Cost = 0.1 level^1.4, the level redrawn every amplitude hold (100 steps here)."""
    c = cfg.replace(**{"composer.level_rule": rule, "composer.level_fit_blocks": 4,
                       "composer.segment_steps": 400, "reference.amplitude_hold_s": 0.05})
    learner = Learner(c, "cpu")
    lay, rng = learner.replay.layout, np.random.default_rng(0)
    for k in range(1200):
        if k % 100 == 0:
            command = rng.uniform(0.5, 1.0)
        row = _row(lay, k, 0.0, value=0.1)
        row[learner.row_level.commands] = command
        level = learner.row_level.scale * 4 * command
        row[tr.COST] = 0.1 * level ** 1.4
        learner.observe(row)
    assert learner.counters.segments == 3
    expected = 1.4 if rule == "fit" else 1.0
    assert learner.composer.level_exponent == pytest.approx(expected, abs=1e-9)
    if rule == "fit":
        assert learner.level_fit.groups == 3


def test_rows_of_the_classical_controller_alone_train_the_critic_but_no_segment(cfg):
    """The guard's holds and audits (source 3) ran no weights: the composer does not judge them."""
    c = cfg.replace(**{"composer.segment_steps": 400})
    learner = Learner(c, "cpu")
    layout = tr.TransitionLayout(c.task.state_dim)
    for k in range(1000):
        row = _row(layout, k, 0.1)
        row[tr.SOURCE] = tr.SOURCE_ALONE
        learner.observe(row)
    assert learner.counters.rows == 1000 and learner.counters.tuples == 999
    assert learner.counters.segments == 0 and learner.counters.segment_rows == 0
    assert learner.live_rows == 0  # not folded into the mean of the weights the edge ran
    _feed_costs(learner, [0.1] * 400, start=1000)
    assert learner.counters.segments == 1


def test_the_first_row_of_a_hold_after_a_trip_ends_the_segment_as_tripped(cfg):
    """Source 4: the edge's guard stopped the weights. The segment so far is judged, and the
    weights go back to the best; the hold's further rows, and an audit's (source 3), do not."""
    c = cfg.replace(**{"composer.segment_steps": 400})
    learner = Learner(c, "cpu")
    _feed_costs(learner, [0.1] * 400)  # the first segment sets the best
    best = learner.composer.best_theta.copy()
    _feed_costs(learner, [0.1] * 150, start=400)
    learner._set_theta(best + 1.0)  # the weights drifted since
    layout = learner.replay.layout

    def alone(source, start, n):
        for k in range(start, start + n):
            row = _row(layout, k, 0.1, value=0.1)
            row[tr.SOURCE] = source
            learner.observe(row)

    alone(tr.SOURCE_ALONE, 550, 50)  # an audit
    assert learner.branches() == {"first": 1} and learner.counters.segment_rows == 150
    alone(tr.SOURCE_HELD, 600, 300)
    assert learner.branches() == {"first": 1, "tripped": 1}
    assert learner.counters.segments == 2 and learner.counters.segment_rows == 0
    np.testing.assert_allclose(learner._theta(), best, rtol=1e-6)
    _feed_costs(learner, [0.1] * 100, start=900)
    alone(tr.SOURCE_HELD, 1000, 1)  # a second trip, after 100 rows under the actor
    assert learner.branches() == {"first": 1, "tripped": 2}
