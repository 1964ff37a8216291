"""Per-stream link state: sequence numbers out, duplicate/reordered/stale rejection in, counters.

A stream is one direction of one message type between two roles (e.g. SENSOR plant->edge).
The sender numbers each stream's datagrams 1, 2, 3, ...; the receiver accepts a datagram only
if its sequence number is above the highest accepted so far (a lower one that was skipped is
``reordered``, any other repeat ``duplicate``) and, when ``max_age`` is set, its send
timestamp is no older than that against the newest accepted (``stale``). Every datagram
offered is counted once: accepted, or rejected under exactly one reason; skipped sequence
numbers are ``lost`` until they arrive late. So for a stream without duplication or
corruption in transit, sent = received + rejected + lost once the sender's tail is counted.
A HELLO numbered 1 on a running link may mean the peer restarted: ``accept`` lets it through
as a ``restart_candidate`` and the handshake layer decides from the session nonce the HELLO
carries (``confirm_restart`` for a nonce never seen on this link: the sequence state is
forgotten; ``refuse_restart`` for a replayed one: counted ``replayed_hello``). With a key the
nonce is authenticated, so a recorded HELLO cannot reset the window and re-open it to replays.
"""

from __future__ import annotations

from collections import Counter

from crl2rt.errors import ProtocolError
from crl2rt.protocol import wire

MISSING_WINDOW = 4096  # skipped sequence numbers remembered per stream, to recognise late ones
MAX_SESSIONS = 1024  # session nonces remembered per link


class Sender:
    """Numbers and frames outgoing datagrams of one stream."""

    def __init__(self, key: bytes | None = None) -> None:
        self.seq: dict[int, int] = {}
        self.key = key
        self.sent = 0

    def frame(self, msg_type: int, payload: bytes, now: float) -> bytes:
        seq = self.seq.get(msg_type, 0) + 1
        self.seq[msg_type] = seq
        self.sent += 1
        return wire.encode(msg_type, seq, now, payload, self.key)


class Receiver:
    """Checks incoming datagrams of one link and counts each by outcome."""

    def __init__(self, key: bytes | None = None, max_age: float | None = None,
                 late_ok: frozenset[int] = frozenset({wire.MsgType.WEIGHTS_CHUNK})) -> None:
        self.key = key
        self.late_ok = late_ok  # types whose late (skipped, then arriving) datagrams are still used
        self.max_age = max_age
        self.highest: dict[int, int] = {}  # per message type
        self.newest_time: dict[int, float] = {}
        self.received = 0
        self.rejected: Counter[str] = Counter()
        self.lost = 0  # sequence numbers skipped and not (yet) seen late
        self._missing: dict[int, set[int]] = {}
        self.sessions = 0  # peer restarts seen (a HELLO numbered 1 with a new session nonce)
        self.late_accepted = 0
        self.restart_candidate = False  # the datagram just accepted is a HELLO numbered 1 anew
        self.seen_sessions: set[int] = set()

    def accept(self, data: bytes | bytearray | memoryview) -> tuple[wire.Header, memoryview] | None:
        """The header and payload of a good, fresh datagram; None (counted) for any other."""
        try:
            header, payload = wire.decode(data, self.key)
        except ProtocolError as exc:
            self.rejected[exc.reason] += 1
            return None
        t = header.msg_type
        self.restart_candidate = False
        if t == wire.MsgType.HELLO and header.seq == 1 and self.highest.get(t, 0) > 0:
            self.restart_candidate = True  # a restart, or a replay: the nonce decides
            self.received += 1
            return header, payload
        last = self.highest.get(t, 0)
        if header.seq <= last:
            missing = self._missing.get(t)
            if missing is not None and header.seq in missing:  # late: no longer lost
                missing.discard(header.seq)
                self.lost -= 1
                if t in self.late_ok:  # order does not matter to these (weight chunks)
                    self.received += 1
                    self.late_accepted += 1
                    return header, payload
                self.rejected["reordered"] += 1
            else:
                self.rejected["duplicate"] += 1
            return None
        if self.max_age is not None and t in self.newest_time and (
                header.send_time < self.newest_time[t] - self.max_age):
            self.rejected["stale"] += 1
            return None
        gap = header.seq - last - 1
        if gap > 0:
            self.lost += gap
            missing = self._missing.setdefault(t, set())
            if len(missing) + gap <= MISSING_WINDOW:
                missing.update(range(last + 1, header.seq))
        self.highest[t] = header.seq
        self.newest_time[t] = max(header.send_time, self.newest_time.get(t, header.send_time))
        self.received += 1
        return header, payload

    def new_session(self) -> None:
        """The peer restarted: forget its sequence numbers (the counters stay)."""
        self.highest.clear()
        self.newest_time.clear()
        self._missing.clear()

    def note_session(self, nonce: int) -> bool:
        """Record the session nonce of an accepted HELLO; False if it was seen before."""
        if nonce in self.seen_sessions:
            return False
        if len(self.seen_sessions) >= MAX_SESSIONS:
            self.seen_sessions.pop()
        self.seen_sessions.add(nonce)
        return True

    def confirm_restart(self) -> None:
        """The restart candidate carried a new nonce: a new session, numbered from its HELLO."""
        self.new_session()
        self.sessions += 1
        self.highest[wire.MsgType.HELLO] = 1
        self.restart_candidate = False

    def refuse_restart(self, reason: str = "replayed_hello") -> None:
        self.restart_candidate = False
        self.reject(reason)

    def reject(self, reason: str) -> None:
        """Count a datagram that passed the framing but failed its message decoding."""
        self.received -= 1
        self.rejected[reason] += 1

    def counters(self) -> dict:
        return {"received": self.received, "rejected": sum(self.rejected.values()),
                "sessions": self.sessions, "late_accepted": self.late_accepted,
                "rejected_by_reason": dict(self.rejected), "lost": self.lost}
