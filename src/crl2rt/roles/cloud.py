"""The cloud role core, sans-IO: the learner behind the wire, its update and publish cadence.

TRANSITIONS from the edge are unpacked into rows and observed by the learner (replay and
composer); ``runner.updates_per_step`` updates are owed per row received, and a backlog beyond
``max_backlog`` updates is dropped and counted (a trainer that cannot keep up with 2000 rows/s
says how far it fell behind). The driver runs the owed updates with ``train(n, now)`` while
``training_due``, when it likes (between polls, in slices it times). Once none is owed, the
newest batch is answered with a BATCH_ACK (its last step and the newest version published): the
edge in ``sync`` pacing waits for it, and sends the batch again when no answer comes; a repeat
of the last batch is answered and not learned from twice. Every ``runner.publish_every``
updates the actor is exported and its chunks sent, but only once the edge runs the previous
version (the newest version in its rows or its HEARTBEAT) or ``max_version_age_rows`` rows
came in since: under loss the edge would otherwise never complete one. A version that falls
due while only the newest batch's updates are owed waits for them and goes out just before the
answer (the edge in ``sync`` installs nothing before the answer: its weights in flight are
then the wire's time, and the version has the batch's updates); one that falls due further
behind goes out at once. The publish and the answer take a ``train`` call of their own, so the
time they are sent at is the driver's ``now`` after the last update, not before it. The newest
version is re-sent every ``resend_s`` until the edge runs it, never into an edge silent for
``edge_silent_s``. A HEARTBEAT goes to the edge every ``heartbeat_s`` (its watchdog). The
edge's BYE ends it.
"""

from __future__ import annotations

import math

import numpy as np

from crl2rt.config import Config
from crl2rt.errors import ProtocolError
from crl2rt.protocol import chunks, messages
from crl2rt.protocol.wire import MsgType
from crl2rt.roles.core import RoleCore, earliest
from crl2rt.roles.links import Links


class CloudCore(RoleCore):
    """The learner behind ``links`` (one peer, "edge"); ``learner`` from cloud/learner.py."""

    def __init__(self, cfg: Config, links: Links, learner, *, chunk_size: int = 1024,
                 max_backlog: float = 2000.0, resend_s: float = 0.1, heartbeat_s: float = 0.01,
                 edge_silent_s: float = 1.0, max_version_age_rows: int = 4000) -> None:
        self.cfg, self.links, self.learner = cfg, links, learner
        self.chunk_size, self.max_backlog, self.resend_s = chunk_size, max_backlog, resend_s
        self.heartbeat_s, self.edge_silent_s = heartbeat_s, edge_silent_s
        self.max_version_age_rows = max_version_age_rows
        self.utd, self.publish_every = cfg.runner.updates_per_step, cfg.runner.publish_every
        self.layout = learner.replay.layout
        self.rows_in = 0
        self.rows_at_start = learner.counters.rows  # after any resume
        self.due = 0.0
        self.dropped_updates = 0
        self.since_publish = 0
        self.edge_version = 0
        self._chunks: list[bytes] = []
        self.published_version = 0
        self._rows_at_publish = 0
        self._last_send = self._last_beat = -math.inf
        self._ack_owed = -1  # the last step of the newest batch not yet answered
        self._batch_updates = 0.0  # the updates the newest batch owed
        self._settle = False  # updates ran and none is owed: publish and answer in the next call
        self._last_steps = np.zeros(0, np.uint64)  # the steps of the last batch learned from
        self.repeated_batches = 0  # batches the edge sent again (answered, not learned twice)
        self.acks = 0
        self.finished = False

    @property
    def training_due(self) -> bool:
        """Updates are owed, or the publish and answer that follow them."""
        return self.due >= 1.0 or self._settle

    # -- driver interface -------------------------------------------------------------------
    def get_timer(self) -> float | None:
        if self.finished:
            return None
        times = [self.links.hello_timer(), self.links.next_due()]
        if self.links.ready("edge"):
            times.append(self._last_beat + self.heartbeat_s)
            if self._chunks and self.edge_version < self.published_version:
                times.append(self._last_send + self.resend_s)
        return earliest(*times)

    def handle_timer(self, now: float) -> None:
        if self.finished:
            return
        self._take_due(now)
        self.links.say_hello(now)
        if self.links.ready("edge"):
            if now - self._last_beat >= self.heartbeat_s:
                self._last_beat = now
                self.links.send("edge", MsgType.HEARTBEAT, messages.encode_cold(
                    {"updates": self.learner.counters.updates}), now)
            if now - self._last_send >= self.resend_s:
                self._send_weights(now)
        self._after(now)

    def train(self, n: int, now: float) -> int:
        """Up to ``n`` of the owed updates, the number run; a call that runs none publishes if
        a version fell due and answers the batch. A version falling due further behind than
        the newest batch ends the call, to go out at the start of the next."""
        if self._publish_or_answer(now):
            return 0
        ran = 0
        learner = self.learner
        while ran < n and self.due >= 1.0:
            self.due -= 1.0
            ran += 1
            if learner.update():
                self.since_publish += 1
                if self.since_publish >= self.publish_every and self.due > self._batch_updates:
                    break
        self._settle = self.due < 1.0
        return ran

    def _publish_or_answer(self, now: float) -> bool:
        """A version that fell due (see the module's docstring); the answer if no update is
        owed (True)."""
        if self.since_publish >= self.publish_every and (
                self.due < 1.0 or self.due > self._batch_updates):
            self._maybe_publish(now)
        if self.due >= 1.0:
            return False
        self._settle = False
        self._answer(now)
        return True

    def stop(self, now: float) -> None:
        if not self.finished:
            self.finished = True
            self.links.bye(now)

    def _after(self, now: float) -> None:
        if not self.finished and self.links.links["edge"].said_bye:
            self.stop(now)

    # -- messages ---------------------------------------------------------------------------
    def _on_message(self, link, header, payload, now: float) -> None:
        msg_type = header.msg_type
        if msg_type == MsgType.TRANSITIONS:
            self._on_transitions(link, payload, now)
        elif msg_type == MsgType.HEARTBEAT:
            try:
                version = messages.heartbeat_version(messages.decode_cold(payload))
            except ProtocolError as exc:
                link.rx.reject(exc.reason)
                return
            self._edge_runs(version)
        else:
            link.rx.reject("unexpected")

    def _on_transitions(self, link, payload, now: float) -> None:
        try:
            rows = messages.decode_transitions(payload, self.cfg.task.state_dim)
        except ProtocolError as exc:
            link.rx.reject(exc.reason)
            return
        n = len(rows)
        if n and np.array_equal(rows["step"], self._last_steps):  # the edge sent it again
            self.repeated_batches += 1
            self._ack_owed = max(self._ack_owed, int(rows["step"][-1]))
            self._publish_or_answer(now)
            return
        self._last_steps = rows["step"].copy()
        for row in messages.unpack_rows(rows, self.layout):
            self.learner.observe(row)
        self.rows_in += n
        if n:
            self._edge_runs(int(np.max(rows["version"])))
            self._ack_owed = max(self._ack_owed, int(rows["step"][-1]))
        self._batch_updates = self.utd * n
        self.due += self._batch_updates
        if self.due > self.max_backlog:
            self.dropped_updates += int(self.due - self.max_backlog)
            self.due = self.max_backlog
        self._publish_or_answer(now)

    def _edge_runs(self, version: int) -> None:
        """The edge says it runs ``version``: believed up to the newest version published (an
        edge claiming more would stop the re-sends of one it may never have got)."""
        self.edge_version = max(self.edge_version, min(version, self.published_version))

    def _answer(self, now: float) -> None:
        if self._ack_owed >= 0:
            self.links.send("edge", MsgType.BATCH_ACK,
                            messages.encode_batch_ack(self._ack_owed, self.published_version), now)
            self._ack_owed = -1
            self.acks += 1

    # -- weights ----------------------------------------------------------------------------
    def _maybe_publish(self, now: float) -> None:
        # never supersede a version the edge is still assembling (under loss it would never
        # complete one), unless the edge stays silent about it for too long
        delivered = self.edge_version >= self.published_version
        overdue = self.rows_in - self._rows_at_publish > self.max_version_age_rows
        if not (delivered or overdue):
            return
        self.since_publish = 0
        self._rows_at_publish = self.rows_in
        blob, version = self.learner.export()
        self._chunks = chunks.split(blob, version, self.chunk_size)
        self.published_version = version
        self._last_send = -math.inf
        self._send_weights(now)

    def _send_weights(self, now: float) -> None:
        edge = self.links.links["edge"]
        if now - edge.last_heard > self.edge_silent_s:
            self._last_send = now  # tried again in resend_s: no timer left in the past to spin on
            return  # silent this long, the edge is not listening (sent again once it is heard)
        if self._chunks and self.edge_version < self.published_version:
            self._last_send = now
            for c in self._chunks:
                self.links.send("edge", MsgType.WEIGHTS_CHUNK, c, now)

    # -- reports ----------------------------------------------------------------------------
    def status(self, now: float) -> dict:
        c = self.learner.counters
        return {"role": "cloud", "edge_ready": self.links.links["edge"].ready,
                "rows": self.rows_in, "updates": c.updates,
                "published_version": self.published_version, "edge_version": self.edge_version,
                "dropped_updates": self.dropped_updates, "device": str(self.learner.device)}

    def report(self, now: float) -> dict:
        c = self.learner.counters
        return {**self.status(now), "segments": c.segments, "branches": self.learner.branches(),
                "level_exponent": self.learner.composer.level_exponent, "acks": self.acks,
                "repeated_batches": self.repeated_batches,
                "trained_on": c.rows - self.rows_at_start,  # this process's rows (not a resumed
                # checkpoint's), each observed by the learner into its replay
                **self.links.counters()}
