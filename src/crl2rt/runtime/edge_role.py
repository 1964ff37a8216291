"""The edge role: the edge node behind the wire.

Per SENSOR from the plant: unpack, the action the plant applied over the step before it
given to the node (``take_applied``: after a missed deadline the held action, which also
amends the last row), ``EdgeNode.step``, ACTION back (flagged reset after a damage event),
then the transition row packed into the current TRANSITIONS batch (sent to the cloud once
full and the next row has arrived, edge/batch.py). Between steps: weight chunks from the cloud
are reassembled and offered to the node (validated there, installed in its next classical
slot), and a HEARTBEAT carrying the installed version goes to the cloud every ``heartbeat_s``.
All per-stage times go into the node's telemetry. The cloud (which heartbeats every 10 ms)
silent for ``cloud_timeout_s`` (40 ms, 80 control cycles, after it was first heard), or the
installed weights older than ``weights_max_age_s`` (10 s) with no newer version in: classical
only, said in the status and counted by reason, until the cloud is heard again and fresh
weights are installed. The plant needs no cloud to be controlled. Each damage event is reported
with its step, the weight version, the source of that step and how many of the steps before it
the actor had.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from crl2rt.config import Config
from crl2rt.edge import lives
from crl2rt.edge.batch import RowBatch
from crl2rt.edge.hygiene import realtime_loop
from crl2rt.edge.node import EdgeNode
from crl2rt.errors import ProtocolError, WeightBlobError
from crl2rt.protocol import chunks, messages
from crl2rt.protocol import rows as tr
from crl2rt.protocol.wire import MsgType
from crl2rt.runtime.peers import Peers

MODE_CODES = messages.MODE_CODES
MAX_EVENTS = 100
RECENT = 400  # control steps before a damage event whose sources are counted in its record


class EdgeRole:
    def __init__(self, cfg: Config, peers: Peers, controller: str | None = None,
                 classical_only: bool = False, log_steps: int = 2_000_000,
                 heartbeat_s: float = 0.1, cloud_timeout_s: float = 0.04, spin: bool = False,
                 weights_max_age_s: float = 10.0) -> None:
        self.cfg, self.peers = cfg, peers
        self.spin = spin  # busy-poll the socket: lowest latency, one core fully used
        self.node = EdgeNode(cfg, controller=controller, classical_only=classical_only,
                             timer=time.perf_counter_ns)
        self.node.warm_up()  # compile the kernels now, not on the first control step
        self.classical_only = classical_only
        self.layout = self.node.layout
        self.batch = RowBatch(self.layout)
        self.reassembler = chunks.Reassembler()
        self.heartbeat_s, self.cloud_timeout_s = heartbeat_s, cloud_timeout_s
        self.phi = np.zeros(4)
        self.lives = lives.Lives(cfg.sim.dt)
        self.cloud_silent = False
        self.cloud_silent_events = 0
        self.weights_max_age_s = weights_max_age_s
        self.weights_stale = False
        self.stale_weights_events = 0
        self._installs_seen = 0
        self._installed_at = -math.inf
        self.cloud_events: list[dict] = []
        self.damage_events: list[dict] = []  # the first MAX_EVENTS, to see what led to each
        self._heard_step = 0
        n = log_steps
        self.log_cost, self.log_source = np.zeros(n, np.float32), np.zeros(n, np.int8)
        self.log_version = np.zeros(n, np.int32)
        self.logged = 0
        self.transitions_sent = 0
        self._interval_max_ns = 0
        self.rows = {"made": 0, "unsent": 0}
        self.rejected_blobs: dict[str, int] = {}
        idx = self.node.telemetry.index
        self._st = {k: idx[k] for k in ("sensor_unpack", "action_pack", "send", "transition_pack",
                                        "total")}

    # -- per SENSOR -------------------------------------------------------------------------
    def _on_sensor(self, link, payload, now: float, clock_ns) -> None:
        tel, st = self.node.telemetry, self._st
        t0 = clock_ns()
        try:
            step, life_time, phi, applied = messages.decode_sensor(payload)
        except ProtocolError as exc:
            link.rx.reject(exc.reason)
            return
        self.phi[:] = phi
        node = self.node
        verdict = self.lives.reading(step, life_time)
        if verdict == lives.AWAIT:  # damage, and the plant has not reset yet: ask again
            self.peers.send("plant", MsgType.ACTION, messages.encode_reset_request(
                step, node.version, MODE_CODES[node.mode]), now)
            return
        if verdict == lives.START:
            node.reset(self.phi, step)  # a (new) life starts at this reading
        code = node.take_applied(step, applied)
        if code > 0:  # the plant held an older action over the last step
            self.batch.amend_last(node.amended_step, code, node.amended_action)
        t1 = clock_ns()
        steps_before = node.counters.steps
        action = node.step(step, self.phi, now)
        fresh = node.counters.steps != steps_before  # not a repeated or reordered reading
        row = node.transition
        damage = bool(row[tr.DAMAGE])
        t2 = clock_ns()
        data = messages.encode_action(step, node.version, MODE_CODES[node.mode], int(row[tr.SOURCE]),
                                      action, messages.ACTION_RESET if damage else 0)
        t3 = clock_ns()
        self.peers.send("plant", MsgType.ACTION, data, now)
        t4 = clock_ns()
        if fresh:  # a repeated SENSOR gets the last ACTION again, and no second row
            if damage:
                self.lives.damaged()
                if len(self.damage_events) < MAX_EVENTS:
                    self._record_damage(step, row)
            self.rows["made"] += 1
            if self.batch.full:
                self._flush(now)
            self.batch.add(row)
            if self.logged < len(self.log_cost):
                i = self.logged
                self.log_cost[i], self.log_source[i] = row[tr.COST], row[tr.SOURCE]
                self.log_version[i] = row[tr.VERSION]
                self.logged += 1
        t5 = clock_ns()
        tel.record(st["sensor_unpack"], (t1 - t0) * 1e-9)
        tel.record(st["action_pack"], (t3 - t2) * 1e-9)
        tel.record(st["send"], (t4 - t3) * 1e-9)
        tel.record(st["transition_pack"], (t5 - t4) * 1e-9)
        tel.record(st["total"], (t4 - t0) * 1e-9)
        if t4 - t0 > self._interval_max_ns:
            self._interval_max_ns = t4 - t0

    def _record_damage(self, step: int, row: np.ndarray) -> None:
        n = self.logged
        recent = self.log_source[max(0, n - RECENT) : n]
        self.damage_events.append({
            "step": step, "control_step": self.node.counters.steps, "version": self.node.version,
            "source": int(row[tr.SOURCE]), "cloud_silent": self.cloud_silent,
            f"actor_steps_of_last_{RECENT}": int((recent == tr.SOURCE_ACTOR).sum()),
            "shielded_so_far": self.node.counters.shielded})

    def _flush(self, now: float) -> None:
        taken = self.batch.take()
        if taken is None:
            return
        payload, n = taken
        if "cloud" in self.peers.links and self.peers.links["cloud"].ready:
            self.peers.send("cloud", MsgType.TRANSITIONS, payload, now)
            self.transitions_sent += n
        else:
            self.rows["unsent"] += n  # no cloud (yet): counted, not silently gone

    # -- between steps ----------------------------------------------------------------------
    def _on_chunk(self, link, payload) -> None:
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

    def run(self, clock: Callable[[], float], stop: Callable[[], bool], on_status=None) -> None:
        peers = self.peers
        clock_ns = time.perf_counter_ns
        has_cloud = "cloud" in peers.links
        last_beat = last_status = -math.inf
        with realtime_loop(self.cfg.edge.gc_freeze):
            while not stop() and not peers.links["plant"].said_bye:
                now = clock()
                peers.say_hello(now)
                for link, header, payload in peers.poll(now):
                    t = header.msg_type
                    if link.role == "cloud":
                        self._heard_step = self.node.counters.steps  # for the watchdog's record
                    if t == MsgType.SENSOR and link.role == "plant":
                        self._on_sensor(link, payload, clock(), clock_ns)
                    elif t == MsgType.WEIGHTS_CHUNK and link.role == "cloud":
                        self._on_chunk(link, payload)
                    elif t not in (MsgType.HEARTBEAT, MsgType.STATS):
                        link.rx.reject("unexpected")
                if has_cloud:
                    self._watch_cloud(now)
                    if now - last_beat >= self.heartbeat_s and peers.links["cloud"].ready:
                        last_beat = now
                        peers.send("cloud", MsgType.HEARTBEAT, messages.encode_cold(
                            {"weights_version": self.node.version}), now)
                if on_status is not None and now - last_status >= 1.0:
                    last_status = now
                    on_status({**self.status(), "total_max_us_interval": self._interval_max_ns / 1e3})
                    self._interval_max_ns = 0  # the slowest step since the last status line
                if not self.spin:
                    peers.wait(0.01, clock())
            self._flush(clock())
        peers.bye(clock())

    def _watch_cloud(self, now: float) -> None:
        cloud = self.peers.links["cloud"]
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
        if stale and not self.weights_stale:
            self.stale_weights_events += 1
            event["weights_age_s"] = now - self._installed_at
        self.cloud_silent, self.weights_stale = silent, stale
        self.cloud_events.append(event)
        node.force_classical(silent or stale or self.classical_only)

    def status(self) -> dict:
        n = self.logged
        recent = self.log_cost[max(0, n - 2000) : n]
        cloud = self.peers.links.get("cloud")
        return {"role": "edge", "steps": self.node.counters.steps, "mode": self.node.mode,
                "cloud_silent_events": self.cloud_silent_events,
                "stale_weights_events": self.stale_weights_events, "weights_stale": self.weights_stale,
                "plant_ready": self.peers.links["plant"].ready,
                "cloud_ready": bool(cloud and cloud.ready),
                "weight_version": self.node.version, "cloud_silent": self.cloud_silent,
                "recent_cost": float(recent.mean()) if len(recent) else None,
                "actor_steps": self.node.counters.actor, "classical_steps": self.node.counters.classical}

    def report(self) -> dict:
        tel = self.node.telemetry
        return {**self.status(), "edge": self.node.report(), "cloud_events": self.cloud_events,
                "damage_events": self.damage_events,
                "lives": {"started": self.lives.lives, "reset_asked_again": self.lives.awaited},
                "total_histogram": tel.histogram(tel.index["total"]),
                "transitions_sent": self.transitions_sent,
                "rows": {**self.rows, "amended": self.batch.amended, "dropped": self.batch.dropped},
                "weights": {"superseded": self.reassembler.superseded,
                            "chunk_rejects": dict(self.reassembler.rejected),
                            "blob_rejects": self.rejected_blobs},
                **self.peers.counters()}

    def save_log(self, path) -> None:
        n = self.logged
        np.savez_compressed(path, cost=self.log_cost[:n], source=self.log_source[:n],
                            version=self.log_version[:n])
