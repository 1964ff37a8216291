"""Seeded fault injection between the socket and the decoder: loss, duplication, reordering,
delay and jitter, bit corruption, truncation, oversize.

A ``FaultInjector`` sits on the receiving side of one link: every datagram that arrives is
``push``-ed with the time, faults are drawn from its own seeded generator, and ``pop(now)``
yields what is due for decoding. Reordering holds a datagram back by ``reorder_s`` so later
ones overtake it; delay adds ``delay_s`` plus uniform jitter to every datagram. Everything
injected is counted, so the link's accounting still reconciles:
sent + duplicated = received + rejected + lost (dropped ones are lost).

Spec strings (``--faults``): comma-separated ``name=value``, e.g.
``loss=0.1,dup=0.05,reorder=0.05,corrupt=0.01,delay_ms=0.2,jitter_ms=0.1``.
"""

from __future__ import annotations

import heapq
import itertools
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, fields

import numpy as np

from crl2rt.errors import ConfigError
from crl2rt.protocol.wire import MAX_DATAGRAM

PROBABILITIES = ("loss", "dup", "reorder", "corrupt", "truncate", "oversize")


@dataclass(frozen=True)
class FaultSpec:
    loss: float = 0.0
    dup: float = 0.0
    reorder: float = 0.0
    corrupt: float = 0.0
    truncate: float = 0.0
    oversize: float = 0.0
    delay_ms: float = 0.0
    jitter_ms: float = 0.0
    reorder_ms: float = 1.0

    @property
    def active(self) -> bool:
        return any(getattr(self, f.name) for f in fields(self) if f.name != "reorder_ms")

    @classmethod
    def parse(cls, text: str) -> FaultSpec:
        valid = [f.name for f in fields(cls)]
        values: dict[str, float] = {}
        for item in filter(None, (t.strip() for t in text.split(","))):
            name, sep, raw = item.partition("=")
            if not sep or name not in valid:
                raise ConfigError("--faults", item, f"expected NAME=VALUE with NAME in {valid}")
            try:
                value = float(raw)
            except ValueError:
                raise ConfigError("--faults", item, "the value must be a number") from None
            if name in PROBABILITIES and not 0.0 <= value <= 1.0:
                raise ConfigError("--faults", item, "a probability must be in [0, 1]")
            if value < 0.0:
                raise ConfigError("--faults", item, "must be >= 0")
            values[name] = value
        return cls(**values)


class FaultInjector:
    def __init__(self, spec: FaultSpec, seed: int = 0) -> None:
        self.spec = spec
        self.rng = np.random.default_rng(seed)
        self.counts: Counter[str] = Counter()
        self._queue: list[tuple[float, int, bytes]] = []
        self._order = itertools.count()

    def push(self, data: bytes, now: float) -> None:
        s, rng = self.spec, self.rng
        if rng.random() < s.loss:
            self.counts["dropped"] += 1
            return
        copies = 2 if rng.random() < s.dup else 1
        if copies == 2:
            self.counts["duplicated"] += 1
        for _ in range(copies):
            d = data
            if rng.random() < s.corrupt:
                buf = bytearray(d)
                bit = int(rng.integers(0, 8 * len(buf)))
                buf[bit // 8] ^= 1 << (bit % 8)
                d = bytes(buf)
                self.counts["corrupted"] += 1
            if rng.random() < s.truncate and len(d) > 1:
                d = d[: int(rng.integers(1, len(d)))]
                self.counts["truncated"] += 1
            if rng.random() < s.oversize:
                d = d + bytes(MAX_DATAGRAM + 1 - len(d))
                self.counts["oversized"] += 1
            at = now + (s.delay_ms + s.jitter_ms * rng.random()) * 1e-3
            if rng.random() < s.reorder:
                at += s.reorder_ms * 1e-3
                self.counts["held_back"] += 1
            heapq.heappush(self._queue, (at, next(self._order), d))

    def pop(self, now: float) -> Iterator[bytes]:
        q = self._queue
        while q and q[0][0] <= now:
            yield heapq.heappop(q)[2]

    def next_due(self) -> float | None:
        return self._queue[0][0] if self._queue else None
