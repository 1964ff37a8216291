"""What a hostile peer sends: mutations of valid datagrams, forged headers, and well-framed
payloads with one field hostile (numbers at and past the boundaries, NaN and inf, wrong types,
cold maps that are not what they claim), and weight blobs with extreme values. No sockets, no
clock: bytes out, for ``ops/fuzz.py`` to send.
"""

from __future__ import annotations

import hashlib
import struct
import zlib

import msgpack
import numpy as np

from crl2rt.config import Config
from crl2rt.control import actor
from crl2rt.protocol import chunks, messages, wire
from crl2rt.protocol.link import Sender
from crl2rt.protocol.wire import MsgType

Z = (0.0, 0.0, 0.0, 0.0)
BOUNDARIES = (0, 1, 2**31 - 1, 2**31, 2**32 - 1)
HOSTILE = (2**64 - 1, 2**63, *BOUNDARIES, -1, -(2**63), 1.5, float("nan"), float("inf"), "7",
           b"\x07", None, True, [1, 2], {"v": {"v": {"v": 1}}})
FLOATS = (float("nan"), float("inf"), float("-inf"), 1e300, -1e300, 5e-324, 1.0000001)


def mutate(data: bytes, rng: np.random.Generator, tx: Sender) -> bytes:
    """A seeded mutation of a framed datagram (``tx`` frames the ones made anew)."""
    kind = int(rng.integers(0, 7))
    buf = bytearray(data)
    if kind == 0:  # bit flips
        for _ in range(int(rng.integers(1, 8))):
            i = int(rng.integers(0, 8 * len(buf)))
            buf[i // 8] ^= 1 << (i % 8)
    elif kind == 1:  # truncation
        buf = buf[: int(rng.integers(0, len(buf)))]
    elif kind == 2:  # extension, up to oversize
        buf += rng.bytes(int(rng.integers(1, 1600)))
    elif kind == 3:  # random bytes
        buf = bytearray(rng.bytes(int(rng.integers(0, 1600))))
    elif kind == 4:  # a valid frame around a garbage payload, random type
        t = int(rng.choice([int(m) for m in wire.MsgType]))
        buf = bytearray(tx.frame(t, rng.bytes(int(rng.integers(0, 400))), 0.0))
    elif kind == 5:  # forged length field
        struct.pack_into("<I", buf, 24, int(rng.integers(0, 2**32)))
    else:  # valid frame, NaN/inf/huge values in the payload (CRC recomputed)
        payload = bytes(buf[wire.HEADER_SIZE:])
        arr = bytearray(payload)
        for _ in range(4):
            if len(arr) >= 8:
                j = int(rng.integers(0, len(arr) - 7))
                arr[j : j + 8] = struct.pack("<d", float(rng.choice([np.nan, np.inf, -1e300, 7.0])))
        buf = bytearray(tx.frame(data[5], bytes(arr), 0.0))
    return bytes(buf)


Probe = tuple[int, bytes]
HEADERS = ({"seq": 0}, {"seq": 2**63}, {"seq": 2**64 - 1}, {"flags": 2}, {"flags": 0x8000},
           {"flags": wire.FLAG_AUTH}, {"send_time": float("nan")}, {"send_time": float("inf")},
           {"send_time": 1e300}, {"send_time": -1e300}, {"version": 2}, {"version": 255},
           {"msg_type": 0}, {"msg_type": 255}, {"magic": b"CRLW"})  # forged header fields
_FIELDS = ("magic", "version", "msg_type", "flags", "seq", "send_time", "length", "crc")


def forge(data: bytes, **fields) -> bytes:
    """A framed datagram with header ``fields`` replaced and its CRC made good again."""
    header = dict(zip(_FIELDS, wire.HEADER.unpack_from(data), strict=True))
    header.update(fields, crc=0)
    head, payload = bytearray(wire.HEADER.pack(*header.values())), data[wire.HEADER_SIZE:]
    struct.pack_into("<I", head, wire.HEADER_SIZE - 4, zlib.crc32(payload, zlib.crc32(head)))
    return bytes(head) + payload


def _pack(value) -> bytes:
    return msgpack.packb(value, use_bin_type=True)


def cold_probes(field: str) -> list[Probe]:
    """Cold messages any peer may send: HEARTBEATs with ``field`` hostile, maps that are not
    maps (or too deep, too long, int-keyed), BYEs without a string reason, strangers' HELLOs."""
    deep: dict = {}
    for _ in range(100):
        deep = {"d": deep}
    out = [(MsgType.HEARTBEAT, _pack({field: v})) for v in HOSTILE]
    out += [(MsgType.HEARTBEAT, _pack(v)) for v in ([1, 2], 7, "map", deep, {1: 2}, {"x" * 1100: 1})]
    return [*out, (MsgType.STATS, _pack({"steps": -1, field: 2**64 - 1})),
            (MsgType.BYE, _pack({"reason": 7})), (MsgType.BYE, _pack({})), (MsgType.BYE, b"\xc1"),
            (MsgType.HELLO_ACK, _pack({"protocol": 99})),
            (MsgType.HELLO, _pack({"protocol": wire.VERSION, "role": "stranger",
                                   "config_hash": "x", "session": 2**64 - 1}))]


def rows(cfg: Config, step: int, n: int = 4) -> np.ndarray:
    """``n`` well-formed transition rows from ``step`` on (wire dtype)."""
    out = np.zeros(n, messages.row_dtype(cfg.task.state_dim))
    out["step"] = step + np.arange(n)
    out["cost"] = 0.1
    return out


def strays(cfg: Config, step: int, *own: int) -> list[Probe]:
    """A well-formed payload of each hot message type but the link's ``own``: unexpected there."""
    blob = actor.encode_blob(*actor.xavier_weights(cfg.network.actor_shape(cfg.task.state_dim)))
    every = {MsgType.SENSOR: messages.encode_sensor(step, 0.0, Z),
             MsgType.ACTION: messages.encode_action(step, 0, 0, 0, Z),
             MsgType.TRANSITIONS: messages.encode_transitions(rows(cfg, step)),
             MsgType.BATCH_ACK: messages.encode_batch_ack(step, 0),
             MsgType.WEIGHTS_CHUNK: chunks.split(blob, 1, 1024)[0]}
    return [(t, p) for t, p in every.items() if t not in own]


def action_probes(cfg: Config, k: int) -> list[Probe]:
    """ACTIONs for step ``k`` (and others) with a field at or past its bounds, and strays."""
    a = messages.ACTION
    out = [(MsgType.ACTION, messages.encode_action(k, v, 2, 1, Z)) for v in BOUNDARIES]
    out += [(MsgType.ACTION, a.pack(s, 0, 2, 1, 0, *Z))
            for s in (max(k - 1, 0), k + 1, 2**53 - 1, 2**53, 2**63, 2**64 - 1)]
    out += [(MsgType.ACTION, a.pack(k, 0, m, s, f, *Z)) for m, s, f in
            ((3, 0, 0), (255, 0, 0), (0, 3, 0), (0, 255, 0), (0, 0, 2), (0, 0, 0xFFFF), (0, 0, 1))]
    out += [(MsgType.ACTION, messages.encode_action(k, 0, 2, 1, (x, 0.0, 0.0, x)))
            for x in (1.0, -1.0, *FLOATS)]
    return out + strays(cfg, k, MsgType.ACTION)


def sensor_probes(cfg: Config, k: int, sensor) -> list[Probe]:
    """SENSORs around step ``k``: steps far ahead, behind and past the bounds, life times, angles
    and applied actions NaN, inf, huge or denormal; ``sensor(step, life_time, phi, applied)``
    makes one (None: the plant's own life time or applied action)."""
    out = [sensor(s, None, Z, None) for s in (max(k - 1, 0), k + 2001, 2**31 - 1, 2**31,
                                               2**32 - 1, 2**32)]
    out += [sensor(s, 0.0, Z, None) for s in (2**53, 2**63, 2**64 - 1)]
    out += [sensor(k, t, Z, None) for t in (*FLOATS, -1.0, -0.0, 2e9, 0.0)]
    out += [sensor(k, None, (x, 0.0, 0.0, 0.0), None) for x in FLOATS]
    out += [sensor(k, 0.0, (np.nan,) * 4, None), sensor(k, 0.0, (1e300,) * 4, None)]
    out += [sensor(k, None, Z, (x, 0.0, 0.0, 0.0)) for x in (2.0, *FLOATS)]
    return out + strays(cfg, k, MsgType.SENSOR)


def weight_probes(cfg: Config, v: int, step: int) -> list[Probe]:
    """From a cloud: WEIGHTS_CHUNKs of versions ``v`` and ``v + 1`` with fields that disagree
    (count 0, index past it, lengths that do not fit, over the edge's limit, a wrong digest, a
    whole blob that is no blob) or versions out of range; BATCH_ACKs at the bounds; strays."""
    d, data = bytes(32), b"x" * 100
    out = [(MsgType.WEIGHTS_CHUNK, messages.encode_chunk(*fields)) for fields in (
        (0, 0, 1, 100, d, data), (2**31, 0, 1, 100, d, data), (2**32 - 1, 0, 1, 100, d, data),
        (v, 0, 0, 100, d, data), (v, 5, 5, 500, d, data), (v, 0, 1, 99, d, data),
        (v, 0xFFFF, 0xFFFF, 2**32 - 1, d, data), (v, 0, 0xFFFF, 20_000_000, d, data),
        (v, 0, 3, 300, d, data), (v, 0, 4, 300, d, data), (v, 0, 3, 300, d, data * 3),
        (v, 0, 1, 100, d, data), (v + 1, 0, 1, 100, hashlib.sha256(data).digest(), data))]
    out += [(MsgType.BATCH_ACK, messages.ACK.pack(s, ver)) for s, ver in (
        (2**53 - 1, 0), (2**53, 0), (2**64 - 1, 0), (0, 2**31 - 1), (0, 2**31), (0, 2**32 - 1))]
    return out + strays(cfg, step, MsgType.BATCH_ACK, MsgType.WEIGHTS_CHUNK)


ROW_FIELDS = (("cost", np.nan), ("cost", np.inf), ("cost", -1.0), ("cost", 3.4e38),
              ("state", np.nan), ("state", np.inf), ("state", 3.4e38), ("state", -3.4e38),
              ("action", np.nan), ("action", 3.4e38), ("action", -3.4e38), ("step", 2**53 - 1),
              ("step", 2**53), ("step", 2**64 - 1), ("version", 2**31 - 1), ("version", 2**31),
              ("version", 2**32 - 1), ("source", 4), ("source", 5), ("source", 255), ("damage", 2),
              ("damage", 1))


def transitions_probes(cfg: Config, k: int) -> list[Probe]:
    """From an edge: TRANSITIONS with one row hostile (``ROW_FIELDS``), counts and state sizes
    that disagree with the payload, and strays."""
    out, dim = [], cfg.task.state_dim
    for field, value in ROW_FIELDS:
        r = rows(cfg, k)
        r[field][1] = value
        out.append((MsgType.TRANSITIONS, messages.encode_transitions(r)))
    body = rows(cfg, k).tobytes()
    out += [(MsgType.TRANSITIONS, p) for p in (
        messages.BATCH.pack(10, dim) + body, messages.BATCH.pack(0, dim),
        messages.BATCH.pack(0xFFFF, dim) + body, messages.BATCH.pack(4, dim + 1) + body,
        messages.BATCH.pack(1, 0xFFFF), b"\x01\x00\x50")]
    return out + strays(cfg, k, MsgType.TRANSITIONS)


def extreme_blobs(cfg: Config) -> list[tuple[str, bytes, bool]]:
    """Well-formed weight blobs with extreme values: (name, blob, whether the edge must take it)."""
    shape = cfg.network.actor_shape(cfg.task.state_dim)
    ws, bs, acts = actor.xavier_weights(shape)

    def filled(f) -> bytes:
        return actor.encode_blob([f(w) for w in ws], [f(b) for b in bs], acts)

    def alternating(x: np.ndarray) -> np.ndarray:
        return np.where(np.arange(x.size).reshape(x.shape) % 2 == 0, 9.0, -9.0).astype(np.float32)

    nan = [w.copy() for w in ws]
    nan[0][0, 0] = np.nan
    last = len(shape) - 1
    other = tuple((d_in if i == 0 else d_in // 2, d_out if i == last else d_out // 2, a)
                  for i, (d_in, d_out, a) in enumerate(shape))
    return [("+5", filled(lambda x: np.full_like(x, 5.0)), True),
            ("-5", filled(lambda x: np.full_like(x, -5.0)), True),
            ("+-9", filled(alternating), True),
            ("huge", filled(lambda x: np.full_like(x, 3.0e38)), True),
            ("tiny", filled(lambda x: np.full_like(x, 1e-45)), True),
            ("nan", actor.encode_blob(nan, bs, acts), False),
            ("other-size", actor.encode_blob(*actor.xavier_weights(other)), False)]


