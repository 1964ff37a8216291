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
the version installed. Deterministic for a seed; ``run_over_faults`` is picklable work for a
pool. Costs are recorded per row the edge made (a step whose reading was lost has none).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from crl2rt.config import Config
from crl2rt.edge import transition as tr
from crl2rt.edge.hygiene import realtime_loop
from crl2rt.edge.node import EdgeNode
from crl2rt.errors import ProtocolError, WeightBlobError
from crl2rt.plant.simulator import Plant
from crl2rt.protocol import chunks, messages
from crl2rt.protocol.faults import FaultInjector, FaultSpec
from crl2rt.protocol.link import Receiver, Sender
from crl2rt.protocol.wire import HEADER_SIZE, MAX_DATAGRAM, TAG_SIZE, MsgType

MODE_CODES = {name: i for i, name in enumerate(messages.MODES)}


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


def run_over_faults(cfg: Config, controller: str, steps: int, faults: FaultSpec | None,
                    fault_seed: int = 0, resend_steps: int = 600, heartbeat_steps: int = 20,
                    chunk_size: int = 1024, classical_only: bool = False) -> dict[str, Any]:
    """``steps`` plant steps of CRL2RT (or the classical controller alone) over the faulty wire."""
    plant = Plant(cfg)
    node = EdgeNode(cfg, controller=controller, classical_only=classical_only)
    learner = None
    if not classical_only:
        from crl2rt.cloud.learner import Learner

        learner = Learner(cfg, "cpu")
    links = {name: SimLink(faults, fault_seed * 10 + i)
             for i, name in enumerate(("plant->edge", "edge->plant", "edge->cloud", "cloud->edge"))}
    sensor, action_link, up, down = (links[n] for n in links)
    layout = node.layout
    per = messages.rows_per_datagram(cfg.task.state_dim, MAX_DATAGRAM - HEADER_SIZE - TAG_SIZE)
    batch = np.zeros(per, dtype=messages.row_dtype(cfg.task.state_dim))
    batched = 0
    reassembler = chunks.Reassembler()
    costs = np.full(steps, np.nan)
    held = np.zeros(4)
    rows = {"made": 0, "sent": 0, "received": 0}
    utd, publish_every = cfg.runner.updates_per_step, cfg.runner.publish_every
    due, since_publish, edge_version = 0.0, 0, 0
    parts: list[bytes] = []
    part_version, last_resend = 0, -resend_steps
    reset_pending, plant_reset = False, False
    phi = plant.reset()
    node.reset(phi)
    dt = cfg.sim.dt
    with realtime_loop(freeze_gc=False):
        for k in range(steps):
            now = k * dt
            sensor.send(MsgType.SENSOR, messages.encode_sensor(k, now, phi), now)
            for _t, payload in sensor.recv(now):  # the edge: a step per fresh reading
                try:
                    j, _sim_t, reading = messages.decode_sensor(payload)
                except ProtocolError as exc:
                    sensor.rx.reject(exc.reason)
                    continue
                if reset_pending:
                    node.reset(np.asarray(reading), j)
                    reset_pending = False
                before = node.counters.steps
                act = node.step(j, np.asarray(reading), now)
                if node.counters.steps == before:
                    continue  # a repeated or reordered reading
                row = node.transition
                damage = bool(row[tr.DAMAGE])
                reset_pending = damage
                action_link.send(MsgType.ACTION, messages.encode_action(
                    j, node.version, MODE_CODES[node.mode], int(row[tr.SOURCE]), act,
                    messages.ACTION_RESET if damage else 0), now)
                if 0 <= j < steps:
                    costs[j] = row[tr.COST]
                rows["made"] += 1
                if learner is not None:
                    messages.pack_row(row, layout, batch[batched])
                    batched += 1
                    if batched == per:
                        up.send(MsgType.TRANSITIONS, messages.encode_transitions(batch), now)
                        rows["sent"] += batched
                        batched = 0
            for _t, payload in action_link.recv(now):  # the plant: the newest ACTION for this step
                try:
                    j, _v, _m, _s, flags, a = messages.decode_action(payload)
                except ProtocolError as exc:
                    action_link.rx.reject(exc.reason)
                    continue
                if j == k:
                    held[:] = a
                    plant_reset = bool(flags & messages.ACTION_RESET)
            if learner is not None:
                if k % heartbeat_steps == 0:
                    beat = messages.encode_cold({"weights_version": node.version})
                    up.send(MsgType.HEARTBEAT, beat, now)
                for t, payload in up.recv(now):  # the cloud
                    try:
                        if t == MsgType.HEARTBEAT:
                            version = messages.decode_cold(payload).get("weights_version", 0)
                            edge_version = max(edge_version, int(version))
                            continue
                        got = messages.decode_transitions(payload, cfg.task.state_dim)
                    except ProtocolError as exc:
                        up.rx.reject(exc.reason)
                        continue
                    for r in messages.unpack_rows(got, learner.replay.layout):
                        learner.observe(r)
                    rows["received"] += len(got)
                    due += utd * len(got)
                while due >= 1.0:
                    due -= 1.0
                    if learner.update():
                        since_publish += 1
                if since_publish >= publish_every and edge_version >= part_version:
                    since_publish = 0
                    blob, part_version = learner.export()
                    parts = chunks.split(blob, part_version, chunk_size)
                    last_resend = -resend_steps
                if parts and edge_version < part_version and k - last_resend >= resend_steps:
                    last_resend = k
                    for p in parts:
                        down.send(MsgType.WEIGHTS_CHUNK, p, now)
                for _t, payload in down.recv(now):  # the edge's reassembler
                    try:
                        done = reassembler.add(payload)
                        if done is not None:
                            node.offer_weights(done[1], done[0])
                    except ProtocolError as exc:
                        down.rx.reject(exc.reason)
                    except WeightBlobError:
                        pass  # counted by the node (rejected_blobs); the active weights stay
            if plant_reset:
                phi, plant_reset = plant.reset(), False
            else:
                phi = plant.step(held)
    made = costs[~np.isnan(costs)]
    q = made[-max(1, len(made) // 4) :]
    return {"condition": cfg.condition.name, "controller": controller, "steps": steps,
            "classical_only": classical_only, "faults": None if faults is None else vars(faults),
            "cost_last_quarter": float(q.mean()) if len(q) else None,
            "damage_events": node.counters.damage, "rows": rows,
            "updates": learner.counters.updates if learner else 0,
            "weights_installed": node.counters.installs,
            "links": {name: link.counters() for name, link in links.items()},
            "edge": node.report()}
