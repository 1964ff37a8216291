"""Message payloads: precompiled structs for the hot ones, msgpack for the cold ones.

Hot (every step, fixed size, checked exactly):

    SENSOR        <Q d 4d 4d        step, life time (s), flap angles phi_1..4 (rad), the  80 B
                                    action a_1..4 the plant applied over the step that
                                    ended at this reading (zeros on a life's first)
    ACTION        <Q I B B H 4d     step, weight version, mode, source, flags, a_1..4    48 B
    TRANSITIONS   <H H, rows        count, state_dim, then ``count`` rows of
                  <Q I B B f, (state_dim + 4)f   step, version, source, damage, cost,
                                    state s_k, action a_k (float32)              18 + 4(D+4) B
    BATCH_ACK     <Q I              the last step of a TRANSITIONS batch, answered once  12 B
                                    the updates owed for it are done; the newest weight
                                    version published (its chunks were sent before it)
    WEIGHTS_CHUNK <I H H I 32s, data  version, index, count, blob length, SHA-256 of the blob

Cold (msgpack maps, at most ``MAX_COLD`` bytes): HELLO / HELLO_ACK {protocol, role, config_hash,
name}, HEARTBEAT {}, STATS {...counters}, BYE {reason}. Every decoder checks the exact length
(or the msgpack shape) first and raises ``ProtocolError("decode", ...)``.

Every number a peer sends is range-checked here, where it is decoded, so that no value can
crash a role downstream (the caller counts the rejection): weight versions 1..``MAX_VERSION``
(0 = none, where a message may say so; int32 logs hold them), steps 0..``MAX_STEP`` (exact in
the float64 transition row), life times finite in [0, ``MAX_LIFE_TIME_S``], transition costs
finite and >= 0, chunk fields consistent with one datagram's room (``MAX_CHUNK_DATA``).
"""

from __future__ import annotations

import struct

import msgpack
import numba
import numpy as np

from crl2rt.errors import ProtocolError
from crl2rt.protocol import rows as tr
from crl2rt.protocol.wire import HEADER_SIZE, MAX_DATAGRAM

SENSOR = struct.Struct("<Qd4d4d")
ACTION = struct.Struct("<QIBBH4d")
ACTION_RESET = 1  # ACTION flags bit 0: the edge saw damage, restart the plant from rest
BATCH = struct.Struct("<HH")
CHUNK = struct.Struct("<IHHI32s")
ACK = struct.Struct("<QI")
MAX_COLD = 1024
MAX_VERSION = 2**31 - 1  # weight versions 1..this (0 = none): an int32 holds every one
MAX_STEP = 2**53 - 1  # steps 0..this: exact in the float64 row and in int64 arithmetic
MAX_LIFE_TIME_S = 1e9  # 31 years; life / dt stays exact in float64 for any dt >= 1e-5 s
MAX_CHUNK_DATA = MAX_DATAGRAM - HEADER_SIZE - CHUNK.size  # blob bytes one chunk can carry
MODES = ("classical-only", "waiting", "interleaved")
MODE_CODES = {name: i for i, name in enumerate(MODES)}


def row_dtype(state_dim: int) -> np.dtype:
    """One transition row on the wire (packed, little-endian)."""
    return np.dtype([("step", "<u8"), ("version", "<u4"), ("source", "u1"), ("damage", "u1"),
                     ("cost", "<f4"), ("state", "<f4", (state_dim,)),
                     ("action", "<f4", (4,))])


def _exact(payload: memoryview | bytes, size: int, what: str) -> None:
    if len(payload) != size:
        raise ProtocolError("decode", f"{what} payload is {len(payload)} bytes, expected {size}")


Quad = tuple[float, float, float, float]
NO_ACTION = (0.0, 0.0, 0.0, 0.0)


def encode_sensor(step: int, life_time: float, phi, applied=NO_ACTION) -> bytes:
    """Reading ``step``: its life time, the flap angles, and the action the plant integrated
    over the step before it (the edge's ACTION, or the held one after a missed deadline)."""
    return SENSOR.pack(step, life_time, phi[0], phi[1], phi[2], phi[3],
                       applied[0], applied[1], applied[2], applied[3])


def _check_step(step: int, what: str) -> None:
    if step > MAX_STEP:
        raise ProtocolError("decode", f"{what} step {step} > {MAX_STEP}")


def _check_version(version: int, what: str, lo: int = 0) -> None:
    if not lo <= version <= MAX_VERSION:
        raise ProtocolError("decode", f"{what} version {version} outside {lo}..{MAX_VERSION}")


def decode_sensor(payload) -> tuple[int, float, Quad, Quad]:
    """(step, life time, flap angles, applied action). Step and life time range-checked; the
    angles and the applied action go to the node as they are (it holds the last good reading
    and ignores an applied action outside [-1, 1], each counted)."""
    _exact(payload, SENSOR.size, "SENSOR")
    step, t, p0, p1, p2, p3, a0, a1, a2, a3 = SENSOR.unpack_from(payload)
    _check_step(step, "SENSOR")
    if not 0.0 <= t <= MAX_LIFE_TIME_S:  # also refuses NaN
        raise ProtocolError("decode", f"SENSOR life time {t} s outside [0, {MAX_LIFE_TIME_S:g}]")
    return step, t, (p0, p1, p2, p3), (a0, a1, a2, a3)


def encode_action(step: int, version: int, mode: int, source: int, action, flags: int = 0) -> bytes:
    return ACTION.pack(step, version, mode, source, flags, action[0], action[1], action[2],
                       action[3])


def encode_reset_request(step: int, version: int, mode: int) -> bytes:
    """The ACTION an edge sends while a reset is owed (edge/lives.py): no torque, reset flag."""
    return ACTION.pack(step, version, mode, tr.SOURCE_FALLBACK, ACTION_RESET, 0.0, 0.0, 0.0, 0.0)


def decode_action(payload) -> tuple[int, int, int, int, int, tuple[float, float, float, float]]:
    """(step, weight version, mode, source, flags, actions); actions finite and in [-1, 1]."""
    _exact(payload, ACTION.size, "ACTION")
    step, version, mode, source, flags, a0, a1, a2, a3 = ACTION.unpack_from(payload)
    _check_step(step, "ACTION")
    _check_version(version, "ACTION")
    if mode >= len(MODES) or source >= len(tr.SOURCE_NAMES) or flags & ~ACTION_RESET:
        raise ProtocolError("decode", f"ACTION mode {mode} / source {source} / flags {flags}")
    for a in (a0, a1, a2, a3):
        if not -1.0 <= a <= 1.0:  # also refuses NaN
            raise ProtocolError("decode", f"ACTION value {a} outside [-1, 1]")
    return step, version, mode, source, flags, (a0, a1, a2, a3)


def rows_per_datagram(state_dim: int, room: int) -> int:
    """How many transition rows fit in ``room`` payload bytes."""
    return max(1, (room - BATCH.size) // row_dtype(state_dim).itemsize)


def encode_transitions(rows: np.ndarray) -> bytes:
    """``rows``: a structured array of ``row_dtype(state_dim)``."""
    state_dim = rows.dtype["state"].shape[0]
    return BATCH.pack(len(rows), state_dim) + rows.tobytes()


def decode_transitions(payload, state_dim: int) -> np.ndarray:
    if len(payload) < BATCH.size:
        raise ProtocolError("decode", "TRANSITIONS payload shorter than its count")
    count, dim = BATCH.unpack_from(payload)
    if dim != state_dim:
        raise ProtocolError("decode", f"TRANSITIONS state_dim {dim}, this end uses {state_dim}")
    dtype = row_dtype(state_dim)
    _exact(payload, BATCH.size + count * dtype.itemsize, f"TRANSITIONS of {count} rows")
    rows = np.frombuffer(payload, dtype=dtype, count=count, offset=BATCH.size)
    if not (np.isfinite(rows["cost"]).all() and np.isfinite(rows["state"]).all()
            and np.isfinite(rows["action"]).all()):
        raise ProtocolError("decode", "TRANSITIONS carry non-finite values")
    if (rows["source"] >= len(tr.SOURCE_NAMES)).any() or (rows["damage"] > 1).any():
        raise ProtocolError("decode", "TRANSITIONS source/damage out of range")
    if count:
        _check_step(int(rows["step"].max()), "TRANSITIONS")
        _check_version(int(rows["version"].max()), "TRANSITIONS")
        if rows["cost"].min() < 0.0:
            raise ProtocolError("decode", f"TRANSITIONS cost {rows['cost'].min()}: valid >= 0")
    return rows


def pack_rows(flat: np.ndarray, layout: tr.TransitionLayout, out: np.ndarray) -> np.ndarray:
    """The edge's float64 transition rows (protocol/rows.py), shape (n, width), into the n wire
    rows ``out``; returns ``out``. One compiled pass (seven NumPy field assignments took 5.6 µs
    for a batch of four, on every fourth reading of the edge: docs/edge.md)."""
    _pack_rows(flat, out, layout.state.start, layout.state_dim)
    return out


@numba.njit(cache=True)
def _pack_rows(flat: np.ndarray, out: np.ndarray, state0: int, dim: int) -> None:
    # the casts of NumPy's field assignments: truncation to the integer fields (their values are
    # whole numbers in range), round-to-nearest to float32
    for r in range(out.shape[0]):
        rec = out[r]
        rec.step = np.uint64(flat[r, tr.STEP])
        rec.version = np.uint32(flat[r, tr.VERSION])
        rec.source = np.uint8(flat[r, tr.SOURCE])
        rec.damage = np.uint8(flat[r, tr.DAMAGE])
        rec.cost = np.float32(flat[r, tr.COST])
        for j in range(dim):
            rec.state[j] = np.float32(flat[r, state0 + j])
        for j in range(tr.N_ACTIONS):
            rec.action[j] = np.float32(flat[r, state0 + dim + j])


def unpack_rows(rows: np.ndarray, layout: tr.TransitionLayout) -> np.ndarray:
    """Wire rows back into float64 transition rows, shape (n, layout.width)."""
    flat = np.zeros((len(rows), layout.width))
    flat[:, tr.STEP] = rows["step"]
    flat[:, tr.SOURCE] = rows["source"]
    flat[:, tr.VERSION] = rows["version"]
    flat[:, tr.COST] = rows["cost"]
    flat[:, tr.DAMAGE] = rows["damage"]
    flat[:, layout.state] = rows["state"]
    flat[:, layout.action] = rows["action"]
    return flat


def encode_batch_ack(step: int, version: int) -> bytes:
    return ACK.pack(step, version)


def decode_batch_ack(payload) -> tuple[int, int]:
    """(last step of the batch answered, newest version published); the version in range."""
    _exact(payload, ACK.size, "BATCH_ACK")
    step, version = ACK.unpack_from(payload)
    _check_step(step, "BATCH_ACK")
    _check_version(version, "BATCH_ACK")
    return step, version


def encode_chunk(version: int, index: int, count: int, blob_len: int, digest: bytes, data: bytes) -> bytes:
    return CHUNK.pack(version, index, count, blob_len, digest) + data


def decode_chunk(payload) -> tuple[int, int, int, int, bytes, bytes]:
    if len(payload) <= CHUNK.size:
        raise ProtocolError("decode", "WEIGHTS_CHUNK payload without data")
    version, index, count, blob_len, digest = CHUNK.unpack_from(payload)
    _check_version(version, "WEIGHTS_CHUNK", lo=1)
    n = len(payload) - CHUNK.size
    if count == 0 or index >= count:
        raise ProtocolError("decode", f"WEIGHTS_CHUNK index {index} of {count}: valid 0..count-1")
    # every chunk carries 1..MAX_CHUNK_DATA bytes of the blob
    if not (n <= blob_len and count <= blob_len <= count * MAX_CHUNK_DATA):
        raise ProtocolError("decode", f"WEIGHTS_CHUNK of {n} bytes, blob of {blob_len} in {count} "
                            f"chunks: valid {count}..{count * MAX_CHUNK_DATA} bytes")
    return version, index, count, blob_len, digest, bytes(payload[CHUNK.size :])


def encode_cold(fields: dict) -> bytes:
    data = msgpack.packb(fields, use_bin_type=True)
    if len(data) > MAX_COLD:
        raise ValueError(f"cold message of {len(data)} bytes exceeds {MAX_COLD}")
    return data


def decode_cold(payload) -> dict:
    if len(payload) > MAX_COLD:
        raise ProtocolError("decode", f"cold message of {len(payload)} bytes exceeds {MAX_COLD}")
    try:
        value = msgpack.unpackb(bytes(payload), raw=False, strict_map_key=True)
    except (ValueError, TypeError, msgpack.ExtraData, msgpack.FormatError,
            msgpack.StackError) as exc:
        raise ProtocolError("decode", f"malformed msgpack: {exc}") from None
    if not isinstance(value, dict):
        raise ProtocolError("decode", "cold message is not a map")
    return value


def heartbeat_version(fields: dict) -> int:
    """The weight version an edge's HEARTBEAT reports installed: 0..MAX_VERSION (0 if absent)."""
    version = fields.get("weights_version", 0)
    if type(version) is not int or not 0 <= version <= MAX_VERSION:
        raise ProtocolError("decode", f"HEARTBEAT weights_version {version!r}: valid 0..{MAX_VERSION}")
    return version


def bye_reason(fields: dict) -> str:
    """A BYE's reason, a string."""
    reason = fields.get("reason")
    if not isinstance(reason, str):
        raise ProtocolError("decode", f"BYE reason {reason!r} is not a string")
    return reason
