"""The edge core between a scripted plant and a scripted cloud, by hand on a manual clock (no
ports, no sleeps): one ACTION per reading, repeated and older readings, lives and reset
requests, the applied-action amendment, sync's hold on the cloud's BATCH_ACK, the cloud and
stale-weights watchdogs, and a silent plant ending the run."""

from __future__ import annotations

import numpy as np
import pytest

from crl2rt.config import load_config
from crl2rt.control.actor import encode_blob, xavier_weights
from crl2rt.edge.node import EdgeNode
from crl2rt.protocol import chunks, messages
from crl2rt.protocol import rows as tr
from crl2rt.protocol.wire import MsgType
from crl2rt.roles.edge import EdgeCore
from crl2rt.roles.links import Links

PLANT, EDGE, CLOUD = ("10.0.0.1", 9100), ("10.0.0.2", 9101), ("10.0.0.3", 9102)
DT = 5e-4
ZERO = (0.0, 0.0, 0.0, 0.0)
FAR = (3.5, 0.0, 0.0, 0.0)  # wing 1 at 200°: damage against any reference


class Bench:
    """An edge core, the plant's and the cloud's links, and what the edge sent each of them."""

    def __init__(self, pacing: str = "lockstep", cloud: bool = True, **edge_args) -> None:
        self.cfg = load_config(condition="load1-60hz")
        h = self.cfg.hash()
        peers = {"plant": PLANT, "cloud": CLOUD} if cloud else {"plant": PLANT}
        self.edge = EdgeCore(self.cfg, Links("edge", h, peers, pacing=pacing), pacing,
                             classical_only=not cloud, **edge_args)
        self.plant = Links("plant", h, {"edge": EDGE}, pacing=pacing)
        self.cloud = Links("cloud", h, {"edge": EDGE}) if cloud else None
        self.now = 0.0
        self.actions: list[tuple] = []  # decoded ACTIONs, in order
        self.to_cloud: list[tuple[int, bytes]] = []  # (type, payload)
        self.plant.say_hello(0.0)
        self._deliver(self.plant, PLANT)
        if cloud:
            self.cloud.say_hello(0.0)
            self._deliver(self.cloud, CLOUD)
        assert self.edge.links.ready(*peers)

    def _deliver(self, src: Links, address) -> None:
        for data, _to in src.take_datagrams():
            self.edge.receive_datagram(data, address, self.now)
        self._collect()

    def _collect(self) -> None:
        for data, to in self.edge.links.take_datagrams():
            dst = self.plant if to == PLANT else self.cloud
            for _link, header, payload in dst.receive(data, EDGE, self.now):
                if to == PLANT:
                    assert header.msg_type == MsgType.ACTION
                    self.actions.append(messages.decode_action(payload))
                else:
                    self.to_cloud.append((header.msg_type, bytes(payload)))

    def sensor(self, k: int, life_time: float | None = None, phi=ZERO, applied=ZERO) -> list:
        """SENSOR k (at ``now``); the ACTIONs it was answered with."""
        before = len(self.actions)
        lt = k * DT if life_time is None else life_time
        self.plant.send("edge", MsgType.SENSOR, messages.encode_sensor(k, lt, phi, applied), self.now)
        self._deliver(self.plant, PLANT)
        return self.actions[before:]

    def from_cloud(self, msg_type: int, payload: bytes) -> None:
        self.cloud.send("edge", msg_type, payload, self.now)
        self._deliver(self.cloud, CLOUD)

    def weights(self, version: int) -> None:
        blob = encode_blob(*xavier_weights(self.edge.node.shape, version))
        for c in chunks.split(blob, version, 1024):
            self.from_cloud(MsgType.WEIGHTS_CHUNK, c)

    def advance(self, t: float) -> None:
        """The clock to ``t``, firing the edge's timers that fall due on the way."""
        while (timer := self.edge.get_timer()) is not None and timer <= t:
            self.now = max(self.now + 1e-6, timer) if timer <= self.now else timer
            self.edge.handle_timer(self.now)
            self._collect()
        self.now = max(self.now, t)

    def batches(self) -> list[np.ndarray]:
        return [messages.decode_transitions(p, self.cfg.task.state_dim)
                for t, p in self.to_cloud if t == MsgType.TRANSITIONS]


def test_each_reading_gets_one_action_the_node_computes():
    b = Bench(cloud=False)
    ref = EdgeNode(b.cfg, classical_only=True)
    ref.reset(np.zeros(4))
    rng = np.random.default_rng(0)
    for k in range(50):
        phi = tuple(rng.normal(0.0, 0.2, 4))
        b.now = k * DT
        [action] = b.sensor(k, phi=phi)
        expected = ref.step(k, np.array(phi), b.now)
        assert action[0] == k and action[4] == 0  # its step, no reset
        np.testing.assert_array_equal(action[5], expected)
    assert b.edge.rows["made"] == 50 and b.edge.log.n == 50
    assert b.edge.rows["unsent"] == 48  # no cloud: the batches are counted, not silently gone


def test_a_repeated_reading_of_the_last_step_gets_the_same_action_and_no_row():
    b = Bench(cloud=False)
    for k in (0, 1, 2):
        b.sensor(k)
    [again] = b.sensor(2)  # the plant re-sends SENSOR 2 (its ACTION was lost)
    assert again == b.actions[2]
    assert b.sensor(1) == []  # a late copy of an older reading: nothing
    assert b.sensor(3)[0][0] == 3
    assert b.edge.rows["made"] == 4 and b.edge.batch.count == 4
    assert list(b.edge.batch.wire()["step"]) == [0, 1, 2, 3]


def test_a_held_action_reported_by_the_plant_amends_the_row_and_the_state():
    b = Bench(cloud=False)
    [a0] = b.sensor(0)
    b.sensor(1, applied=a0[5])
    chosen = b.edge.batch.wire()["action"][1].copy()  # step 1's row: in the residual's terms
    a1 = b.actions[1]
    # ACTION 1 missed its deadline: over step 1 the plant held ACTION 0's action
    b.sensor(2, applied=a0[5])
    assert a1[5] != a0[5]
    edge = b.edge
    assert edge.batch.amended == 1 and edge.node.counters.unapplied == 1
    amended = edge.batch.wire()["action"][1]
    assert not np.allclose(amended, chosen)
    np.testing.assert_allclose(amended, edge.node.amended_action, atol=1e-7)
    # the residual's terms: applied - base moved by exactly what the plant's action differs by
    np.testing.assert_allclose(amended - chosen, np.subtract(a0[5], a1[5]), atol=1e-6)
    newest_pair_action = edge.node.state[7 * 8 + 4 : 8 * 8]  # Eq. 76: the last pair's a^n
    np.testing.assert_allclose(newest_pair_action, a0[5], atol=1e-12)
    assert edge.report(b.now)["rows"]["amended"] == 1


def test_a_damage_event_is_reported_with_its_step_and_what_ran_before_it():
    b = Bench(cloud=False)
    for k in range(6):  # wing 1 at 200° at step 5
        b.sensor(k, phi=FAR if k == 5 else ZERO)
    assert b.edge.node.counters.damage == 1 and b.actions[5][4] == messages.ACTION_RESET
    [event] = b.edge.report(b.now)["damage_events"]
    assert event["step"] == 5 and event["version"] == 0 and not event["cloud_silent"]
    assert event["source"] == tr.SOURCE_ALONE and event["actor_steps_of_last_400"] == 0  # no actor


def test_until_the_plant_resets_the_edge_asks_again_and_counts_the_damage_once():
    b = Bench(cloud=False)
    # readings 0-4 of the first life; 5-7 damaged (the plant did not get the request in time);
    # 8 is the new life's first reading (life time 0.0)
    for k in range(5):
        b.sensor(k)
    for k in (5, 6, 7):
        b.sensor(k, phi=FAR)
    b.sensor(8, life_time=0.0)
    flags = [a[4] for a in b.actions]
    assert flags == [0] * 5 + [messages.ACTION_RESET] * 3 + [0]
    assert all(a[5] == ZERO for a in b.actions[6:8])  # the repeated requests carry no torque
    edge = b.edge
    assert edge.node.counters.damage == 1 and len(edge.log.damage_events) == 1
    assert edge.rows["made"] == 7  # readings 0-5 and 8: none for the two awaiting the reset
    assert edge.report(b.now)["lives"] == {"started": 2, "reset_asked_again": 2}


# -- sync ----------------------------------------------------------------------------------

def test_sync_holds_the_action_that_closes_a_batch_until_the_cloud_answers_it():
    b = Bench("sync")
    for k in range(4):
        assert len(b.sensor(k)) == 1  # rows 0-3 fill the first batch
    assert b.sensor(4) == []  # row 4 closes it: batch 0-3 goes out, ACTION 4 is held
    [batch] = b.batches()
    assert list(batch["step"]) == [0, 1, 2, 3]
    assert b.sensor(4) == [] and b.sensor(4) == []  # the plant re-sends: dropped while held
    b.from_cloud(MsgType.BATCH_ACK, messages.encode_batch_ack(2, 0))  # an older batch's: no
    assert len(b.actions) == 4
    b.from_cloud(MsgType.BATCH_ACK, messages.encode_batch_ack(3, 0))
    assert [a[0] for a in b.actions] == [0, 1, 2, 3, 4]
    assert b.edge.sync_counts == {"held": 1, "acks": 2, "hold_timeouts": 0,
                                  "readings_while_held": 2, "batch_resends": 0}
    assert b.edge.rows["made"] == 5  # the dropped readings made no row


def test_sync_without_an_answer_the_batch_is_sent_again_and_the_hold_times_out():
    b = Bench("sync", hold_resend_s=0.2, hold_timeout_s=0.5)
    for k in range(5):
        b.sensor(k)
    assert len(b.actions) == 4 and len(b.batches()) == 1
    for i in range(1, 60):  # the cloud is alive (heartbeats) but never answers
        b.advance(i * 0.01)
        b.from_cloud(MsgType.HEARTBEAT, messages.encode_cold({}))
    assert len(b.actions) == 5 and b.actions[-1][0] == 4  # released at 0.5 s
    assert b.edge.sync_counts["hold_timeouts"] == 1 and b.edge.sync_counts["batch_resends"] == 2
    again = b.batches()
    assert len(again) == 3 and all(np.array_equal(x, again[0]) for x in again)
    assert not b.edge.cloud_silent


def test_sync_a_silent_cloud_releases_the_hold_and_means_classical_only_until_heard():
    b = Bench("sync")  # the cloud watchdog is 1 s in sync
    b.weights(1)
    for k in range(4):
        b.sensor(k)
    assert b.edge.node.mode == "interleaved"
    b.sensor(4)
    assert len(b.actions) == 4  # held
    b.advance(1.0 + 1e-3)
    assert b.edge.cloud_silent and b.edge.cloud_silent_events == 1
    assert b.edge.node.mode == "classical-only" and b.actions[-1][0] == 4  # released
    assert b.edge.sync_counts["hold_timeouts"] == 0
    for k in range(5, 13):  # batches still go out; their ACTIONs are not held
        assert len(b.sensor(k)) == 1
    assert all(a[3] == tr.SOURCE_ALONE for a in b.actions[5:])  # the controller alone every step
    b.from_cloud(MsgType.HEARTBEAT, messages.encode_cold({}))
    assert not b.edge.cloud_silent and b.edge.node.mode == "interleaved"
    assert b.edge.cloud_events[-1]["silent"] is False


# -- lockstep watchdogs --------------------------------------------------------------------

def test_lockstep_a_silent_cloud_means_classical_only_and_back_when_heard():
    b = Bench("lockstep")  # the cloud watchdog is 40 ms by default
    b.weights(1)
    for k in range(4):
        b.now = k * DT
        b.sensor(k)
    assert b.edge.node.mode == "interleaved"
    heartbeats = sum(t == MsgType.HEARTBEAT for t, _ in b.to_cloud)
    b.advance(0.1)
    assert b.edge.cloud_silent and not b.edge.weights_stale
    assert b.edge.node.mode == "classical-only" and b.edge.cloud_silent_events == 1
    assert sum(t == MsgType.HEARTBEAT for t, _ in b.to_cloud) > heartbeats  # the edge still beats
    b.from_cloud(MsgType.HEARTBEAT, messages.encode_cold({}))
    assert b.edge.node.mode == "interleaved" and b.edge.cloud_silent_events == 1
    assert b.edge.status(b.now)["cloud_silent"] is False


def test_lockstep_stale_weights_mean_classical_only_until_fresh_ones_arrive():
    b = Bench("lockstep", weights_max_age_s=1.0)
    b.weights(1)
    k = 0
    while b.now < 1.2:  # the cloud heartbeats every 10 ms but publishes nothing new
        b.sensor(k)
        k += 1
        b.advance(b.now + 0.01)
        b.from_cloud(MsgType.HEARTBEAT, messages.encode_cold({}))
        if b.now < 0.9:
            assert b.edge.node.mode == "interleaved"
    edge = b.edge
    assert edge.node.mode == "classical-only" and edge.weights_stale and not edge.cloud_silent
    assert edge.stale_weights_events == 1 and edge.cloud_events[-1]["weights_age_s"] > 1.0
    b.weights(2)
    for _ in range(3):
        b.sensor(k)
        k += 1
        b.advance(b.now + 0.01)
    assert edge.node.mode == "interleaved" and not edge.weights_stale and edge.node.version == 2
    assert edge.status(b.now)["stale_weights_events"] == 1


def test_lockstep_age_zero_turns_the_stale_weights_check_off():
    b = Bench("lockstep", weights_max_age_s=0.0)
    b.weights(1)
    b.sensor(0)
    b.sensor(1)
    for i in range(1, 101):  # an install 100 s old is fine with the check off
        b.advance(i * 1.0)
        b.from_cloud(MsgType.HEARTBEAT, messages.encode_cold({}))
    assert not b.edge.weights_stale and b.edge.stale_weights_events == 0
    assert not b.edge.cloud_silent


def test_a_silent_plant_ends_a_lockstep_run_with_a_failure_and_a_bye():
    b = Bench("lockstep", peer_timeout_s=0.5)
    for k in range(6):
        b.now = k * DT
        b.sensor(k)
        b.from_cloud(MsgType.HEARTBEAT, messages.encode_cold({}))
    for _ in range(99):  # the cloud keeps beating; the plant says nothing
        b.advance(b.now + 0.01)
        if b.edge.finished:
            break
        b.from_cloud(MsgType.HEARTBEAT, messages.encode_cold({}))
    edge = b.edge
    assert edge.finished and "plant has been silent" in edge.failure
    assert b.now == pytest.approx(5 * DT + 0.5, abs=0.011)
    assert b.plant.links["edge"].said_bye and b.cloud.links["edge"].said_bye
    [batch] = b.batches()[-1:]
    assert list(batch["step"]) == [4, 5]  # the rows still batched went out first
    assert edge.get_timer() is None and edge.report(b.now)["failure"] == edge.failure


def test_a_realtime_edge_waits_for_a_silent_plant():
    b = Bench("realtime", peer_timeout_s=0.5)
    b.sensor(0)
    b.advance(5.0)
    assert not b.edge.finished and b.edge.failure is None


def test_a_restarted_plant_starts_a_new_run_at_the_edge():
    """A plant that dies mid-run and is started anew (a new session on its link, steps from 0
    again) is answered from its first reading: a new life, not stale readings of the old run."""
    from crl2rt.config import load_config
    from crl2rt.drivers.inprocess import ADDRESS, PLANT, Stack
    from crl2rt.roles.links import Links
    from crl2rt.roles.plant import PlantCore

    cfg = load_config(condition="load1-60hz")
    stack = Stack(cfg, 400, pacing="lockstep", classical_only=True)
    stack.run_until(lambda: stack.plant.k >= 200)  # then it dies: no BYE
    stack.net.queue.clear()
    fresh = PlantCore(cfg, Links("plant", cfg.hash(), {"edge": ADDRESS["edge"]}, pacing="lockstep"),
                      "lockstep", 300)
    stack.net.cores[PLANT] = stack.plant = fresh
    stack.run_until(lambda: fresh.finished)
    edge = stack.edge
    assert fresh.k == 300 and fresh.failure is None
    assert edge.plant_restarts == 1 and edge.node.counters.steps == 200 + 300
    assert edge.node.counters.stale_steps == 0


def test_every_timed_reading_is_counted_once_also_those_that_take_no_step():
    import time

    b = Bench(cloud=False, clock_ns=time.perf_counter_ns)
    edge = b.edge
    for k in range(9):  # 5-7 damaged; 6 and 7 only ask for the reset again (no node step)
        b.sensor(k, phi=FAR if k in (5, 6, 7) else ZERO, life_time=0.0 if k == 8 else None)
        edge.record_path(0, 1000, 2000 + k)  # as the driver does, after each reading
    s = edge.node.telemetry.summary()
    assert s["total"]["count"] == s["send"]["count"] == 9
    assert s["cpg"]["count"] == 7 and s["sensor_unpack"]["count"] == 7
