"""The edge role core, sans-IO: the edge node behind the wire.

Per SENSOR from the plant: decode, the plant's life (edge/lives.py: after damage each reading
is answered with a reset request until a new life shows), the action the plant applied over
the step before (``take_applied``, which may amend the last row), ``EdgeNode.step``, the
ACTION back (flagged reset after a damage event), then the row into the current TRANSITIONS
batch (sent once full and the next row has arrived, edge/batch.py). A repeated reading of the
last step gets the same ACTION again and makes no row; an older one gets nothing.
``sync`` pacing: the ACTION of a reading that closed a batch is held until the cloud's
BATCH_ACK for that batch, which comes once the cloud has done the updates it owes for it, after
any weight chunks it published; so every role's input sequence is fixed by the seed. Readings
that arrive while an ACTION is held are dropped (counted: the plant re-sends). Without an
answer after ``hold_resend_s`` the batch is sent again (the batch or its answer was lost: the
cloud answers a repeat without learning from it twice); after ``hold_timeout_s`` the hold ends
(counted).
Between steps: weight chunks are reassembled and offered to the node (validated there,
installed in its next classical slot). Watchdogs: the cloud silent for ``cloud_timeout_s``, or
(not in sync) the installed weights older than ``weights_max_age_s`` with nothing newer in:
classical only, counted by reason, until the cloud is heard again and fresh weights are in.
Not in sync, a HEARTBEAT with the installed version goes to the cloud every ``heartbeat_s``
(in sync the rows' versions say it). In lockstep and sync a plant silent for
``peer_timeout_s`` after it was first heard ends the run (``failure``). The plant's BYE ends it;
a plant that restarts (a new session on its link) starts a new run here, from its step 0.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from crl2rt.config import Config
from crl2rt.edge import lives
from crl2rt.edge.batch import RowBatch
from crl2rt.edge.node import EdgeNode
from crl2rt.edge.telemetry import NONE, StageTelemetry
from crl2rt.errors import ProtocolError, WeightBlobError
from crl2rt.protocol import chunks, messages
from crl2rt.protocol import rows as tr
from crl2rt.protocol.wire import MsgType
from crl2rt.roles.core import RoleCore, earliest
from crl2rt.roles.links import Links
from crl2rt.roles.pacing import check_pacing
from crl2rt.roles.steplog import StepLog

MODE_CODES = messages.MODE_CODES
STAGES = ("sensor_unpack", "action_pack", "send", "transition_pack", "total")


@dataclass
class Hold:
    """sync: the ACTION held, the last step of the batch it waits on, since when, last re-send."""

    action: bytes
    step: int
    since: float
    resent_at: float


class EdgeCore(RoleCore):
    """The edge behind ``links`` (peers "plant" and, unless classical only, "cloud")."""

    def __init__(self, cfg: Config, links: Links, pacing: str = "lockstep", *,
                 classical_only: bool = False, log_steps: int = 2_000_000,
                 heartbeat_s: float = 0.1, cloud_timeout_s: float | None = None,
                 weights_max_age_s: float = 10.0, hold_timeout_s: float = 2.0,
                 hold_resend_s: float = 0.2,
                 peer_timeout_s: float = 10.0, clock_ns: Callable[[], int] | None = None) -> None:
        self.cfg, self.links, self.pacing = cfg, links, check_pacing(pacing)
        self.sync = pacing == "sync"
        self.clock_ns = clock_ns  # stage timing only (telemetry); None: not timed
        self.node = EdgeNode(cfg, classical_only=classical_only, timer=clock_ns)
        self.node.warm_up()  # compile the kernels now, not on the first control step
        self.classical_only = classical_only
        self.has_cloud = "cloud" in links.links
        self.batch = RowBatch(self.node.layout)
        self.reassembler = chunks.Reassembler()
        self.lives = lives.Lives(cfg.sim.dt)
        self.log = StepLog(log_steps)
        self.heartbeat_s = heartbeat_s
        self.cloud_timeout_s = cloud_timeout_s if cloud_timeout_s is not None else (
            1.0 if self.sync else 0.04)
        self.weights_max_age_s = 0.0 if self.sync else weights_max_age_s
        self.hold_timeout_s, self.peer_timeout_s = hold_timeout_s, peer_timeout_s
        self.phi = np.zeros(4)
        self.cloud_silent = self.weights_stale = False
        self.cloud_silent_events = self.stale_weights_events = 0
        self.cloud_events: list[dict] = []
        self._installs_seen, self._installed_at = 0, -math.inf
        self._heard_step = 0
        self._last_beat = -math.inf
        self._last_action: tuple[int, bytes] = (-1, b"")  # re-sent for a repeated reading
        self._held: Hold | None = None  # sync: the ACTION waiting for the cloud's answer
        self._batch = b""  # the last TRANSITIONS payload sent (re-sent while a hold waits)
        self.hold_resend_s = hold_resend_s
        self.sync_counts = {"held": 0, "acks": 0, "hold_timeouts": 0, "readings_while_held": 0,
                            "batch_resends": 0}
        self.transitions_sent = 0
        self.rows = {"made": 0, "unsent": 0}
        self.rejected_blobs: dict[str, int] = {}
        self.finished = False
        self.failure: str | None = None
        self.interval_max_ns = 0
        self._answered = False
        self._plant_sessions = 0  # the plant link's restarts seen (a new run starts at step 0)
        self.plant_restarts = 0
        # weights in flight: the version offered last and when the cloud sent it; installs seen
        self._offered: tuple[int, float] | None = None
        self._installs_counted = 0
        self.in_flight = StageTelemetry(("weights_in_flight",))
        idx = self.node.telemetry.index
        self._st = {k: idx[k] for k in STAGES}

    # -- driver interface -------------------------------------------------------------------
    def get_timer(self) -> float | None:
        if self.finished:
            return None
        times = [self.links.hello_timer(), self.links.next_due()]
        plant = self.links.links["plant"]
        if plant.ready and self.pacing != "realtime":
            times.append(plant.last_heard + self.peer_timeout_s)
        if self._held is not None:
            times.append(min(self._held.since + self.hold_timeout_s,
                             self._held.resent_at + self.hold_resend_s))
        if self.has_cloud and self.links.links["cloud"].ready:
            cloud = self.links.links["cloud"]
            if not self.cloud_silent:
                times.append(cloud.last_heard + self.cloud_timeout_s)
            if not self.sync:
                times.append(self._last_beat + self.heartbeat_s)
            if self.weights_max_age_s > 0 and self.node.version > 0 and not self.weights_stale:
                times.append(self._installed_at + self.weights_max_age_s)
        return earliest(*times)

    def handle_timer(self, now: float) -> None:
        if self.finished:
            return
        self._take_due(now)
        self.links.say_hello(now)
        held = self._held
        if held is not None and now - held.since >= self.hold_timeout_s:
            self.sync_counts["hold_timeouts"] += 1
            self._release(now)
        elif held is not None and now - held.resent_at >= self.hold_resend_s:
            held.resent_at = now  # the batch or its answer may be lost: the cloud answers again
            self.links.send("cloud", MsgType.TRANSITIONS, self._batch, now)
            self.sync_counts["batch_resends"] += 1
        plant = self.links.links["plant"]
        if (plant.ready and self.pacing != "realtime"
                and now - plant.last_heard > self.peer_timeout_s):
            self.failure = (f"the plant has been silent for {self.peer_timeout_s:g} s "
                            f"(after {self.node.counters.steps} steps; --peer-timeout-s sets how long)")
            self.stop(now)
            return
        if self.has_cloud and self.links.links["cloud"].ready:
            self._watch_cloud(now)
            if not self.sync and now - self._last_beat >= self.heartbeat_s:
                self._last_beat = now
                self.links.send("cloud", MsgType.HEARTBEAT, messages.encode_cold(
                    {"weights_version": self.node.version}), now)
        self._after(now)

    def stop(self, now: float) -> None:
        """End: the held ACTION and the rows still batched go out, BYE to the peers."""
        if self.finished:
            return
        if self._held is not None:
            self._release(now)
        self._flush(now)
        self.finished = True
        self.links.bye(now, self.failure or "stop")

    def _after(self, now: float) -> None:
        if not self.finished and self.links.links["plant"].said_bye:
            self.stop(now)

    # -- messages ---------------------------------------------------------------------------
    def _on_message(self, link, header, payload, now: float) -> None:
        msg_type = header.msg_type
        if link.role == "cloud":
            self._heard_step = self.node.counters.steps  # for the watchdog's record
            if self.cloud_silent:
                self._watch_cloud(now)
        if msg_type == MsgType.SENSOR and link.role == "plant":
            if link.rx.sessions != self._plant_sessions:  # the plant restarted: a new run
                self._plant_sessions = link.rx.sessions
                self.lives = lives.Lives(self.cfg.sim.dt)
                self._last_action = (-1, b"")
                self.plant_restarts += 1
            self._on_sensor(link, payload, now)
        elif msg_type == MsgType.WEIGHTS_CHUNK and link.role == "cloud":
            self._on_chunk(link, payload, header.send_time)
        elif msg_type == MsgType.BATCH_ACK and link.role == "cloud":
            self._on_ack(link, payload, now)
        elif msg_type not in (MsgType.HEARTBEAT, MsgType.STATS):
            link.rx.reject("unexpected")

    def _on_sensor(self, link, payload, now: float) -> None:
        self._answered = True  # the driver times this reading's path (record_path)
        if self._held is not None:  # sync: an ACTION waits for the cloud's answer
            self.sync_counts["readings_while_held"] += 1
            self._answered = False
            return
        clock_ns = self.clock_ns
        t0 = clock_ns() if clock_ns else 0
        try:
            step, life_time, phi, applied = messages.decode_sensor(payload)
        except ProtocolError as exc:
            link.rx.reject(exc.reason)
            return
        self.phi[:] = phi
        node = self.node
        verdict = self.lives.reading(step, life_time)
        if verdict == lives.AWAIT:  # damage, and the plant has not reset yet: ask again
            self.links.send("plant", MsgType.ACTION, messages.encode_reset_request(
                step, node.version, MODE_CODES[node.mode]), now)
            return
        if verdict == lives.START:
            node.reset(self.phi, step)  # a (new) life starts at this reading
        code = node.take_applied(step, applied)
        if code > 0:  # the plant held an older action over the last step
            self.batch.amend_last(node.amended_step, code, node.amended_action)
        t1 = clock_ns() if clock_ns else 0
        steps_before = node.counters.steps
        action = node.step(step, self.phi, now)
        if node.counters.steps == steps_before:  # a repeated or reordered reading: no row
            if step == self._last_action[0]:
                self.links.send("plant", MsgType.ACTION, self._last_action[1], now)
            return
        row = node.transition
        damage = bool(row[tr.DAMAGE])
        self._note_install(now)
        t2 = clock_ns() if clock_ns else 0
        data = messages.encode_action(step, node.version, MODE_CODES[node.mode], int(row[tr.SOURCE]),
                                      action.tolist(), messages.ACTION_RESET if damage else 0)
        self._last_action = (step, data)
        t3 = clock_ns() if clock_ns else 0
        if not self.sync:
            self.links.send("plant", MsgType.ACTION, data, now)
        closed = self._add_row(row, damage, now)
        if self.sync:
            if closed >= 0 and not self.cloud_silent:
                self._held = Hold(data, closed, now, now)
                self.sync_counts["held"] += 1
            else:
                self.links.send("plant", MsgType.ACTION, data, now)
        if clock_ns:
            self._time_stages(t0, t1, t2, t3, clock_ns())

    def _add_row(self, row: np.ndarray, damage: bool, now: float) -> int:
        """The row into the batch; the last step of the batch it closed and sent, else -1."""
        if damage:
            self.lives.damaged()
        self.rows["made"] += 1
        closed = -1
        if self.batch.full:
            closed = self._flush(now)
        self.batch.add(row)
        self.log.add(row)
        if damage:
            self.log.damage(row, self.node.counters.steps, self.cloud_silent,
                            self.node.counters.shielded)
        return closed

    def _flush(self, now: float) -> int:
        """The batch to the cloud; the last step it carried, or -1 if nothing went."""
        last = self.batch.last_step
        taken = self.batch.take()
        if taken is None:
            return -1
        payload, n = taken
        if self.has_cloud and self.links.links["cloud"].ready:
            self.links.send("cloud", MsgType.TRANSITIONS, payload, now)
            self._batch = payload
            self.transitions_sent += n
            return last
        self.rows["unsent"] += n  # no cloud (yet): counted, not silently gone
        return -1

    def _on_ack(self, link, payload, now: float) -> None:
        try:
            step, _version = messages.decode_batch_ack(payload)
        except ProtocolError as exc:
            link.rx.reject(exc.reason)
            return
        self.sync_counts["acks"] += 1
        if self._held is not None and step >= self._held.step:
            self._release(now)

    def _release(self, now: float) -> None:
        data = self._held.action
        self._held = None
        self.links.send("plant", MsgType.ACTION, data, now)

    def _on_chunk(self, link, payload, sent_at: float) -> None:
        try:
            done = self.reassembler.add(payload)
        except ProtocolError as exc:
            link.rx.reject(exc.reason)
            return
        if done is None:
            return
        version, blob = done
        try:
            self.node.offer_weights(blob, version)
        except WeightBlobError as exc:
            key = str(exc).split(":")[0][:40]
            self.rejected_blobs[key] = self.rejected_blobs.get(key, 0) + 1
            return
        self._offered = (version, sent_at)  # the send time of its last chunk (the cloud's clock)

    def _note_install(self, now: float) -> None:
        """Weights in flight: from the cloud's send of a version to its install here."""
        installs = self.node.counters.installs
        if installs == self._installs_counted:
            return
        self._installs_counted = installs
        if self._offered is not None and self._offered[0] == self.node.version:
            if now >= self._offered[1]:
                self.in_flight.record(0, now - self._offered[1])
            self._offered = None

    def _time_stages(self, t0: int, t1: int, t2: int, t3: int, t4: int) -> None:
        pending, st = self.node.telemetry.pending, self._st  # binned at the next step
        pending[st["sensor_unpack"]] = t1 - t0
        pending[st["action_pack"]] = t3 - t2
        pending[st["transition_pack"]] = t4 - t3

    def record_path(self, received_ns: int, handled_ns: int, sent_ns: int) -> None:
        """The driver's times for one reading: bytes in hand, handled, its datagrams sent."""
        if not self._answered:
            return
        self._answered = False
        tel, st = self.node.telemetry, self._st
        pending = tel.pending
        if pending[st["total"]] != NONE:  # the last reading took no step (no flush): bin it
            tel.flush()
        pending[st["send"]] = sent_ns - handled_ns
        pending[st["total"]] = sent_ns - received_ns
        self.interval_max_ns = max(self.interval_max_ns, sent_ns - received_ns)

    # -- watchdogs --------------------------------------------------------------------------
    def _watch_cloud(self, now: float) -> None:
        cloud = self.links.links["cloud"]
        silent = cloud.ready and now - cloud.last_heard > self.cloud_timeout_s
        node = self.node
        if node.counters.installs != self._installs_seen:
            self._installs_seen, self._installed_at = node.counters.installs, now
        stale = (self.weights_max_age_s > 0 and node.version > 0
                 and now - self._installed_at > self.weights_max_age_s)
        if silent == self.cloud_silent and stale == self.weights_stale:
            return
        # the control step of the change, and control steps since the cloud's last datagram
        event = {"silent": silent, "stale_weights": stale, "step": node.counters.steps}
        if silent and not self.cloud_silent:
            self.cloud_silent_events += 1
            event["steps_since_heard"] = node.counters.steps - self._heard_step
            if self._held is not None:
                self._release(now)
        if stale and not self.weights_stale:
            self.stale_weights_events += 1
            event["weights_age_s"] = now - self._installed_at
        self.cloud_silent, self.weights_stale = silent, stale
        self.cloud_events.append(event)
        node.force_classical(silent or stale or self.classical_only)

    # -- reports ----------------------------------------------------------------------------
    def status(self, now: float) -> dict:
        """The live figures; ``total_max_us_interval``: the slowest path since the last call."""
        cloud = self.links.links.get("cloud")
        slowest, self.interval_max_ns = self.interval_max_ns, 0
        c = self.node.counters
        return {"role": "edge", "pacing": self.pacing, "steps": c.steps, "mode": self.node.mode,
                "cloud_silent_events": self.cloud_silent_events,
                "stale_weights_events": self.stale_weights_events, "weights_stale": self.weights_stale,
                "plant_ready": self.links.links["plant"].ready,
                "cloud_ready": bool(cloud and cloud.ready),
                "weight_version": self.node.version, "cloud_silent": self.cloud_silent,
                "recent_cost": self.log.recent_cost(), "actor_steps": c.actor,
                "classical_steps": c.classical, "total_max_us_interval": slowest / 1e3}

    def report(self, now: float) -> dict:
        tel = self.node.telemetry
        return {**self.status(now), "edge": self.node.report(), "cloud_events": self.cloud_events,
                "damage_events": self.log.damage_events, "failure": self.failure,
                "lives": {"started": self.lives.lives, "reset_asked_again": self.lives.awaited},
                "plant_restarts": self.plant_restarts,
                "total_histogram": tel.histogram(tel.index["total"]),
                "transitions_sent": self.transitions_sent, "sync": dict(self.sync_counts),
                "weights_in_flight_us": self.in_flight.summary()["weights_in_flight"],
                "rows": {**self.rows, "amended": self.batch.amended, "dropped": self.batch.dropped,
                         "not_logged": self.log.overflow},
                "weights": {"superseded": self.reassembler.superseded,
                            "chunk_rejects": dict(self.reassembler.rejected),
                            "blob_rejects": self.rejected_blobs},
                **self.links.counters()}
