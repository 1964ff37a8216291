"""Datagram framing: the fixed 32-byte header, CRC32, the optional HMAC tag, exact-length checks.

    offset size type  field
    0      4    4s    magic b"CRL2"
    4      1    u8    protocol version (``VERSION``)
    5      1    u8    message type (``MsgType``)
    6      2    u16   flags (bit 0: an HMAC tag follows the payload)
    8      8    u64   sequence number, per sender and stream, starting at 1
    16     8    f64   send timestamp, seconds on the sender's monotonic clock
    24     4    u32   payload length in bytes
    28     4    u32   CRC32 (zlib) of the header with this field zeroed, then the payload
    32     n          payload
    32+n   16         HMAC-SHA256(key, header + payload) truncated to 16 bytes, if flagged

Little-endian throughout. A receiver checks, in order: size, magic, version, declared length
against the datagram's size, CRC, tag, then the header's numbers (``decode``: flags other than
bit 0, a sequence number outside 1..``MAX_SEQ``, a send time that is not finite); each failure
is a ``ProtocolError`` with the reason it is counted under. Decoding never reads past a length
it has not checked.
"""

from __future__ import annotations

import enum
import hashlib
import hmac
import math
import struct
import zlib

from crl2rt.errors import ProtocolError

MAGIC = b"CRL2"
VERSION = 5  # 4: BATCH_ACK (sync), the HELLO carries the pacing; 5: row source 4 (held)
# 3: SENSOR carries the action applied over the step before it
# 2: SENSOR carries the time since the life began (1: since the run began)
HEADER = struct.Struct("<4sBBHQdII")
HEADER_SIZE = HEADER.size  # 32
TAG_SIZE = 16
FLAG_AUTH = 1
MAX_DATAGRAM = 1472  # UDP payload in one 1500-byte Ethernet frame (IPv4, no options)
MAX_SEQ = 2**63 - 1  # sequence numbers 1..this: int64 arithmetic on them cannot overflow
_CRC_OFFSET = 28
_ZERO_CRC = bytes(4)


class MsgType(enum.IntEnum):
    HELLO = 1
    HELLO_ACK = 2
    HEARTBEAT = 3
    SENSOR = 10
    ACTION = 11
    TRANSITIONS = 20
    BATCH_ACK = 21
    WEIGHTS_CHUNK = 30
    STATS = 40
    BYE = 50


_TYPES = frozenset(int(t) for t in MsgType)


def encode(msg_type: int, seq: int, send_time: float, payload: bytes, key: bytes | None = None) -> bytes:
    """One datagram: header, payload and (with a key) the HMAC tag."""
    flags = FLAG_AUTH if key else 0
    header = bytearray(HEADER.pack(MAGIC, VERSION, msg_type, flags, seq, send_time, len(payload), 0))
    crc = zlib.crc32(payload, zlib.crc32(header))
    struct.pack_into("<I", header, _CRC_OFFSET, crc)
    if not key:
        return bytes(header) + payload
    body = bytes(header) + payload
    return body + hmac.new(key, body, hashlib.sha256).digest()[:TAG_SIZE]


class Header:
    """A decoded, checked header (plain attributes, no allocation beyond the object)."""

    __slots__ = ("flags", "msg_type", "payload_len", "send_time", "seq")

    def __init__(self, msg_type: int, flags: int, seq: int, send_time: float, payload_len: int) -> None:
        self.msg_type, self.flags, self.seq = msg_type, flags, seq
        self.send_time, self.payload_len = send_time, payload_len


def decode(data: bytes | bytearray | memoryview, key: bytes | None = None) -> tuple[Header, memoryview]:
    """Check a datagram and return its header and a view of its payload; ProtocolError if bad."""
    view = memoryview(data)
    n = len(view)
    if n > MAX_DATAGRAM:
        raise ProtocolError("oversize", f"{n} bytes > {MAX_DATAGRAM}")
    if n < HEADER_SIZE:
        raise ProtocolError("truncated", f"{n} bytes is shorter than the {HEADER_SIZE}-byte header")
    magic, version, msg_type, flags, seq, send_time, length, crc = HEADER.unpack_from(view, 0)
    if magic != MAGIC:
        raise ProtocolError("magic", f"{bytes(magic)!r}")
    if version != VERSION:
        raise ProtocolError("version", f"protocol version {version}, this end speaks {VERSION}")
    if msg_type not in _TYPES:
        raise ProtocolError("type", f"unknown message type {msg_type}")
    tagged = bool(flags & FLAG_AUTH)
    expected = HEADER_SIZE + length + (TAG_SIZE if tagged else 0)
    if n != expected:
        raise ProtocolError("length", f"{n} bytes, the header says {expected}")
    end = HEADER_SIZE + length
    # the header's CRC field counts as zeros: CRC over its first 28 bytes, four zeros, the payload
    if zlib.crc32(view[HEADER_SIZE:end], zlib.crc32(_ZERO_CRC, zlib.crc32(view[:_CRC_OFFSET]))) != crc:
        raise ProtocolError("crc", "checksum mismatch")
    if key:
        if not tagged:
            raise ProtocolError("auth", "an authenticated link received an untagged datagram")
        tag = hmac.new(key, view[:end], hashlib.sha256).digest()[:TAG_SIZE]
        if not hmac.compare_digest(tag, bytes(view[end:])):
            raise ProtocolError("auth", "HMAC tag mismatch")
    elif tagged:
        raise ProtocolError("auth", "a tagged datagram on a link without a key")
    if flags & ~FLAG_AUTH:
        raise ProtocolError("decode", f"header flags {flags:#06x}: only bit 0 is defined")
    if not 1 <= seq <= MAX_SEQ:
        raise ProtocolError("decode", f"sequence number {seq} outside 1..{MAX_SEQ}")
    if not math.isfinite(send_time):
        raise ProtocolError("decode", f"send time {send_time} is not finite")
    return Header(msg_type, flags, seq, send_time, length), view[HEADER_SIZE:end]
