"""A role's network side: one UDP endpoint, a link per peer, the handshake, per-link counters.

Used by the three role loops (plant_role, edge_role, cloud_role), which own the clock and pass
``now``. Each link keeps a histogram of one-way latency (receive ``now`` minus the header's
send time: meaningful when both ends share a monotonic clock, i.e. on one host). Datagrams
from addresses that are not a configured peer are dropped and counted; HELLO / HELLO_ACK / BYE
are handled here; everything else is handed to the role.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterator

from crl2rt.edge.telemetry import StageTelemetry
from crl2rt.errors import HandshakeError, ProtocolError
from crl2rt.protocol import handshake, messages
from crl2rt.protocol.faults import FaultInjector, FaultSpec
from crl2rt.protocol.link import Receiver, Sender
from crl2rt.protocol.udp import Address, UdpEndpoint
from crl2rt.protocol.wire import Header, MsgType

HELLO_EVERY_S = 0.1


class Link:
    """One peer: its address, our sender and receiver for it, handshake state."""

    def __init__(self, role: str, address: Address, key: bytes | None) -> None:
        self.role = role
        self.address = address
        self.tx = Sender(key)
        self.rx = Receiver(key)
        self.ready = False
        self.last_heard = -math.inf
        self.said_bye = False
        self.drained = 0  # counted at shutdown without being acted on
        self.faults: FaultInjector | None = None  # injected between socket and decoder
        self.latency = StageTelemetry(("one_way",))  # receive time - send time (same-host clocks)

    def counters(self) -> dict:
        lat = self.latency.summary()["one_way"]
        return {"peer": self.role, "address": f"{self.address[0]}:{self.address[1]}",
                "sent": self.tx.sent, **self.rx.counters(), "drained": self.drained,
                "injected": dict(self.faults.counts) if self.faults else {},
                "one_way_us": {k: lat[k] for k in ("median_us", "p99_us", "p999_us", "max_us")}}


class Peers:
    def __init__(self, role: str, config_hash: str, bind: Address, peers: dict[str, Address],
                 key: bytes | None = None, faults: FaultSpec | None = None,
                 fault_seed: int = 0, endpoint=None) -> None:
        self.role = role
        self.config_hash = config_hash
        # anything with send / recv / wait / close and the counters: UDP, or an in-memory network
        self.endpoint = endpoint if endpoint is not None else UdpEndpoint(bind)
        self.links = {r: Link(r, (a[0], a[1]), key) for r, a in peers.items()}
        self._by_address = {link.address: link for link in self.links.values()}
        if faults is not None and faults.active:
            for i, link in enumerate(self.links.values()):
                link.faults = FaultInjector(faults, fault_seed * 1000 + i)
        self._faulty = [link for link in self.links.values() if link.faults is not None]
        self.unknown = Counter()
        self._hello = messages.encode_cold(handshake.hello(role, config_hash))
        self._last_hello = -math.inf

    def send(self, role: str, msg_type: int, payload: bytes, now: float) -> bool:
        link = self.links[role]
        return self.endpoint.send(link.tx.frame(msg_type, payload, now), link.address)

    def say_hello(self, now: float, force: bool = False) -> None:
        """HELLO to every peer not yet ready (rate-limited)."""
        if not force and now - self._last_hello < HELLO_EVERY_S:
            return
        self._last_hello = now
        for link in self.links.values():
            if not link.ready:
                self.send(link.role, MsgType.HELLO, self._hello, now)

    def ready(self, *roles: str) -> bool:
        return all(self.links[r].ready for r in roles)

    def poll(self, now: float) -> Iterator[tuple[Link, Header, memoryview]]:
        """Accepted datagrams waiting now (handshake and BYE handled here, not yielded)."""
        while (got := self.endpoint.recv()) is not None:
            data, address = got
            link = self._by_address.get(address)
            if link is None:
                self.unknown["unknown_peer"] += 1
            elif link.faults is not None:
                link.faults.push(bytes(data), now)
            else:
                yield from self._handle(link, data, now)
        for link in self._faulty:
            for data in link.faults.pop(now):
                yield from self._handle(link, data, now)

    def _handle(self, link: Link, data, now: float) -> Iterator[tuple[Link, Header, memoryview]]:
        accepted = link.rx.accept(data)
        if accepted is None:
            return
        header, payload = accepted
        link.last_heard = now
        if now >= header.send_time:
            link.latency.record(0, now - header.send_time)
        if header.msg_type in (MsgType.HELLO, MsgType.HELLO_ACK):
            self._on_hello(link, header, payload, now)
        elif header.msg_type == MsgType.BYE:
            try:
                reason = messages.decode_cold(payload).get("reason")
            except ProtocolError as exc:
                link.rx.reject(exc.reason)
                return
            if not isinstance(reason, str):
                link.rx.reject("decode")
                return
            link.said_bye = True
        else:
            yield link, header, payload

    def wait(self, timeout: float, now: float | None = None) -> bool:
        """Block up to ``timeout`` for a datagram, or until a held-back one falls due."""
        if self._faulty and now is not None:
            dues = [d for link in self._faulty if (d := link.faults.next_due()) is not None]
            if dues:
                timeout = min(timeout, max(0.0, min(dues) - now))
        return self.endpoint.wait(timeout)

    def _on_hello(self, link: Link, header: Header, payload, now: float) -> None:
        try:
            fields = messages.decode_cold(payload)
        except ProtocolError as exc:
            link.rx.restart_candidate = False
            link.rx.reject(exc.reason)
            return
        session = handshake.session_of(fields)
        if link.rx.restart_candidate:  # a HELLO numbered 1 on a running link
            if session is None or not link.rx.note_session(session):
                link.rx.refuse_restart()  # a replayed (or nonce-less) first HELLO: no reset
                return
            link.rx.confirm_restart()
        elif session is not None:
            link.rx.note_session(session)
        if header.msg_type == MsgType.HELLO:  # always answer, so a mismatch fails on both sides
            self.send(link.role, MsgType.HELLO_ACK, self._hello, now)
        try:
            handshake.check(fields, link.role, self.config_hash)
        except HandshakeError:
            if not link.ready:
                raise  # at start-up a mismatch is fatal, with the reason, on both sides
            link.rx.reject("handshake")  # later: a stale or hostile HELLO, refused and counted
            return
        link.ready = True

    def bye(self, now: float, reason: str = "stop", copies: int = 3) -> None:
        """Tell every peer this role stops; ``copies`` BYEs (each its own sequence number) so
        that one lost datagram does not leave a peer waiting (the first one in is acted on)."""
        payload = messages.encode_cold({"reason": reason})
        for link in self.links.values():
            for _ in range(copies):
                self.send(link.role, MsgType.BYE, payload, now)

    def counters(self) -> dict:
        return {"links": {r: link.counters() for r, link in self.links.items()},
                "unknown_peer": self.unknown["unknown_peer"],
                "oversize": self.endpoint.oversize, "send_errors": self.endpoint.send_errors}

    def drain(self) -> int:
        """At shutdown: read what is still queued so it is counted (received or rejected), not
        lost; nothing is acted on. Returns the number of datagrams drained."""
        n = 0
        while (got := self.endpoint.recv()) is not None:
            data, address = got
            link = self._by_address.get(address)
            if link is None:
                self.unknown["unknown_peer"] += 1
            else:
                link.rx.accept(data)
                link.drained += 1
            n += 1
        return n

    def close(self) -> None:
        self.endpoint.close()


__all__ = ["HandshakeError", "Link", "Peers"]
