"""A role's network side, sans-IO: a link per peer, the handshake, BYE, fault injection, counters.

Every role core owns one ``Links``. Datagrams come in through ``receive(data, address, now)``,
which checks the sender's address, passes the datagram through the link's fault injector if
there is one (held-back datagrams come out of ``due(now)`` at their time, ``next_due`` says
when), checks it (``protocol.link.Receiver``: framing, CRC, HMAC, sequence), handles HELLO /
HELLO_ACK / BYE here, and yields everything else to the role. What a role sends is framed and
queued in ``outbox``; a driver moves it (``take_datagrams``). No socket, no clock: ``now`` is
given. Each link keeps a histogram of one-way latency (receive ``now`` minus the header's send
time: meaningful when both ends share a monotonic clock, i.e. on one host).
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
from crl2rt.protocol.wire import Header, MsgType

Address = tuple[str, int]
ROLES = handshake.ROLES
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


class Links:
    """The links of one role to its peers (``peers``: role name -> address)."""

    def __init__(self, role: str, config_hash: str, peers: dict[str, Address],
                 key: bytes | None = None, faults: FaultSpec | None = None, fault_seed: int = 0,
                 pacing: str | None = None) -> None:
        self.role, self.config_hash, self.pacing = role, config_hash, pacing
        self.links = {r: Link(r, (a[0], int(a[1])), key) for r, a in peers.items()}
        self._by_address = {link.address: link for link in self.links.values()}
        if faults is not None and faults.active:  # a stream of its own per (seed, role, peer)
            for link in self.links.values():
                link.faults = FaultInjector(faults, [fault_seed, ROLES.index(role),
                                                     ROLES.index(link.role)])
        self._faulty = [link for link in self.links.values() if link.faults is not None]
        self.unknown = Counter()
        self.outbox: list[tuple[bytes, Address]] = []
        self._hello = messages.encode_cold(handshake.hello(role, config_hash, pacing=pacing))
        self.last_hello = -math.inf

    # -- out --------------------------------------------------------------------------------
    def send(self, role: str, msg_type: int, payload: bytes, now: float) -> None:
        link = self.links[role]
        self.outbox.append((link.tx.frame(msg_type, payload, now), link.address))

    def take_datagrams(self) -> list[tuple[bytes, Address]]:
        """What to send, in order (and the outbox emptied)."""
        out, self.outbox = self.outbox, []
        return out

    def say_hello(self, now: float, force: bool = False) -> None:
        """HELLO to every peer not yet ready (every ``HELLO_EVERY_S``)."""
        if not force and now - self.last_hello < HELLO_EVERY_S:
            return
        self.last_hello = now
        for link in self.links.values():
            if not link.ready:
                self.send(link.role, MsgType.HELLO, self._hello, now)

    def hello_timer(self) -> float | None:
        """When the next HELLO is due (None once every peer is ready)."""
        if all(link.ready for link in self.links.values()):
            return None
        return self.last_hello + HELLO_EVERY_S

    def bye(self, now: float, reason: str = "stop", copies: int = 3) -> None:
        """Tell every peer this role stops; ``copies`` BYEs (each its own sequence number) so
        that one lost datagram does not leave a peer waiting (the first one in is acted on)."""
        payload = messages.encode_cold({"reason": reason})
        for link in self.links.values():
            for _ in range(copies):
                self.send(link.role, MsgType.BYE, payload, now)

    # -- in ---------------------------------------------------------------------------------
    def ready(self, *roles: str) -> bool:
        return all(self.links[r].ready for r in roles)

    def receive(self, data, address: Address, now: float) -> Iterator[tuple[Link, Header, memoryview]]:
        """The role's messages in one datagram (none if it was bad, held back, or handshake)."""
        link = self._by_address.get(address)
        if link is None:
            self.unknown["unknown_peer"] += 1
        elif link.faults is not None:
            link.faults.push(bytes(data), now)
        else:
            yield from self._handle(link, data, now)

    def due(self, now: float) -> Iterator[tuple[Link, Header, memoryview]]:
        """Datagrams the fault injector held back that fall due by ``now``."""
        for link in self._faulty:
            for data in link.faults.pop(now):
                yield from self._handle(link, data, now)

    def next_due(self) -> float | None:
        dues = [d for link in self._faulty if (d := link.faults.next_due()) is not None]
        return min(dues) if dues else None

    def drain(self, data, address: Address) -> None:
        """At shutdown: count a datagram (received or rejected) without acting on it."""
        link = self._by_address.get(address)
        if link is None:
            self.unknown["unknown_peer"] += 1
        else:
            link.rx.accept(data)
            link.drained += 1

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
            self._on_bye(link, payload)
        else:
            yield link, header, payload

    def _on_bye(self, link: Link, payload) -> None:
        try:
            messages.bye_reason(messages.decode_cold(payload))
        except ProtocolError as exc:
            link.rx.reject(exc.reason)
            return
        link.said_bye = True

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
            handshake.check(fields, link.role, self.config_hash, self.pacing)
        except HandshakeError:
            if not link.ready:
                raise  # at start-up a mismatch is fatal, with the reason, on both sides
            link.rx.reject("handshake")  # later: a stale or hostile HELLO, refused and counted
            return
        link.ready = True

    def counters(self) -> dict:
        return {"links": {r: link.counters() for r, link in self.links.items()},
                "unknown_peer": self.unknown["unknown_peer"]}


__all__ = ["Address", "HandshakeError", "Link", "Links"]
