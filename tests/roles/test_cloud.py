"""The cloud core behind a scripted edge, by hand on a manual clock (no ports, no sleeps): the
updates owed per row and their backlog cap, the BATCH_ACK once none is owed and after any weight
chunks, the publish cadence and its guard against superseding a version the edge does not run
yet, weight re-sends, HEARTBEATs both ways, a repeated batch, and the edge's BYE."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from crl2rt.config import load_config
from crl2rt.control.actor import encode_blob, xavier_weights
from crl2rt.protocol import chunks, messages, wire
from crl2rt.protocol import rows as tr
from crl2rt.protocol.wire import MsgType
from crl2rt.roles.cloud import CloudCore
from crl2rt.roles.links import Links

EDGE, CLOUD = ("10.0.0.2", 9101), ("10.0.0.3", 9102)
SHAPE = ((80, 64, "tanh"), (64, 64, "tanh"), (64, 4, "tanh"))


class StubLearner:
    """The learner's interface to the cloud core, counting what it was asked to do."""

    def __init__(self, cfg) -> None:
        self.cfg = cfg
        self.replay = SimpleNamespace(layout=tr.TransitionLayout(cfg.task.state_dim))
        self.counters = SimpleNamespace(rows=0, updates=0, segments=0)
        self.composer = SimpleNamespace(level_exponent=1.0)
        self.device = "cpu"
        self.observed: list[int] = []
        self.version = 0

    def observe(self, row: np.ndarray) -> None:
        self.observed.append(int(row[tr.STEP]))
        self.counters.rows += 1

    def update(self) -> bool:
        self.counters.updates += 1
        return True

    def export(self) -> tuple[bytes, int]:
        self.version += 1
        return encode_blob(*xavier_weights(SHAPE, self.version)), self.version

    def branches(self) -> dict:
        return {}


class Bench:
    def __init__(self, utd: float = 1.0, publish_every: int = 1000, learner=None, **cloud_args):
        self.cfg = load_config(condition="load1-60hz", overrides={
            "runner.updates_per_step": utd, "runner.publish_every": publish_every})
        h = self.cfg.hash()
        self.learner = learner or StubLearner(self.cfg)
        self.cloud = CloudCore(self.cfg, Links("cloud", h, {"edge": EDGE}), self.learner,
                               **cloud_args)
        self.edge = Links("edge", h, {"cloud": CLOUD}, pacing="sync")
        self.now = 0.0
        self.got: list[tuple[int, bytes]] = []  # what the edge received, in order
        self.edge.say_hello(0.0)
        self._deliver()
        assert self.cloud.links.ready("edge") and self.edge.ready("cloud")
        self.got.clear()

    def _deliver(self) -> None:
        for data, _to in self.edge.take_datagrams():
            self.cloud.receive_datagram(data, EDGE, self.now)
        self.collect()

    def collect(self) -> list[tuple[int, bytes]]:
        new = []
        for data, _to in self.cloud.links.take_datagrams():
            for _link, header, payload in self.edge.receive(data, CLOUD, self.now):
                new.append((header.msg_type, bytes(payload)))
        self.got += new
        return new

    def batch(self, steps, version: int = 0) -> list[tuple[int, bytes]]:
        """A TRANSITIONS batch of these steps; what the cloud sent back at once."""
        rows = np.zeros(len(steps), messages.row_dtype(self.cfg.task.state_dim))
        rows["step"], rows["version"] = steps, version
        self.edge.send("cloud", MsgType.TRANSITIONS, messages.encode_transitions(rows), self.now)
        before = len(self.got)
        self._deliver()
        return self.got[before:]

    def train(self, n: int = 1 << 30) -> list[tuple[int, bytes]]:
        """Up to ``n`` updates, and the publish and answer after them, as a driver runs them."""
        before = len(self.got)
        while self.cloud.training_due and n > 0:
            ran = self.cloud.train(n, self.now)
            n -= ran
            self.collect()
        return self.got[before:]

    def advance(self, t: float) -> list[tuple[int, bytes]]:
        before = len(self.got)
        while (timer := self.cloud.get_timer()) is not None and timer <= t:
            self.now = max(self.now + 1e-6, timer) if timer <= self.now else timer
            self.cloud.handle_timer(self.now)
            self.collect()
        self.now = max(self.now, t)
        return self.got[before:]


def _types(msgs) -> list[int]:
    return [t for t, _p in msgs]


def _acks(msgs) -> list[tuple[int, int]]:
    return [messages.decode_batch_ack(p) for t, p in msgs if t == MsgType.BATCH_ACK]


def test_updates_are_owed_per_row_and_the_ack_waits_until_none_is():
    b = Bench(utd=0.5)
    assert b.batch([0, 1, 2, 3]) == []  # 2 updates owed: no answer yet
    assert b.cloud.training_due and b.learner.observed == [0, 1, 2, 3]
    assert b.train(1) == [] and b.cloud.training_due
    assert _acks(b.train()) == [(3, 0)]  # the second update done: the batch's last step
    assert b.learner.counters.updates == 2 and not b.cloud.training_due
    assert b.train() == []  # answered once


def test_a_fraction_of_an_update_per_row_accumulates_and_a_batch_owing_none_is_answered_at_once():
    b = Bench(utd=0.1)
    assert _acks(b.batch([0, 1, 2, 3])) == [(3, 0)]  # 0.4 owed: nothing to wait for
    assert _acks(b.batch([4, 5, 6, 7])) == [(7, 0)]  # 0.8
    assert b.batch([8, 9, 10, 11]) == []  # 1.2: one update first
    assert _acks(b.train()) == [(11, 0)] and b.learner.counters.updates == 1
    assert b.cloud.due == pytest.approx(0.2)


def test_the_answer_comes_after_the_weight_chunks_it_publishes():
    b = Bench(utd=1.0, publish_every=2)
    b.batch([0, 1, 2, 3])
    sent = b.train()
    n = len(chunks.split(encode_blob(*xavier_weights(SHAPE, 1)), 1, 1024))
    # update 2 publishes version 1; update 4 may not supersede it (the edge runs version 0)
    assert _types(sent) == [MsgType.WEIGHTS_CHUNK] * n + [MsgType.BATCH_ACK]
    assert _acks(sent) == [(3, 1)] and b.cloud.published_version == 1
    re = chunks.Reassembler()
    done = [re.add(p) for t, p in sent if t == MsgType.WEIGHTS_CHUNK]
    assert done[-1] == (1, encode_blob(*xavier_weights(SHAPE, 1)))


def test_a_version_due_far_behind_goes_out_at_once_not_after_the_backlog():
    b = Bench(utd=1.0, publish_every=2)
    for first in (0, 4, 8):  # 12 updates owed before any is run
        b.batch(list(range(first, first + 4)))
    while not any(t == MsgType.WEIGHTS_CHUNK for t, _p in b.got):
        b.cloud.train(1, b.now)
        b.collect()
    # version 1 went out at the start of the call after update 2, not after the backlog
    assert b.learner.counters.updates == 3 and b.cloud.due == 9
    assert _acks(b.train()) == [(11, 1)] and b.learner.counters.updates == 12


def test_the_publish_and_answer_go_out_at_the_time_of_a_call_after_the_last_update():
    b = Bench(utd=0.5, publish_every=2)
    b.batch([0, 1, 2, 3])  # two updates owed
    assert b.cloud.train(1, 0.1) == 1 and b.cloud.train(1, 0.2) == 1
    assert b.cloud.links.outbox == [] and b.cloud.training_due  # the update's start time is stale
    assert b.cloud.train(1, 0.3) == 0 and not b.cloud.training_due
    frames = [wire.decode(data)[0] for data, _to in b.cloud.links.outbox]
    assert [h.msg_type for h in frames][-1] == MsgType.BATCH_ACK
    assert MsgType.WEIGHTS_CHUNK in [h.msg_type for h in frames]
    assert {h.send_time for h in frames} == {0.3}


def test_a_new_version_waits_until_the_edge_runs_the_last_one():
    b = Bench(utd=1.0, publish_every=2)
    b.batch([0, 1, 2, 3])
    b.train()
    b.batch([4, 5, 6, 7], version=0)  # the edge still runs version 0
    assert MsgType.WEIGHTS_CHUNK not in _types(b.train()) and b.cloud.published_version == 1
    b.batch([8, 9, 10, 11], version=1)  # its rows now carry version 1
    assert b.cloud.edge_version == 1
    sent = b.train()
    assert MsgType.WEIGHTS_CHUNK in _types(sent) and _acks(sent) == [(11, 2)]


def test_a_version_the_edge_never_confirms_is_superseded_after_max_version_age_rows():
    b = Bench(utd=1.0, publish_every=2, max_version_age_rows=8)
    b.batch([0, 1, 2, 3])
    b.train()  # version 1 once the batch's updates are done: at row 4
    for first in (4, 8):  # rows 5-12: the edge never says it runs version 1
        b.batch(list(range(first, first + 4)))
        b.train()
    assert b.cloud.published_version == 1  # 8 rows since: not more than 8
    b.batch([12, 13, 14, 15])
    b.train()
    assert b.cloud.published_version == 2  # 12 rows since


def test_a_heartbeat_from_the_edge_says_which_version_it_runs():
    b = Bench(utd=1.0, publish_every=2)
    b.batch([0, 1, 2, 3])
    b.train()
    b.edge.send("cloud", MsgType.HEARTBEAT, messages.encode_cold({"weights_version": 1}), b.now)
    b._deliver()
    assert b.cloud.edge_version == 1
    b.batch([4, 5, 6, 7], version=0)  # rows older than the heartbeat do not lower it
    assert b.cloud.edge_version == 1
    assert MsgType.WEIGHTS_CHUNK in _types(b.train()) and b.cloud.published_version == 2
    for bad in ({"weights_version": True}, {"weights_version": "9"}):  # not a version: ignored
        b.edge.send("cloud", MsgType.HEARTBEAT, messages.encode_cold(bad), b.now)
        b._deliver()
    assert b.cloud.edge_version == 1


def test_the_cloud_heartbeats_every_heartbeat_s_with_its_update_count():
    b = Bench(utd=1.0, heartbeat_s=0.01)
    b.batch([0, 1, 2, 3])
    b.train()
    beats = [messages.decode_cold(p) for t, p in b.advance(0.1) if t == MsgType.HEARTBEAT]
    assert 10 <= len(beats) <= 11 and beats[-1] == {"updates": 4}


def test_a_backlog_past_max_backlog_is_dropped_and_counted():
    b = Bench(utd=1.0, max_backlog=10.0)
    for first in range(0, 16, 4):  # 16 updates owed, nothing trained yet
        b.batch(list(range(first, first + 4)))
    assert b.cloud.dropped_updates == 6 and b.cloud.due == 10.0
    assert _acks(b.train()) == [(15, 0)] and b.learner.counters.updates == 10
    assert b.cloud.report(b.now)["dropped_updates"] == 6


def test_a_repeated_batch_is_answered_and_not_learned_from_twice():
    b = Bench(utd=1.0)
    b.batch([0, 1, 2, 3])
    b.train()
    assert _acks(b.batch([0, 1, 2, 3])) == [(3, 0)]  # the edge's re-send: its answer was lost
    assert b.learner.observed == [0, 1, 2, 3] and b.learner.counters.updates == 4
    assert b.cloud.repeated_batches == 1 and b.cloud.rows_in == 4


def test_weights_are_re_sent_until_the_edge_runs_them_but_not_into_a_silent_edge():
    b = Bench(utd=1.0, publish_every=4, resend_s=0.1, edge_silent_s=1.0)
    b.batch([0, 1, 2, 3])  # the edge last heard at 0 s
    n = _types(b.train()).count(MsgType.WEIGHTS_CHUNK)
    assert n > 0
    assert _types(b.advance(0.35)).count(MsgType.WEIGHTS_CHUNK) == 3 * n  # at 0.1, 0.2, 0.3 s
    late = _types(b.advance(3.0)).count(MsgType.WEIGHTS_CHUNK)
    assert 6 * n <= late <= 7 * n  # up to 1 s after the edge was last heard, then no more

    def beat(version: int) -> None:
        b.edge.send("cloud", MsgType.HEARTBEAT, messages.encode_cold({"weights_version": version}),
                    b.now)
        b._deliver()

    beat(0)  # heard again, still on version 0: the re-sends resume
    assert _types(b.advance(3.15)).count(MsgType.WEIGHTS_CHUNK) >= n
    beat(1)  # it runs version 1: no more
    assert MsgType.WEIGHTS_CHUNK not in _types(b.advance(4.0))


def test_the_edge_bye_ends_the_cloud():
    b = Bench()
    b.edge.bye(0.5)
    b._deliver()
    assert b.cloud.finished and b.edge.links["cloud"].said_bye and b.cloud.get_timer() is None


def test_with_the_real_learner_every_row_is_trained_on_and_its_weights_install_at_an_edge():
    pytest.importorskip("torch")
    from crl2rt.cloud.learner import Learner
    from crl2rt.edge.node import EdgeNode

    cfg = load_config(condition="load1-60hz", overrides={
        "runner.publish_every": 5, "learner.critic_batch": 16})
    b = Bench(publish_every=5, learner=Learner(cfg, "cpu"))
    rows = 0
    for first in range(0, 40, 4):
        b.batch(list(range(first, first + 4)))
        rows += 4
        b.train()
    report = b.cloud.report(b.now)
    assert report["rows"] == report["trained_on"] == rows and report["acks"] == 10
    # one update owed per row; those before the learner's start_step tuples do nothing
    assert rows - cfg.learner.start_step - 2 <= report["updates"] <= rows
    assert report["published_version"] >= 1
    re = chunks.Reassembler()
    blobs = [d for t, p in b.got if t == MsgType.WEIGHTS_CHUNK if (d := re.add(p))]
    node = EdgeNode(cfg)
    node.offer_weights(blobs[0][1], blobs[0][0])  # validated there: the edge's format
