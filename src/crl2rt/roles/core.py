"""What the three role cores share: the driver interface's plumbing around ``Links``.

A core subclasses ``RoleCore`` and writes ``_on_message`` (one message from a peer), ``_after``
(what follows any input: a start, an end on the peer's BYE) and its timers; this class turns a
datagram, or the fault injector's held-back datagrams falling due, into those calls.
"""

from __future__ import annotations

from crl2rt.roles.links import Links


class RoleCore:
    links: Links
    finished: bool = False

    def receive_datagram(self, data, address, now: float) -> None:
        """One datagram from ``address`` at ``now``."""
        for link, header, payload in self.links.receive(data, address, now):
            self._on_message(link, header, payload, now)
        self._after(now)

    def _take_due(self, now: float) -> None:
        """The datagrams the fault injector held back that fall due by ``now``."""
        for link, header, payload in self.links.due(now):
            self._on_message(link, header, payload, now)

    def _on_message(self, link, header, payload, now: float) -> None:
        raise NotImplementedError

    def _after(self, now: float) -> None:
        raise NotImplementedError


def earliest(*times: float | None) -> float | None:
    """The earliest of the timers given (None where none is set)."""
    known = [t for t in times if t is not None]
    return min(known) if known else None
