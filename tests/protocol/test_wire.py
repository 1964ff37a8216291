"""Framing and messages: test vectors byte for byte, round trips, every rejection reason."""

from __future__ import annotations

import contextlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from crl2rt.errors import ProtocolError
from crl2rt.protocol import chunks, messages, wire
from crl2rt.protocol import rows as tr

from .vectors import VECTORS

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


def _vec(name: str) -> bytes:
    return bytes.fromhex("".join(VECTORS[name]))


def test_vectors_encode_byte_for_byte():
    assert wire.encode(wire.MsgType.SENSOR, 7, 1.5,
                       messages.encode_sensor(42, 0.021, (0.1, -0.2, 0.3, -0.4),
                                              (0.5, 0.0, -0.25, 1.0))) == _vec("sensor")
    action = messages.encode_action(42, 3, 2, 1, (0.5, -0.5, 1.0, -1.0))
    assert wire.encode(wire.MsgType.ACTION, 8, 1.5005, action) == _vec("action")
    assert wire.encode(wire.MsgType.ACTION, 8, 1.5005, action, key=b"secret") == _vec("action_hmac")
    rows = np.zeros(1, dtype=messages.row_dtype(2))
    rows[0]["step"], rows[0]["version"], rows[0]["source"], rows[0]["cost"] = 5, 1, 1, 0.25
    rows[0]["state"], rows[0]["action"] = [0.5, -0.5], [0.25, 0, 0, -0.25]
    assert wire.encode(wire.MsgType.TRANSITIONS, 1, 2.0,
                       messages.encode_transitions(rows)) == _vec("transitions_dim2")
    assert wire.encode(wire.MsgType.WEIGHTS_CHUNK, 1, 3.0,
                       chunks.split(b"CRLW-demo-blob", 4, 8)[1]) == _vec("weights_chunk")
    assert wire.encode(wire.MsgType.BATCH_ACK, 9, 2.5,
                       messages.encode_batch_ack(5, 4)) == _vec("batch_ack")
    hello = {"protocol": wire.VERSION, "role": "edge", "config_hash": "0123456789abcdef", "name": "e",
             "session": 1234567890123, "pacing": "sync"}
    assert wire.encode(wire.MsgType.HELLO, 1, 0.0, messages.encode_cold(hello)) == _vec("hello")


def test_vectors_decode_to_their_fields():
    header, payload = wire.decode(_vec("sensor"))
    assert (header.msg_type, header.seq, header.send_time) == (wire.MsgType.SENSOR, 7, 1.5)
    assert messages.decode_sensor(payload) == (42, 0.021, (0.1, -0.2, 0.3, -0.4),
                                               (0.5, 0.0, -0.25, 1.0))
    _, payload = wire.decode(_vec("action_hmac"), key=b"secret")
    assert messages.decode_action(payload) == (42, 3, 2, 1, 0, (0.5, -0.5, 1.0, -1.0))


quad = st.tuples(finite, finite, finite, finite)


@given(st.integers(0, messages.MAX_STEP), st.floats(0.0, messages.MAX_LIFE_TIME_S), quad, quad,
       st.integers(1, wire.MAX_SEQ), finite)
def test_sensor_round_trip(step, t, phi, applied, seq, send_time):
    data = wire.encode(wire.MsgType.SENSOR, seq, send_time,
                       messages.encode_sensor(step, t, phi, applied))
    header, payload = wire.decode(data)
    assert header.seq == seq and (header.send_time == send_time)
    assert messages.decode_sensor(payload) == (step, t, phi, applied)


unit = st.floats(-1.0, 1.0)


@given(st.integers(0, messages.MAX_STEP), st.integers(0, messages.MAX_VERSION), st.integers(0, 2),
       st.integers(0, 2),
       st.integers(0, 1), st.tuples(unit, unit, unit, unit), st.binary(min_size=1, max_size=32))
def test_action_round_trip_with_hmac(step, version, mode, source, flags, action, key):
    data = wire.encode(wire.MsgType.ACTION, 1, 0.0,
                       messages.encode_action(step, version, mode, source, action, flags), key)
    assert messages.decode_action(wire.decode(data, key)[1]) == (
        step, version, mode, source, flags, action)


def test_action_outside_the_unit_box_is_refused():
    for bad in (1.5, float("nan"), -float("inf")):
        with pytest.raises(ProtocolError):
            messages.decode_action(messages.encode_action(1, 1, 2, 1, (0.0, bad, 0.0, 0.0)))


@given(st.lists(st.tuples(st.integers(0, messages.MAX_STEP), st.integers(0, messages.MAX_VERSION),
                          st.integers(0, 2), st.floats(0.0, 1e3, width=32)),
                min_size=1, max_size=4))
def test_transitions_round_trip(items):
    rows = np.zeros(len(items), dtype=messages.row_dtype(80))
    for r, (step, version, source, cost) in zip(rows, items, strict=True):
        r["step"], r["version"], r["source"], r["cost"] = step, version, source, cost
        r["state"] = np.linspace(-1, 1, 80)
    payload = messages.encode_transitions(rows)
    assert wire.HEADER_SIZE + len(payload) <= wire.MAX_DATAGRAM
    back = messages.decode_transitions(payload, 80)
    assert back.tobytes() == rows.tobytes()


@given(st.lists(st.tuples(st.integers(0, messages.MAX_STEP), st.integers(0, messages.MAX_VERSION),
                          st.integers(0, 4), st.integers(0, 1), st.floats(0.0, 1e39),
                          st.floats(-1e39, 1e39)),
                min_size=0, max_size=4))
@settings(deadline=None)  # the first example loads (or compiles) the kernel
def test_pack_rows_gives_numpy_s_own_field_casts(items):
    layout = tr.TransitionLayout(80)
    flat = np.zeros((len(items), layout.width))
    for row, (step, version, source, damage, cost, x) in zip(flat, items, strict=True):
        row[tr.STEP], row[tr.VERSION], row[tr.SOURCE], row[tr.DAMAGE] = step, version, source, damage
        row[tr.COST] = cost
        row[layout.state] = x * np.linspace(-1, 1, 80)  # float32 overflow, rounding, subnormals
        row[layout.action] = x * np.array([1e-40, -0.3, 1.0, -1.0])
    expected = np.zeros(len(items), dtype=messages.row_dtype(80))
    for name, index in (("step", tr.STEP), ("version", tr.VERSION), ("source", tr.SOURCE),
                        ("damage", tr.DAMAGE), ("cost", tr.COST), ("state", layout.state),
                        ("action", layout.action)):
        expected[name] = flat[:, index]
    got = messages.pack_rows(flat, layout, np.ones(len(items), dtype=messages.row_dtype(80)))
    assert got.tobytes() == expected.tobytes()


def test_four_rows_of_the_default_state_fit_one_datagram():
    room = wire.MAX_DATAGRAM - wire.HEADER_SIZE - wire.TAG_SIZE
    assert messages.rows_per_datagram(80, room) == 4


@pytest.mark.parametrize(("mutate", "reason"), [
    (lambda d: d[:20], "truncated"),
    (lambda d: b"XRL2" + d[4:], "magic"),
    (lambda d: d[:4] + bytes([9]) + d[5:], "version"),
    (lambda d: d[:5] + bytes([99]) + d[6:], "type"),
    (lambda d: d + b"\0", "length"),
    (lambda d: d[:-1], "length"),
    (lambda d: d[:40] + bytes([d[40] ^ 1]) + d[41:], "crc"),
    (lambda d: d + b"\0" * 1500, "oversize"),
])
def test_each_bad_datagram_is_rejected_with_its_reason(mutate, reason):
    with pytest.raises(ProtocolError) as exc:
        wire.decode(mutate(_vec("sensor")))
    assert exc.value.reason == reason


def test_authentication_failures():
    tagged = _vec("action_hmac")
    for data, key in ((tagged, b"wrong"), (_vec("action"), b"secret"), (tagged, None)):
        with pytest.raises(ProtocolError) as exc:
            wire.decode(data, key)
        assert exc.value.reason == "auth"


@given(st.binary(max_size=200))
def test_random_bytes_only_ever_raise_protocol_error(data):
    try:
        _, payload = wire.decode(data)
    except ProtocolError:
        return
    for decode in (messages.decode_sensor, messages.decode_action, messages.decode_cold,
                   messages.decode_chunk, lambda p: messages.decode_transitions(p, 80)):
        with contextlib.suppress(ProtocolError):
            decode(payload)


def test_bad_payloads_are_decode_errors():
    for fn, payload in ((messages.decode_sensor, b"\0" * 79), (messages.decode_action, b"\0" * 49),
                        (messages.decode_cold, b"\xc1"), (messages.decode_cold, b"\x01"),
                        (lambda p: messages.decode_transitions(p, 80), b"\x01\x00\x50\x00")):
        with pytest.raises(ProtocolError) as exc:
            fn(payload)
        assert exc.value.reason == "decode"
    bad = np.zeros(1, dtype=messages.row_dtype(80))
    bad["cost"] = np.nan
    with pytest.raises(ProtocolError):
        messages.decode_transitions(messages.encode_transitions(bad), 80)


def test_the_protocol_doc_carries_the_same_vectors():
    from pathlib import Path

    doc = (Path(__file__).parents[2] / "docs" / "protocol.md").read_text()
    flat = "".join(line.strip() for line in doc.splitlines())
    for name, parts in VECTORS.items():
        assert "".join(parts) in flat, name
