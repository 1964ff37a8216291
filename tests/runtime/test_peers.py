"""Two roles' network sides through an in-memory network with a manual clock: handshake,
config mismatch on both sides, weights through a lossy reordering link, sequence rejection."""

from __future__ import annotations

import pytest

from crl2rt.control.actor import encode_blob, xavier_weights
from crl2rt.errors import HandshakeError
from crl2rt.protocol import chunks, messages
from crl2rt.protocol.faults import FaultSpec
from crl2rt.protocol.wire import MsgType
from crl2rt.runtime.peers import Peers

from .memlink import MemoryNetwork

EDGE, CLOUD = ("10.0.0.2", 9101), ("10.0.0.3", 9102)


def _pair(cloud_hash="h1", edge_faults=None):
    net = MemoryNetwork()
    edge = Peers("edge", "h1", EDGE, {"cloud": CLOUD}, endpoint=net.endpoint(EDGE),
                 faults=edge_faults, fault_seed=5)
    cloud = Peers("cloud", cloud_hash, CLOUD, {"edge": EDGE}, endpoint=net.endpoint(CLOUD))
    return edge, cloud


def _drain(peers, now):
    return list(peers.poll(now))


def test_handshake_completes_without_ports_or_sleeps():
    edge, cloud = _pair()
    edge.say_hello(0.0)
    _drain(cloud, 0.001)  # HELLO in, HELLO_ACK out
    _drain(edge, 0.002)
    assert edge.ready("cloud") and cloud.ready("edge")


def test_config_mismatch_fails_on_both_sides():
    edge, cloud = _pair(cloud_hash="h2")
    edge.say_hello(0.0)
    with pytest.raises(HandshakeError, match="config"):
        _drain(cloud, 0.001)  # the cloud answers first, then refuses
    with pytest.raises(HandshakeError, match="config"):
        _drain(edge, 0.002)


def test_weights_cross_a_lossy_reordering_link():
    edge, cloud = _pair(edge_faults=FaultSpec(loss=0.3, reorder=0.3, reorder_ms=2.0))
    t = 0.0
    while not edge.ready("cloud"):  # the HELLO exchange itself crosses the lossy link
        edge.say_hello(t, force=True)
        _drain(cloud, t)
        t += 0.003
        _drain(edge, t)
    blob = encode_blob(*xavier_weights(((80, 64, "tanh"), (64, 64, "tanh"), (64, 4, "tanh")), 0))
    parts = chunks.split(blob, 7, 1024)
    re = chunks.Reassembler()
    got = None
    for _ in range(20):  # the cloud's re-send loop, driven by a manual clock
        for p in parts:
            cloud.send("edge", MsgType.WEIGHTS_CHUNK, p, t)
        for _ in range(5):
            t += 0.001
            for _link, header, payload in edge.poll(t):
                if header.msg_type == MsgType.WEIGHTS_CHUNK:
                    got = re.add(payload) or got
        if got:
            break
    assert got == (7, blob)
    link = edge.counters()["links"]["cloud"]
    assert link["injected"]["dropped"] > 0 and link["injected"]["held_back"] > 0


def test_replayed_datagrams_are_rejected():
    edge, cloud = _pair()
    edge.say_hello(0.0)
    _drain(cloud, 0.0)
    _drain(edge, 0.0)
    frame = cloud.links["edge"].tx.frame(MsgType.HEARTBEAT, messages.encode_cold({}), 1.0)
    for _ in range(3):
        edge.endpoint.net.queues[EDGE].append((frame, CLOUD))
    _drain(edge, 1.0)
    assert edge.links["cloud"].rx.rejected["duplicate"] == 2


KEY = b"k" * 32


def _keyed_pair(net):
    edge = Peers("edge", "h1", EDGE, {"cloud": CLOUD}, KEY, endpoint=net.endpoint(EDGE))
    cloud = Peers("cloud", "h1", CLOUD, {"edge": EDGE}, KEY, endpoint=net.endpoint(CLOUD))
    return edge, cloud


def test_a_restarted_peer_starts_a_new_session_and_is_heard():
    net = MemoryNetwork()
    edge, cloud = _keyed_pair(net)
    cloud.say_hello(0.0)
    _drain(edge, 0.0)
    for i in range(5):
        cloud.send("edge", MsgType.HEARTBEAT, messages.encode_cold({}), 0.1 + i)
    _drain(edge, 6.0)
    restarted = Peers("cloud", "h1", CLOUD, {"edge": EDGE}, KEY, endpoint=net.endpoint(CLOUD))
    restarted.say_hello(7.0)  # numbered from 1 again, with a new session nonce
    restarted.send("edge", MsgType.HEARTBEAT, messages.encode_cold({}), 7.1)
    got = [h.msg_type for _l, h, _p in edge.poll(7.2)]
    rx = edge.links["cloud"].rx
    assert rx.sessions == 1 and got == [MsgType.HEARTBEAT] and not rx.rejected


def test_a_replayed_first_hello_cannot_reopen_the_window_to_replays():
    net = MemoryNetwork()
    edge, cloud = _keyed_pair(net)
    cloud.say_hello(0.0)
    recorded = list(net.queues[EDGE])  # an attacker records the HELLO ...
    _drain(edge, 0.0)
    cloud.send("edge", MsgType.HEARTBEAT, messages.encode_cold({}), 0.5)
    recorded += list(net.queues[EDGE])  # ... and a heartbeat
    _drain(edge, 0.5)
    for i in range(3):
        cloud.send("edge", MsgType.HEARTBEAT, messages.encode_cold({}), 1.0 + i)
    _drain(edge, 4.0)
    net.queues[EDGE].extend(recorded)  # then replays both
    assert _drain(edge, 5.0) == []
    rx = edge.links["cloud"].rx
    assert rx.sessions == 0
    assert rx.rejected == {"replayed_hello": 1, "duplicate": 1}
