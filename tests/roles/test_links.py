"""Two roles' links exchanging datagrams by hand (take_datagrams into receive) on a manual
clock: handshake, config and pacing mismatch on both sides, weights through a lossy
reordering link, sequence and replay rejection, an unknown sender counted."""

from __future__ import annotations

import pytest

from crl2rt.control.actor import encode_blob, xavier_weights
from crl2rt.errors import HandshakeError
from crl2rt.protocol import chunks, messages
from crl2rt.protocol.faults import FaultSpec
from crl2rt.protocol.wire import MsgType
from crl2rt.roles.links import Links

PLANT, EDGE, CLOUD = ("10.0.0.1", 9100), ("10.0.0.2", 9101), ("10.0.0.3", 9102)
KEY = b"k" * 32


def _pair(cloud_hash="h1", edge_faults=None, key=None):
    edge = Links("edge", "h1", {"cloud": CLOUD}, key, edge_faults, fault_seed=5)
    cloud = Links("cloud", cloud_hash, {"edge": EDGE}, key)
    return edge, cloud


def _plant_edge(plant_pacing="lockstep", edge_pacing="lockstep"):
    plant = Links("plant", "h1", {"edge": EDGE}, pacing=plant_pacing)
    edge = Links("edge", "h1", {"plant": PLANT}, pacing=edge_pacing)
    return plant, edge


def _move(src: Links, dst: Links, src_address, now: float) -> list:
    """Every datagram ``src`` queued into ``dst`` (and those its injector lets out by ``now``):
    the messages ``dst`` yields to its role."""
    got = []
    for data, _to in src.take_datagrams():
        got += list(dst.receive(data, src_address, now))
    got += list(dst.due(now))
    return got


def test_handshake_completes_without_ports_or_sleeps():
    edge, cloud = _pair()
    edge.say_hello(0.0)
    assert _move(edge, cloud, EDGE, 0.001) == []  # HELLO in, HELLO_ACK out: nothing for the role
    assert _move(cloud, edge, CLOUD, 0.002) == []
    assert edge.ready("cloud") and cloud.ready("edge") and edge.hello_timer() is None


def test_config_mismatch_fails_on_both_sides():
    edge, cloud = _pair(cloud_hash="h2")
    edge.say_hello(0.0)
    with pytest.raises(HandshakeError, match="config"):
        _move(edge, cloud, EDGE, 0.001)  # the cloud answers first, then refuses
    with pytest.raises(HandshakeError, match="config"):
        _move(cloud, edge, CLOUD, 0.002)
    assert not edge.ready("cloud") and not cloud.ready("edge")


def test_pacing_mismatch_fails_on_both_sides():
    plant, edge = _plant_edge("realtime", "lockstep")
    plant.say_hello(0.0)
    with pytest.raises(HandshakeError, match="--pacing"):
        _move(plant, edge, PLANT, 0.001)
    with pytest.raises(HandshakeError, match="paces 'lockstep'"):
        _move(edge, plant, EDGE, 0.002)
    assert not plant.ready("edge") and not edge.ready("plant")


def test_the_same_pacing_agrees_and_the_cloud_has_none_to_compare():
    plant, edge = _plant_edge("sync", "sync")
    plant.say_hello(0.0)
    _move(plant, edge, PLANT, 0.0)
    _move(edge, plant, EDGE, 0.0)
    assert plant.ready("edge") and edge.ready("plant")
    edge_side = Links("edge", "h1", {"cloud": CLOUD}, pacing="sync")
    cloud = Links("cloud", "h1", {"edge": EDGE})
    edge_side.say_hello(0.0)
    _move(edge_side, cloud, EDGE, 0.0)
    _move(cloud, edge_side, CLOUD, 0.0)
    assert edge_side.ready("cloud") and cloud.ready("edge")


def test_weights_cross_a_lossy_reordering_link():
    edge, cloud = _pair(edge_faults=FaultSpec(loss=0.3, reorder=0.3, reorder_ms=2.0))
    t = 0.0
    while not edge.ready("cloud"):  # the HELLO exchange itself crosses the lossy link
        edge.say_hello(t, force=True)
        _move(edge, cloud, EDGE, t)
        t += 0.003
        _move(cloud, edge, CLOUD, t)
    blob = encode_blob(*xavier_weights(((80, 64, "tanh"), (64, 64, "tanh"), (64, 4, "tanh")), 0))
    parts = chunks.split(blob, 7, 1024)
    re = chunks.Reassembler()
    got = None
    for _ in range(20):  # the cloud's re-send loop, driven by a manual clock
        for p in parts:
            cloud.send("edge", MsgType.WEIGHTS_CHUNK, p, t)
        for i in range(5):
            t += 0.001
            moved = _move(cloud, edge, CLOUD, t) if i == 0 else list(edge.due(t))
            for _link, header, payload in moved:
                if header.msg_type == MsgType.WEIGHTS_CHUNK:
                    got = re.add(payload) or got
        if got:
            break
    assert got == (7, blob)
    link = edge.counters()["links"]["cloud"]
    assert link["injected"]["dropped"] > 0 and link["injected"]["held_back"] > 0
    assert link["late_accepted"] > 0  # chunks held back behind later ones are still used


def test_replayed_and_reordered_datagrams_are_rejected():
    edge, cloud = _pair()
    edge.say_hello(0.0)
    _move(edge, cloud, EDGE, 0.0)
    _move(cloud, edge, CLOUD, 0.0)
    frame = cloud.links["edge"].tx.frame(MsgType.HEARTBEAT, messages.encode_cold({}), 1.0)
    got = [m for _ in range(3) for m in edge.receive(frame, CLOUD, 1.0)]
    assert len(got) == 1 and edge.links["cloud"].rx.rejected["duplicate"] == 2
    older = cloud.links["edge"].tx.frame(MsgType.HEARTBEAT, messages.encode_cold({}), 1.1)
    newer = cloud.links["edge"].tx.frame(MsgType.HEARTBEAT, messages.encode_cold({}), 1.2)
    assert len(list(edge.receive(newer, CLOUD, 1.2))) == 1
    assert edge.links["cloud"].rx.lost == 1  # a gap, until the older one arrives ...
    assert list(edge.receive(older, CLOUD, 1.3)) == []  # ... too late for a HEARTBEAT
    rx = edge.links["cloud"].rx
    assert rx.lost == 0 and rx.rejected["reordered"] == 1


def test_a_datagram_from_an_unknown_address_is_counted_and_dropped():
    edge, cloud = _pair()
    edge.say_hello(0.0)
    [(data, _to)] = edge.take_datagrams()
    assert list(cloud.receive(data, ("10.9.9.9", 4000), 0.0)) == []
    assert cloud.counters()["unknown_peer"] == 1 and not cloud.ready("edge")
    assert cloud.links["edge"].rx.received == 0 and cloud.take_datagrams() == []


def test_bye_is_sent_in_copies_and_the_first_one_in_is_acted_on():
    edge, cloud = _pair()
    edge.say_hello(0.0)
    _move(edge, cloud, EDGE, 0.0)
    _move(cloud, edge, CLOUD, 0.0)
    cloud.bye(1.0, "stop")
    copies = cloud.take_datagrams()
    assert len(copies) == 3
    assert list(edge.receive(copies[0][0], CLOUD, 1.0)) == [] and edge.links["cloud"].said_bye
    for data, _to in copies[1:]:
        list(edge.receive(data, CLOUD, 1.0))
    assert edge.links["cloud"].rx.received == 4  # the HELLO_ACK and three BYEs, none rejected


def _keyed_pair():
    edge = Links("edge", "h1", {"cloud": CLOUD}, KEY)
    cloud = Links("cloud", "h1", {"edge": EDGE}, KEY)
    return edge, cloud


def _beats(cloud: Links, edge: Links, times) -> None:
    for t in times:
        cloud.send("edge", MsgType.HEARTBEAT, messages.encode_cold({}), t)
    _move(cloud, edge, CLOUD, times[-1])


def test_a_restarted_peer_starts_a_new_session_and_is_heard():
    edge, cloud = _keyed_pair()
    cloud.say_hello(0.0)
    _move(cloud, edge, CLOUD, 0.0)
    _beats(cloud, edge, [0.1 + i for i in range(5)])
    restarted = Links("cloud", "h1", {"edge": EDGE}, KEY)
    restarted.say_hello(7.0)  # numbered from 1 again, with a new session nonce
    restarted.send("edge", MsgType.HEARTBEAT, messages.encode_cold({}), 7.1)
    got = [h.msg_type for _l, h, _p in _move(restarted, edge, CLOUD, 7.2)]
    rx = edge.links["cloud"].rx
    assert rx.sessions == 1 and got == [MsgType.HEARTBEAT] and not rx.rejected


def test_a_replayed_first_hello_cannot_reopen_the_window_to_replays():
    edge, cloud = _keyed_pair()
    cloud.say_hello(0.0)
    recorded = cloud.take_datagrams()  # an attacker records the HELLO ...
    for data, _to in recorded:
        list(edge.receive(data, CLOUD, 0.0))
    cloud.send("edge", MsgType.HEARTBEAT, messages.encode_cold({}), 0.5)
    beat = cloud.take_datagrams()  # ... and a heartbeat
    recorded += beat
    for data, _to in beat:
        list(edge.receive(data, CLOUD, 0.5))
    _beats(cloud, edge, [1.0, 2.0, 3.0])
    replayed = [m for data, _to in recorded for m in edge.receive(data, CLOUD, 5.0)]
    assert replayed == []
    rx = edge.links["cloud"].rx
    assert rx.sessions == 0
    assert rx.rejected == {"replayed_hello": 1, "duplicate": 1}
