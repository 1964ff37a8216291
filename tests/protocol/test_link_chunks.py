"""Link state and weight chunks through an in-memory link: no ports, no sleeps."""

from __future__ import annotations

import random

import pytest

from crl2rt.control.actor import encode_blob, xavier_weights
from crl2rt.errors import HandshakeError
from crl2rt.protocol import chunks, handshake, messages, wire
from crl2rt.protocol.link import Receiver, Sender


def test_duplicates_reordering_and_loss_are_counted_by_reason():
    tx, rx = Sender(), Receiver()
    frames = [tx.frame(wire.MsgType.SENSOR, messages.encode_sensor(k, 0.0, (0,) * 4), float(k))
              for k in range(6)]
    order = [frames[0], frames[1], frames[1], frames[3], frames[2], frames[5], b"junk"]
    accepted = [rx.accept(f) is not None for f in order]
    assert accepted == [True, True, False, True, False, True, False]
    c = rx.counters()
    assert c["rejected_by_reason"] == {"duplicate": 1, "reordered": 1, "truncated": 1}
    assert c["lost"] == 1  # seq 3 arrived late (reordered); seq 5 never came
    assert c["received"] + c["rejected"] == len(order)
    genuine = c["received"] + c["rejected_by_reason"]["reordered"]  # distinct seqs seen
    assert genuine + c["lost"] == 6  # the highest sequence number seen


def test_streams_are_numbered_per_message_type():
    tx, rx = Sender(), Receiver()
    for k in range(3):
        assert rx.accept(tx.frame(wire.MsgType.SENSOR, messages.encode_sensor(k, 0, (0,) * 4), 0.0))
        assert rx.accept(tx.frame(wire.MsgType.HEARTBEAT, messages.encode_cold({}), 0.0))
    assert rx.lost == 0


def test_stale_datagrams_are_rejected_against_a_manual_clock():
    tx, rx = Sender(), Receiver(max_age=0.5)
    late = tx.frame(wire.MsgType.HEARTBEAT, messages.encode_cold({}), now=1.0)
    fresh = tx.frame(wire.MsgType.HEARTBEAT, messages.encode_cold({}), now=2.0)
    newer = tx.frame(wire.MsgType.HEARTBEAT, messages.encode_cold({}), now=2.1)
    assert rx.accept(fresh) and rx.accept(newer)
    assert rx.accept(late) is None and rx.rejected["reordered"] == 1
    tx2, rx2 = Sender(), Receiver(max_age=0.5)
    rx2.accept(tx2.frame(wire.MsgType.HEARTBEAT, messages.encode_cold({}), now=5.0))
    assert rx2.accept(tx2.frame(wire.MsgType.HEARTBEAT, messages.encode_cold({}), now=4.0)) is None
    assert rx2.rejected["stale"] == 1


def test_hmac_link_rejects_forged_datagrams():
    tx, rx = Sender(key=b"k1"), Receiver(key=b"k1")
    assert rx.accept(tx.frame(wire.MsgType.HEARTBEAT, messages.encode_cold({}), 0.0))
    forged = Sender(key=b"k2").frame(wire.MsgType.HEARTBEAT, messages.encode_cold({}), 0.0)
    assert rx.accept(forged) is None and rx.rejected["auth"] == 1


def _blob(seed=0):
    return encode_blob(*xavier_weights(((80, 64, "tanh"), (64, 64, "tanh"), (64, 4, "tanh")), seed))


def test_weights_survive_loss_and_reordering_with_resends():
    blob = _blob()
    parts = chunks.split(blob, 3, 1024)
    assert len(parts) == -(-len(blob) // 1024) and all(len(p) <= 1024 + 44 for p in parts)
    rng = random.Random(0)
    re = chunks.Reassembler()
    delivered = None
    for _ in range(10):  # the cloud re-sends the newest version until the edge reports it
        batch = [p for p in parts if rng.random() > 0.3]
        rng.shuffle(batch)
        for p in batch:
            out = re.add(p)
            if out is not None:
                delivered = out
        if delivered:
            break
    assert delivered == (3, blob)
    before = re.rejected["old_version"]
    assert re.add(parts[0]) is None and re.rejected["old_version"] == before + 1  # never twice


def test_newer_version_supersedes_a_half_received_one():
    re = chunks.Reassembler()
    old, new = chunks.split(_blob(1), 1, 1024), chunks.split(_blob(2), 2, 1024)
    re.add(old[0])
    for p in new:
        out = re.add(p)
    assert out == (2, _blob(2)) and re.superseded == 1
    assert re.add(old[1]) is None  # the older version can no longer complete


def test_corrupted_blob_fails_its_digest():
    blob = _blob()
    parts = chunks.split(blob, 5, 1024)
    # the last chunk's data altered in transit (its header, with the digest, intact)
    head, data = parts[-1][: messages.CHUNK.size], bytearray(parts[-1][messages.CHUNK.size :])
    data[0] ^= 0xFF
    last = head + bytes(data)
    re = chunks.Reassembler()
    for p in [*parts[:-1], last]:
        out = re.add(p)
    assert out is None and re.rejected["digest"] == 1


def test_handshake_names_what_differs():
    mine = handshake.hello("edge", "aaaa")
    handshake.check(mine, "edge", "aaaa")
    with pytest.raises(HandshakeError, match="config"):
        handshake.check(mine, "edge", "bbbb")
    with pytest.raises(HandshakeError, match="role"):
        handshake.check(mine, "cloud", "aaaa")
    with pytest.raises(HandshakeError, match="version"):
        handshake.check({**mine, "protocol": 99}, "edge", "aaaa")
