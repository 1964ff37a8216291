"""Every number a peer sends is range-checked where it is decoded, at the boundaries of its field.

Boundaries: 0, 1, 2^31 - 1, 2^31, 2^32 - 1 and, for 64-bit fields, 2^53 - 1, 2^53, 2^63 and
2^64 - 1. A value out of range is a ``ProtocolError("decode", ...)`` naming it, never a crash.
"""

from __future__ import annotations

import math
import struct
import zlib

import numpy as np
import pytest

from crl2rt.errors import ProtocolError
from crl2rt.protocol import chunks, handshake, messages, wire
from crl2rt.protocol.link import Receiver, Sender

U32 = (0, 1, 2**31 - 1, 2**31, 2**32 - 1)
U64 = (*U32, 2**53 - 1, 2**53, 2**63, 2**64 - 1)
STEP_OK = {0, 1, 2**31 - 1, 2**31, 2**32 - 1, 2**53 - 1}  # up to MAX_STEP
VERSION_OK = {0, 1, 2**31 - 1}  # up to MAX_VERSION (0 = none)
QUAD = (0.0, 0.0, 0.0, 0.0)


def _decodes(fn, payload) -> bool:
    try:
        fn(payload)
    except ProtocolError as exc:
        assert exc.reason == "decode"
        return False
    return True


@pytest.mark.parametrize("step", U64)
def test_sensor_steps_up_to_2_53_minus_1_decode(step):
    payload = messages.encode_sensor(step, 0.0, QUAD)
    assert _decodes(messages.decode_sensor, payload) == (step in STEP_OK)


@pytest.mark.parametrize(("life", "ok"), [
    (0.0, True), (1.0, True), (messages.MAX_LIFE_TIME_S, True), (2.0**31 - 1, False),
    (2.0**31, False), (2.0**32 - 1, False), (2.0**64 - 1, False), (-1e-9, False),
    (math.nan, False), (math.inf, False), (-math.inf, False)])
def test_sensor_life_time_is_finite_and_within_zero_to_max(life, ok):
    assert _decodes(messages.decode_sensor, messages.encode_sensor(5, life, QUAD)) == ok


@pytest.mark.parametrize("step", U64)
def test_action_steps_are_range_checked(step):
    payload = messages.encode_action(step, 1, 2, 1, QUAD)
    assert _decodes(messages.decode_action, payload) == (step in STEP_OK)


@pytest.mark.parametrize("version", U32)
def test_action_versions_fit_an_int32(version):
    payload = messages.encode_action(7, version, 2, 1, QUAD)
    assert _decodes(messages.decode_action, payload) == (version in VERSION_OK)


@pytest.mark.parametrize("version", U32)
def test_transition_row_versions_fit_an_int32(version):
    rows = np.zeros(2, dtype=messages.row_dtype(2))
    rows["version"][1] = version
    ok = _decodes(lambda p: messages.decode_transitions(p, 2), messages.encode_transitions(rows))
    assert ok == (version in VERSION_OK)


@pytest.mark.parametrize("step", U64)
def test_transition_row_steps_are_range_checked(step):
    rows = np.zeros(1, dtype=messages.row_dtype(2))
    rows["step"] = step
    ok = _decodes(lambda p: messages.decode_transitions(p, 2), messages.encode_transitions(rows))
    assert ok == (step in STEP_OK)


def test_transition_costs_are_not_negative_and_an_empty_batch_decodes():
    rows = np.zeros(1, dtype=messages.row_dtype(2))
    rows["cost"] = -0.5
    assert not _decodes(lambda p: messages.decode_transitions(p, 2), messages.encode_transitions(rows))
    empty = messages.encode_transitions(np.zeros(0, dtype=messages.row_dtype(2)))
    assert len(messages.decode_transitions(empty, 2)) == 0


def _chunk(version=1, index=0, count=1, blob_len=4, data=b"abcd") -> bytes:
    return messages.CHUNK.pack(version, index, count, blob_len, b"\0" * 32) + data


@pytest.mark.parametrize("version", U32)
def test_chunk_versions_are_1_to_2_31_minus_1(version):
    assert _decodes(messages.decode_chunk, _chunk(version=version)) == (version in {1, 2**31 - 1})


@pytest.mark.parametrize(("index", "count", "ok"), [
    (0, 0, False), (0, 1, True), (1, 1, False), (65534, 65535, True), (65535, 65535, False)])
def test_chunk_index_is_below_its_count(index, count, ok):
    blob_len = max(count, 4)
    assert _decodes(messages.decode_chunk, _chunk(index=index, count=count, blob_len=blob_len)) == ok


@pytest.mark.parametrize("blob_len", (*U32, messages.MAX_CHUNK_DATA, messages.MAX_CHUNK_DATA + 1))
def test_chunk_blob_length_fits_its_count_of_datagrams(blob_len):
    # one chunk of 4 bytes: the blob is 4..MAX_CHUNK_DATA bytes long
    ok = 4 <= blob_len <= messages.MAX_CHUNK_DATA
    assert _decodes(messages.decode_chunk, _chunk(blob_len=blob_len)) == ok


def test_a_chunk_longer_than_its_blob_is_refused():
    assert not _decodes(messages.decode_chunk, _chunk(blob_len=3, data=b"abcd"))


def test_the_reassembler_never_holds_more_than_the_declared_blob():
    re = chunks.Reassembler()
    digest = b"\0" * 32
    head = messages.CHUNK.pack(1, 0, 3, 1500, digest)
    assert re.add(head + b"x" * 1000) is None
    for index in (1, 2):  # 1000 more would pass the 1500 declared
        assert re.add(messages.CHUNK.pack(1, index, 3, 1500, digest) + b"x" * 1000) is None
    assert re.rejected["too_large"] == 2
    assert re.add(head + b"x" * 400) is None and re.rejected["too_large"] == 2  # a re-send replaces


@pytest.mark.parametrize("version", (*U32, 2**64 - 1, -1))
def test_heartbeat_versions_are_0_to_2_31_minus_1(version):
    fields = messages.decode_cold(messages.encode_cold({"weights_version": version}))
    assert _decodes(messages.heartbeat_version, fields) == (version in VERSION_OK)


def test_heartbeat_versions_must_be_integers_and_default_to_none():
    for bad in (True, 1.0, "3", None, [1]):
        assert not _decodes(messages.heartbeat_version, {"weights_version": bad})
    assert messages.heartbeat_version({}) == 0


def test_a_bye_reason_is_a_string():
    assert messages.bye_reason({"reason": "stop"}) == "stop"
    for bad in ({}, {"reason": 3}, {"reason": None}):
        assert not _decodes(messages.bye_reason, bad)


@pytest.mark.parametrize("session", (*U64, -1))
def test_session_nonces_are_63_bit(session):
    fields = messages.decode_cold(messages.encode_cold({"session": session}))
    ok = 0 <= session <= 2**63 - 1
    assert (handshake.session_of(fields) == session) if ok else handshake.session_of(fields) is None
    assert handshake.session_of({"session": True}) is None


@pytest.mark.parametrize("seq", U64)
def test_sequence_numbers_are_1_to_2_63_minus_1(seq):
    data = wire.encode(wire.MsgType.HEARTBEAT, seq, 0.0, messages.encode_cold({}))
    ok = 1 <= seq <= wire.MAX_SEQ
    assert _decodes(wire.decode, data) == ok
    rx = Receiver()
    assert (rx.accept(data) is not None) == ok
    assert rx.received + rx.rejected["decode"] == 1


@pytest.mark.parametrize("send_time", (math.nan, math.inf, -math.inf))
def test_send_times_are_finite(send_time):
    data = wire.encode(wire.MsgType.HEARTBEAT, 1, send_time, messages.encode_cold({}))
    assert not _decodes(wire.decode, data)


def test_undefined_header_flags_are_refused():
    data = bytearray(wire.encode(wire.MsgType.HEARTBEAT, 1, 0.0, b""))
    data[6] = 2  # flags bit 1, with the CRC recomputed so that only the flag is wrong
    data[28:32] = b"\0\0\0\0"
    struct.pack_into("<I", data, 28, zlib.crc32(bytes(data)))
    with pytest.raises(ProtocolError, match="flags") as exc:
        wire.decode(bytes(data))
    assert exc.value.reason == "decode"


def test_the_link_accepts_the_highest_sequence_number_and_stays_consistent():
    tx, rx = Sender(), Receiver()
    tx.seq[wire.MsgType.SENSOR] = wire.MAX_SEQ - 1
    assert rx.accept(tx.frame(wire.MsgType.SENSOR, messages.encode_sensor(0, 0.0, QUAD), 0.0))
    assert rx.lost == wire.MAX_SEQ - 1  # counted, not an overflow
    with pytest.raises(ProtocolError):  # the sender itself cannot go past it
        wire.decode(tx.frame(wire.MsgType.SENSOR, messages.encode_sensor(0, 0.0, QUAD), 0.0))
