"""Weight blobs over datagrams: split into numbered chunks, reassemble, verify SHA-256.

Each chunk carries (version, index, count, blob length, SHA-256 of the whole blob) and up to
``chunk_size`` bytes. The reassembler holds one version at a time: a chunk of a newer
version discards a half-received older one; chunks of older versions, or that disagree with
the version's count/length/digest, are rejected (counted). The bytes held never exceed the
declared blob length (``max_blob`` at most): a chunk that would pass it is ``too_large``, so a
peer cannot make the edge hold 65 535 full datagrams for a small blob. When every index is
present the blob is joined, its length and digest checked, and returned once.
"""

from __future__ import annotations

import hashlib
from collections import Counter

from crl2rt.protocol import messages


def split(blob: bytes, version: int, chunk_size: int) -> list[bytes]:
    """WEIGHTS_CHUNK payloads for ``blob``."""
    if chunk_size < 1:
        raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
    digest = hashlib.sha256(blob).digest()
    count = max(1, -(-len(blob) // chunk_size))
    if count > 0xFFFF:
        raise ValueError(f"blob of {len(blob)} bytes needs {count} chunks; at most 65535")
    return [messages.encode_chunk(version, i, count, len(blob), digest,
                                  blob[i * chunk_size : (i + 1) * chunk_size]) for i in range(count)]


class Reassembler:
    """Collects chunks of the newest version; ``add`` returns (version, blob) when complete."""

    def __init__(self, max_blob: int = 16 << 20) -> None:
        self.max_blob = max_blob
        self.version = 0
        self.completed = 0  # newest version delivered
        self._parts: dict[int, bytes] = {}
        self._meta: tuple[int, int, bytes] | None = None
        self._held = 0  # bytes in _parts
        self.rejected: Counter[str] = Counter()
        self.superseded = 0

    def add(self, payload) -> tuple[int, bytes] | None:
        version, index, count, blob_len, digest, data = messages.decode_chunk(payload)
        if version <= self.completed or version < self.version:
            self.rejected["old_version"] += 1
            return None
        if blob_len > self.max_blob:
            self.rejected["too_large"] += 1
            return None
        if version > self.version:
            if self._parts:
                self.superseded += 1
            self.version, self._parts, self._meta = version, {}, (count, blob_len, digest)
            self._held = 0
        if self._meta != (count, blob_len, digest):
            self.rejected["inconsistent"] += 1
            return None
        held = self._held - len(self._parts.get(index, b"")) + len(data)
        if held > blob_len:
            self.rejected["too_large"] += 1
            return None
        self._parts[index], self._held = data, held
        if len(self._parts) < count:
            return None
        blob = b"".join(self._parts[i] for i in range(count))
        self._parts, self._held = {}, 0
        if len(blob) != blob_len or hashlib.sha256(blob).digest() != digest:
            self.rejected["digest"] += 1
            self.version = self.completed
            return None
        self.completed = version
        return version, blob
