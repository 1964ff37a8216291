"""CRL2RT in process over a simulated faulty wire: the real messages, link state and faults.

The same plant, edge node and learner as ``runner.run``, but every exchange goes through the
protocol as it would over UDP, on a manual clock (step k is at k·dt): four links (plant→edge
SENSOR, edge→plant ACTION, edge→cloud TRANSITIONS and HEARTBEAT, cloud→edge WEIGHTS_CHUNK),
each framed by a ``Sender``, passed through a seeded ``FaultInjector`` (loss, duplication,
reordering, delay, corruption, ...) and checked by a ``Receiver``. What each side does with
what arrives is what the roles do: the edge steps on each fresh reading and answers it; the
plant applies the newest ACTION by the end of the step and otherwise holds the last one (zero-
order hold); a reset flag restarts it from rest; the learner trains on the rows that arrive
and publishes weight chunks, re-sent every ``resend_steps`` until the edge's heartbeat reports
the version installed. Pacing as the plant role's: ``lockstep`` (SENSOR k re-sent until ACTION
k arrives: every applied action is the one the edge chose, the default) or ``realtime`` (a lost
ACTION leaves the held one: a missed deadline, which the next SENSOR reports, so that the
edge amends that step's row to the action applied). Deterministic for a seed. Costs are recorded per
row the edge made (in realtime pacing a step whose reading was lost has none).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from crl2rt.config import Config
from crl2rt.edge import lives
from crl2rt.edge.batch import RowBatch
from crl2rt.edge.hygiene import realtime_loop
from crl2rt.edge.node import EdgeNode
from crl2rt.errors import ProtocolError, WeightBlobError
from crl2rt.plant.simulator import Plant
from crl2rt.protocol import chunks, messages
from crl2rt.protocol import rows as tr
from crl2rt.protocol.faults import FaultInjector, FaultSpec
from crl2rt.protocol.link import Receiver, Sender
from crl2rt.protocol.wire import MsgType

MODE_CODES = messages.MODE_CODES


class SimLink:
    """One direction of one link in process: frame, inject faults, check; counted like UDP."""

    def __init__(self, faults: FaultSpec | None, seed: int, key: bytes | None = None) -> None:
        self.tx, self.rx = Sender(key), Receiver(key)
        self.faults = FaultInjector(faults, seed) if faults is not None and faults.active else None
        self._clean: list[bytes] = []

    def send(self, msg_type: int, payload: bytes, now: float) -> None:
        data = self.tx.frame(msg_type, payload, now)
        if self.faults is None:
            self._clean.append(data)
        else:
            self.faults.push(data, now)

    def recv(self, now: float) -> list[tuple[int, memoryview]]:
        if self.faults is None:
            arrived, self._clean = self._clean, []
        else:
            arrived = list(self.faults.pop(now))
        out = []
        for data in arrived:
            got = self.rx.accept(data)
            if got is not None:
                out.append((got[0].msg_type, got[1]))
        return out

    def counters(self) -> dict[str, Any]:
        c = self.rx.counters()
        injected = dict(self.faults.counts) if self.faults else {}
        return {"sent": self.tx.sent, "received": c["received"], "rejected": c["rejected"],
                "lost": self.tx.sent + injected.get("duplicated", 0) - c["received"] - c["rejected"],
                "rejected_by_reason": c["rejected_by_reason"], "injected": injected}


class WireSim:
    """Plant, edge and cloud sides over four ``SimLink``s; ``tick(now)`` moves every datagram
    that is due and lets each side act on it, as the roles' loops do."""

    def __init__(self, cfg: Config, controller: str, steps: int, faults: FaultSpec | None,
                 fault_seed: int, classical_only: bool, chunk_size: int) -> None:
        cfg = cfg.for_controller(controller)
        self.cfg, self.steps, self.chunk_size = cfg, steps, chunk_size
        self.plant = Plant(cfg)
        self.node = EdgeNode(cfg, classical_only=classical_only)  # cfg names the controller
        self.learner = None
        if not classical_only:
            from crl2rt.cloud.learner import Learner

            self.learner = Learner(cfg, "cpu")
        names = ("plant->edge", "edge->plant", "edge->cloud", "cloud->edge")
        self.links = {n: SimLink(faults, fault_seed * 10 + i) for i, n in enumerate(names)}
        self.sensor, self.action, self.up, self.down = (self.links[n] for n in names)
        self.batch = RowBatch(self.node.layout)
        self.reassembler = chunks.Reassembler()
        self.costs = np.full(steps, np.nan)
        self.rows = {"made": 0, "sent": 0, "received": 0}
        self.due, self.since_publish, self.edge_version = 0.0, 0, 0
        self.parts: list[bytes] = []
        self.part_version, self.last_resend = 0, -np.inf
        self.lives = lives.Lives(cfg.sim.dt)
        self.life_start = 0  # the plant's: the step its current life began at
        self.reset_owed = False  # the plant's: a late ACTION of this life asked for a reset
        self.last_action = (-1, b"")  # the edge's last ACTION (step, payload), re-sent on a repeat
        self.applied: tuple[int, np.ndarray, bool] | None = None  # the plant's newest ACTION in

    # -- the edge ---------------------------------------------------------------------------
    def edge(self, now: float) -> None:
        node = self.node
        for _t, payload in self.sensor.recv(now):
            try:
                j, life_time, reading, applied = messages.decode_sensor(payload)
            except ProtocolError as exc:
                self.sensor.rx.reject(exc.reason)
                continue
            verdict = self.lives.reading(j, life_time)
            if verdict == lives.AWAIT:  # damage, and the plant has not reset yet: ask again
                self.action.send(MsgType.ACTION, messages.encode_reset_request(
                    j, node.version, MODE_CODES[node.mode]), now)
                continue
            if verdict == lives.START:
                node.reset(np.asarray(reading), j)
            code = node.take_applied(j, applied)
            if code > 0:  # the plant held an older action over the last step
                self.batch.amend_last(node.amended_step, code, node.amended_action)
            before = node.counters.steps
            act = node.step(j, np.asarray(reading), now)
            if node.counters.steps == before:  # a repeated reading: the same ACTION again
                if j == self.last_action[0]:
                    self.action.send(MsgType.ACTION, self.last_action[1], now)
                continue
            row = node.transition
            damage = bool(row[tr.DAMAGE])
            if damage:
                self.lives.damaged()
            data = messages.encode_action(j, node.version, MODE_CODES[node.mode], int(row[tr.SOURCE]),
                                          act, messages.ACTION_RESET if damage else 0)
            self.last_action = (j, data)
            self.action.send(MsgType.ACTION, data, now)
            if 0 <= j < self.steps:
                self.costs[j] = row[tr.COST]
            self.rows["made"] += 1
            if self.learner is not None:
                if self.batch.full:
                    payload, n = self.batch.take()
                    self.up.send(MsgType.TRANSITIONS, payload, now)
                    self.rows["sent"] += n
                self.batch.add(row)
        for _t, payload in self.down.recv(now):  # weight chunks
            try:
                done = self.reassembler.add(payload)
                if done is not None:
                    node.offer_weights(done[1], done[0])
            except ProtocolError as exc:
                self.down.rx.reject(exc.reason)
            except WeightBlobError:
                pass  # counted by the node (rejected_blobs); the active weights stay

    # -- the plant's receiver ---------------------------------------------------------------
    def plant_inbox(self, k: int, now: float) -> bool:
        """Take ACTIONs in; True once the one for step k is here."""
        for _t, payload in self.action.recv(now):
            try:
                j, _v, _m, _s, flags, a = messages.decode_action(payload)
            except ProtocolError as exc:
                self.action.rx.reject(exc.reason)
                continue
            if j == k:
                self.applied = (j, np.asarray(a), bool(flags & messages.ACTION_RESET))
            elif flags & messages.ACTION_RESET and self.life_start <= j < k:
                self.reset_owed = True  # late, but damage in this life: reset at the next step
        return self.applied is not None and self.applied[0] == k

    # -- the cloud --------------------------------------------------------------------------
    def cloud(self, now: float, heartbeat: bool, resend_s: float, publish_every: int) -> None:
        learner = self.learner
        if learner is None:
            return
        if heartbeat:
            self.up.send(MsgType.HEARTBEAT, messages.encode_cold({"weights_version": self.node.version}),
                         now)
        for t, payload in self.up.recv(now):
            try:
                if t == MsgType.HEARTBEAT:
                    version = messages.decode_cold(payload).get("weights_version", 0)
                    self.edge_version = max(self.edge_version, int(version))
                    continue
                got = messages.decode_transitions(payload, self.cfg.task.state_dim)
            except ProtocolError as exc:
                self.up.rx.reject(exc.reason)
                continue
            for r in messages.unpack_rows(got, learner.replay.layout):
                learner.observe(r)
            self.rows["received"] += len(got)
            self.due += self.cfg.runner.updates_per_step * len(got)
        while self.due >= 1.0:
            self.due -= 1.0
            if learner.update():
                self.since_publish += 1
        if self.since_publish >= publish_every and self.edge_version >= self.part_version:
            self.since_publish = 0
            blob, self.part_version = learner.export()
            self.parts = chunks.split(blob, self.part_version, self.chunk_size)
            self.last_resend = -np.inf
        if self.parts and self.edge_version < self.part_version and now - self.last_resend >= resend_s:
            self.last_resend = now
            for part in self.parts:
                self.down.send(MsgType.WEIGHTS_CHUNK, part, now)


def run_over_faults(cfg: Config, controller: str, steps: int, faults: FaultSpec | None,
                    fault_seed: int = 0, pacing: str = "lockstep", resend_s: float = 0.002,
                    weights_resend_s: float = 0.3, heartbeat_s: float = 0.01, chunk_size: int = 1024,
                    classical_only: bool = False) -> dict[str, Any]:
    """``steps`` plant steps over the faulty wire. ``lockstep``: the plant waits for ACTION k,
    re-sending SENSOR k every ``resend_s`` (the clock moves on meanwhile); ``realtime``: step k
    ends after dt with ACTION k if it is in, else the held action (a missed deadline)."""
    if pacing not in ("lockstep", "realtime"):
        raise ValueError(f"pacing must be lockstep or realtime, got {pacing!r}")
    sim = WireSim(cfg, controller, steps, faults, fault_seed, classical_only, chunk_size)
    plant, dt = sim.plant, cfg.sim.dt
    held = np.zeros(4)
    phi = plant.reset()
    sim.node.reset(phi)
    now, next_beat, missed, resends, plant_resets = 0.0, 0.0, 0, 0, 0
    with realtime_loop(freeze_gc=False):
        for k in range(steps):
            while True:
                life_time = (k - sim.life_start) * dt
                sim.sensor.send(MsgType.SENSOR, messages.encode_sensor(k, life_time, phi, held), now)
                sim.edge(now)
                beat = now >= next_beat
                if beat:
                    next_beat = now + heartbeat_s
                sim.cloud(now, beat, weights_resend_s, cfg.runner.publish_every)
                if sim.plant_inbox(k, now) or pacing == "realtime":
                    break
                now += resend_s  # lockstep: no ACTION k yet, re-send SENSOR k
                resends += 1
            now += dt
            if sim.applied is not None and sim.applied[0] == k:
                held[:] = sim.applied[1]
                reset = sim.applied[2] or sim.reset_owed
            else:
                missed, reset = missed + 1, sim.reset_owed  # realtime: the held action
            if reset:
                phi, sim.reset_owed, sim.life_start = plant.reset(), False, k + 1
                held[:] = 0.0  # a new life starts from rest, with no action held
                plant_resets += 1
            else:
                phi = plant.step(held)
    made = sim.costs[~np.isnan(sim.costs)]
    q = made[-max(1, len(made) // 4) :]
    return {"condition": cfg.condition.name, "controller": controller, "steps": steps,
            "pacing": pacing, "classical_only": classical_only,
            "faults": None if faults is None else vars(faults),
            "cost_last_quarter": float(q.mean()) if len(q) else None,
            "damage_events": sim.node.counters.damage, "plant_resets": plant_resets,
            "lives": sim.lives.lives,
            "rows": {**sim.rows, "amended": sim.batch.amended, "dropped": sim.batch.dropped},
            "missed_deadlines": missed, "sensor_resends": resends, "sim_time_s": now,
            "updates": sim.learner.counters.updates if sim.learner else 0,
            "weights_installed": sim.node.counters.installs,
            "links": {name: link.counters() for name, link in sim.links.items()},
            "edge": sim.node.report()}
