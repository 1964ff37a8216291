"""The cloud role: the learner behind the wire, training while transitions stream in.

TRANSITIONS from the edge are unpacked into rows and observed by the learner (replay and
composer); updates are owed at ``runner.updates_per_step`` per row received and run in
slices of at most ``slice_s`` between socket polls, so the trainer never starves the link; a
backlog beyond ``max_backlog`` updates is dropped and counted (the trainer cannot keep up
with 2000 rows/s on a small CPU: the report says how far it fell behind). Every
``runner.publish_every`` updates the actor is exported and its chunks sent, but only once the
edge's heartbeat reports the previous version installed (or 2 s passed); the newest version
is re-sent every ``resend_s`` until the edge reports it. A
HEARTBEAT goes to the edge every ``heartbeat_s`` (its watchdog), and with ``checkpoint`` and
``checkpoint_every_s`` the learner is saved periodically, so a killed cloud restarts from it.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from crl2rt.config import Config
from crl2rt.errors import ProtocolError
from crl2rt.protocol import chunks, messages
from crl2rt.protocol.wire import MsgType
from crl2rt.runtime.peers import Peers


class CloudRole:
    def __init__(self, cfg: Config, peers: Peers, device: str | None = None,
                 chunk_size: int = 1024, slice_s: float = 0.005, max_backlog: float = 2000.0,
                 resend_s: float = 0.1, heartbeat_s: float = 0.01, checkpoint=None,
                 checkpoint_every_s: float = 0.0) -> None:
        from crl2rt.cloud.learner import Learner

        self.cfg, self.peers = cfg, peers
        self.learner = Learner(cfg, device)
        self.chunk_size, self.slice_s, self.max_backlog, self.resend_s = (
            chunk_size, slice_s, max_backlog, resend_s)
        self.layout = self.learner.replay.layout
        self.rows_in = 0
        self.due = 0.0
        self.dropped_updates = 0
        self.since_publish = 0
        self.edge_version = 0
        self._chunks: list[bytes] = []
        self._chunk_version = 0
        self._last_send = -math.inf
        self.heartbeat_s = heartbeat_s  # the edge's watchdog listens for these
        self._published_at = -math.inf
        self.max_version_age_s = 2.0
        self.edge_silent_s = 1.0  # no weight chunks into a silent edge (it re-sends once heard)
        self.checkpoint, self.checkpoint_every_s = checkpoint, checkpoint_every_s
        self.checkpoints_written = 0
        self._rows_at_start = 0

    def _on_transitions(self, link, payload) -> None:
        try:
            rows = messages.decode_transitions(payload, self.cfg.task.state_dim)
        except ProtocolError as exc:
            link.rx.reject(exc.reason)
            return
        for row in messages.unpack_rows(rows, self.layout):
            self.learner.observe(row)
        self.rows_in += len(rows)
        self.due += self.cfg.runner.updates_per_step * len(rows)
        if self.due > self.max_backlog:
            self.dropped_updates += int(self.due - self.max_backlog)
            self.due = self.max_backlog

    def _train(self, clock: Callable[[], float]) -> None:
        end = clock() + self.slice_s
        while self.due >= 1.0 and clock() < end:
            self.due -= 1.0
            if self.learner.update():
                self.since_publish += 1
        delivered = self.edge_version >= self._chunk_version
        overdue = clock() - self._published_at > self.max_version_age_s
        if self.since_publish >= self.cfg.runner.publish_every and (delivered or overdue):
            # never supersede a version the edge is still assembling (under loss it would
            # never complete one), unless the edge stays silent about it for too long
            self.since_publish = 0
            self._published_at = clock()
            blob, version = self.learner.export()
            self._chunks = chunks.split(blob, version, self.chunk_size)
            self._chunk_version = version
            self._last_send = -math.inf

    def _send_weights(self, now: float) -> None:
        edge = self.peers.links["edge"]
        if now - edge.last_heard > self.edge_silent_s:
            return  # the edge heartbeats every 100 ms: silent this long, it is not listening
        if (self._chunks and self.edge_version < self._chunk_version
                and now - self._last_send >= self.resend_s):
            self._last_send = now
            for c in self._chunks:
                self.peers.send("edge", MsgType.WEIGHTS_CHUNK, c, now)

    def run(self, clock: Callable[[], float], stop: Callable[[], bool], on_status=None) -> None:
        peers = self.peers
        last_status = last_beat = -math.inf
        self._rows_at_start = self.learner.counters.rows  # after any --resume
        last_checkpoint = clock()
        while not stop() and not peers.links["edge"].said_bye:
            now = clock()
            peers.say_hello(now)
            for link, header, payload in peers.poll(now):
                if header.msg_type == MsgType.TRANSITIONS:
                    self._on_transitions(link, payload)
                elif header.msg_type == MsgType.HEARTBEAT:
                    try:
                        version = messages.decode_cold(payload).get("weights_version", 0)
                    except ProtocolError as exc:
                        link.rx.reject(exc.reason)
                        continue
                    if isinstance(version, int):
                        self.edge_version = max(self.edge_version, version)
                else:
                    link.rx.reject("unexpected")
            if peers.ready("edge"):
                self._train(clock)
                now = clock()
                self._send_weights(now)
                if now - last_beat >= self.heartbeat_s:
                    last_beat = now
                    peers.send("edge", MsgType.HEARTBEAT, messages.encode_cold(
                        {"updates": self.learner.counters.updates}), now)
                if (self.checkpoint is not None and self.checkpoint_every_s > 0
                        and now - last_checkpoint >= self.checkpoint_every_s):
                    last_checkpoint = now
                    from crl2rt.cloud import checkpoint

                    checkpoint.save(self.learner, self.checkpoint)
                    self.checkpoints_written += 1
            if on_status is not None and now - last_status >= 1.0:
                last_status = now
                on_status(self.status())
            if self.due < 1.0:
                peers.wait(0.01, clock())
        peers.bye(clock())

    def status(self) -> dict:
        c = self.learner.counters
        return {"role": "cloud", "edge_ready": self.peers.links["edge"].ready,
                "rows": self.rows_in, "updates": c.updates,
                "published_version": self._chunk_version, "edge_version": self.edge_version,
                "dropped_updates": self.dropped_updates, "device": str(self.learner.device)}

    def report(self) -> dict:
        c = self.learner.counters
        return {**self.status(), "segments": c.segments, "branches": self.learner.branches(),
                "level_exponent": self.learner.composer.level_exponent,
                "trained_on": c.rows - self._rows_at_start,  # this process's rows (not a resumed
                # checkpoint's), each observed by the learner into its replay
                **self.peers.counters()}
