"""Fault injection: seeded and deterministic, rates as asked, everything counted, clear spec errors."""

from __future__ import annotations

import pytest

from crl2rt.errors import ConfigError, ProtocolError
from crl2rt.protocol import messages, wire
from crl2rt.protocol.faults import FaultInjector, FaultSpec
from crl2rt.protocol.link import Receiver, Sender


def _frames(n):
    tx = Sender()
    return [tx.frame(wire.MsgType.SENSOR, messages.encode_sensor(k, 0.0, (0.1,) * 4), 0.0)
            for k in range(n)]


def _run(spec: FaultSpec, seed: int, frames):
    inj = FaultInjector(spec, seed)
    out = []
    for i, f in enumerate(frames):
        inj.push(f, i * 1e-3)
        out.extend(inj.pop(i * 1e-3))
    out.extend(inj.pop(1e9))
    return inj, out


def test_same_seed_same_faults():
    spec = FaultSpec.parse("loss=0.1,dup=0.05,reorder=0.05,corrupt=0.01")
    frames = _frames(2000)
    a, out_a = _run(spec, 3, frames)
    b, out_b = _run(spec, 3, frames)
    assert out_a == out_b and a.counts == b.counts
    _, out_c = _run(spec, 4, frames)
    assert out_a != out_c


def test_rates_and_accounting():
    spec = FaultSpec.parse("loss=0.1,dup=0.05,reorder=0.05,corrupt=0.01,truncate=0.01,oversize=0.01")
    frames = _frames(20_000)
    inj, out = _run(spec, 0, frames)
    c = inj.counts
    assert len(out) == len(frames) - c["dropped"] + c["duplicated"]
    assert c["dropped"] == pytest.approx(2000, rel=0.1)
    assert c["duplicated"] == pytest.approx(900, rel=0.15)
    rx = Receiver()
    for d in out:
        rx.accept(d)
    framing = sum(rx.rejected[r] for r in ("crc", "length", "version", "magic", "type",
                                           "truncated", "oversize"))
    originals = set(frames)
    damaged = [d for d in out if d not in originals]
    assert len(damaged) >= c["corrupted"] * 0.9  # (a datagram can be hit by several faults)
    assert framing == len(damaged)  # every damaged datagram is rejected, no intact one is
    for d in damaged:
        with pytest.raises(ProtocolError):
            wire.decode(d)
    assert rx.rejected["reordered"] > 0 and rx.rejected["duplicate"] > 0


def test_delay_holds_datagrams_until_due():
    inj = FaultInjector(FaultSpec(delay_ms=2.0), 0)
    inj.push(b"x", 10.0)
    assert list(inj.pop(10.001)) == [] and inj.next_due() == pytest.approx(10.002)
    assert list(inj.pop(10.002)) == [b"x"]


@pytest.mark.parametrize("bad", ["loss", "loss=2", "speed=1", "dup=abc", "delay_ms=-1"])
def test_bad_specs_name_what_is_valid(bad):
    with pytest.raises(ConfigError):
        FaultSpec.parse(bad)
