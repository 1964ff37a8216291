"""``crl2rt fuzz``: hostile datagrams on every link of every role, each played from the peer's side.

Each link's role runs as its own process (``crl2rt.cli.roles``); this process plays the peer
from the peer's own address (so datagrams pass the address check and reach the decoders),
handshakes through ``roles/links.py`` and then sends ``count`` datagrams: every 50th a valid
one, every 10th (from the 5th) a probe (well framed, one field hostile: numbers at and past the
boundaries, NaN and inf, another message type, cold maps with hostile values) and the rest
seeded mutations of valid ones (``mutate``: bit flips, truncation, extension to oversize,
random bytes, a valid header over garbage, forged lengths, NaN/inf/huge values); what is sent
is made in ``ops/hostile.py``. Then a while well behaved (does the role still answer?), BYE.

    link          the role   this process plays               beside it
    plant<-edge   plant      the edge: ACTIONs                 -
    edge<-plant   edge       the plant: SENSORs                a well-behaved cloud (one blob)
    edge<-cloud   edge       the cloud: WEIGHTS_CHUNK,         a live plant (roles/plant.py's
                             HEARTBEAT, BATCH_ACK, installs    core, served in a thread)
    cloud<-edge   cloud      the edge: TRANSITIONS, HEARTBEAT  -

On edge<-cloud the barrage sits between weight installs: well-formed blobs with extreme values
(+5, -5, +-9 alternating, huge, tiny; NaN and another network size must be refused) with plant
steps under each, and after it versions at the boundaries (0, 2^31 and 2^32 - 1 refused,
2^31 - 1 taken). The live plant's steps before, during and after say whether the edge kept
serving it. Every role must exit 0 on the BYE without a traceback, and its report must account
for every datagram sent to it on each link: received + rejected + oversize = sent. The plant and
the edge run in one pacing (``pacing``; lockstep by default).
"""

from __future__ import annotations

import json
import subprocess
import threading
import time
from collections import Counter
from pathlib import Path
from tempfile import TemporaryDirectory
from typing import Any

import numpy as np

from crl2rt.config import Config, load_config
from crl2rt.control import actor
from crl2rt.drivers import udp
from crl2rt.errors import Crl2rtError, ProtocolError
from crl2rt.ops.demo import Role
from crl2rt.ops.hostile import (
    HEADERS,
    Probe,
    Z,
    action_probes,
    cold_probes,
    extreme_blobs,
    forge,
    mutate,
    rows,
    sensor_probes,
    transitions_probes,
    weight_probes,
)
from crl2rt.protocol import chunks, handshake, messages, wire
from crl2rt.protocol import rows as tr
from crl2rt.protocol.udp import UdpEndpoint
from crl2rt.protocol.wire import MsgType
from crl2rt.roles.links import Links
from crl2rt.roles.plant import PlantCore

LINKS = ("plant<-edge", "edge<-plant", "edge<-cloud", "cloud<-edge")
ROLE_LINKS = {"plant": LINKS[:1], "edge": LINKS[1:3], "cloud": LINKS[3:], "all": LINKS}
LOCAL = "127.0.0.1"
PACE, PAUSE_S = 64, 0.006  # a pause after this many datagrams lets the role drain its socket
HEARTBEAT_S = 0.01  # the fuzzer as the cloud beats this often (the edge's watchdog: 40 ms)
STEPS_UNDER = 800  # plant steps alone, and under each boundary version (0.4 s of plant time)
TURNS, MAX_UNDER = 200, 4000  # under each extreme blob: until the actor had this many turns
# (it acted, or fell back), or this many plant steps (2 s: the guard may hold the actor off)
AFTER = 200  # valid datagrams after the barrage: does the role still answer?
AFTER_WAIT_S = 5.0


# -- this process as one peer of the role -----------------------------------------------------------
class Peer:
    """This process as ``me``, a peer of ``role``: its socket and links (handshake, framing),
    every datagram it sends counted, and what it hears counted by type."""

    def __init__(self, me: str, role: str, cfg: Config, role_address, pacing: str | None) -> None:
        self.endpoint = UdpEndpoint((LOCAL, 0))
        self.address = self.endpoint.address
        self.links = Links(me, cfg.hash(), {role: role_address}, pacing=pacing)
        self.link = self.links.links[role]
        self.sent = 0
        self.heard: Counter[str] = Counter()
        self.on_message = None  # (msg_type, payload) -> None
        self._beat = 0.0

    def frame(self, msg_type: int, payload: bytes) -> bytes:
        return self.link.tx.frame(msg_type, payload, time.monotonic())

    def send(self, data: bytes) -> None:
        if self.endpoint.send(data, self.link.address):
            self.sent += 1

    def pump(self) -> None:
        """Everything waiting: handshake answered, the rest counted and passed on."""
        while (got := self.endpoint.recv()) is not None:
            for _, header, payload in self.links.receive(got[0], got[1], time.monotonic()):
                self.heard[MsgType(header.msg_type).name] += 1
                if self.on_message is not None:
                    try:
                        self.on_message(header.msg_type, payload)
                    except ProtocolError:  # the role sent something its peer must refuse
                        self.heard[f"{MsgType(header.msg_type).name}_invalid"] += 1
        for data, _ in self.links.take_datagrams():
            self.send(data)

    def beat(self) -> None:
        """As the cloud: a HEARTBEAT every ``HEARTBEAT_S`` once ready (the edge's watchdog)."""
        if self.link.ready and time.monotonic() - self._beat >= HEARTBEAT_S:
            self._beat = time.monotonic()
            self.send(self.frame(MsgType.HEARTBEAT, messages.encode_cold({"updates": 0})))

    def bye(self) -> None:
        self.send(self.frame(MsgType.BYE, messages.encode_cold({"reason": "fuzz"})))


def _wait(until, timeout: float, what: str, pump=None) -> None:
    end = time.monotonic() + timeout
    while not until():
        if time.monotonic() > end:
            raise Crl2rtError(f"fuzz: timed out after {timeout:g} s waiting for {what}")
        if pump is not None:
            pump()
        time.sleep(0.002)


def accounting(report: dict, peer: str, sent: int, oversize: int = 0) -> dict:
    """What the role counted of the ``sent`` datagrams from ``peer``: all of them, or not."""
    link = report.get("links", {}).get(peer, {})
    counted = link.get("received", 0) + link.get("rejected", 0) + oversize
    return {"sent": sent, "received": link.get("received"), "rejected": link.get("rejected"),
            "rejected_by_reason": link.get("rejected_by_reason", {}), "oversize": oversize,
            "accounted": counted, "accounted_ok": counted == sent}


def answer_rows(peer: Peer, msg_type: int, payload, cfg: Config, version: int) -> np.ndarray | None:
    """As a well-behaved cloud: a TRANSITIONS datagram's rows, answered with a BATCH_ACK (the
    edge in sync pacing waits for it); None for another message."""
    if msg_type != MsgType.TRANSITIONS:
        return None
    r = messages.decode_transitions(payload, cfg.task.state_dim)
    if len(r):
        peer.send(peer.frame(MsgType.BATCH_ACK, messages.encode_batch_ack(int(r["step"][-1]), version)))
    return r


class LinkFuzz:
    """One link: the role's process and this process as its hostile peer (``hostile``)."""

    name = ""
    paced = True  # whether the peer played here says its pacing (the plant and the edge do)
    answer_unit = "datagrams from the role"
    probe_field = "weights_version"

    def __init__(self, cfg: Config, run_dir: Path, port: int, pacing: str = "lockstep") -> None:
        self.cfg, self.run_dir, self.mode = cfg, run_dir, pacing
        self.pacing = pacing if self.paced else None
        self.role, self.peer = self.name.split("<-")
        run_dir.mkdir(parents=True, exist_ok=True)
        self.address = (LOCAL, port)  # the role's, held free by ``run`` while peers bind
        self.hostile = Peer(self.peer, self.role, cfg, self.address, self.pacing)
        self.hostile.on_message = self.heard
        self.peers = {self.peer: self.hostile.address}
        self.proc: Role | None = None
        self.extra: dict[str, Any] = {}

    def start(self) -> None:
        argv = ["--bind", f"{LOCAL}:{self.address[1]}", "--report", str(self.run_dir / "report.json"),
                *(x for p, a in self.peers.items() for x in (f"--{p}", f"{a[0]}:{a[1]}")),
                *self.role_args()]
        self.proc = Role(self.role, argv, self.run_dir)

    def role_args(self) -> list[str]:
        return ["--pacing", self.mode]

    def up(self) -> bool:
        """The role said HELLO to every peer of this process (so its socket is bound)."""
        if self.proc.proc.poll() is not None:
            raise Crl2rtError(f"fuzz: crl2rt-{self.role} exited with {self.proc.proc.returncode} "
                              f"at start: {self._stderr()[-3:]}")
        return self.hostile.endpoint.wait(0.0)

    # the peer's datagrams (subclasses)
    def valid(self, rng: np.random.Generator) -> Probe:
        raise NotImplementedError

    def probes(self) -> list[Probe]:
        raise NotImplementedError

    def all_probes(self, rng: np.random.Generator) -> list[Probe | bytes]:
        """The link's probes, the cold ones, and valid datagrams under hostile headers: forged
        sequence numbers, flags, send times, protocol versions and types, and a restart (a HELLO
        numbered 1 with a new session nonce), then its replay."""
        peer = self.hostile
        hello = messages.encode_cold(handshake.hello(self.peer, self.cfg.hash(), pacing=self.pacing))
        forged = [forge(peer.frame(*self.valid(rng)), **f) for f in HEADERS]
        restart = [forge(peer.frame(MsgType.HELLO, hello), seq=1) for _ in range(2)]
        return [*self.probes(), *cold_probes(self.probe_field), *forged, *restart]

    def heard(self, msg_type: int, payload) -> None:
        """A datagram from the role (after the handshake)."""

    def pump(self) -> None:
        self.hostile.pump()

    def barrage(self, count: int, rng: np.random.Generator) -> float:
        """``count`` datagrams at the role: valid, probes, mutations; the seconds it took."""
        peer, probes = self.hostile, []
        t0 = time.monotonic()
        for i in range(count):
            if i % 50 == 0:
                data = peer.frame(*self.valid(rng))
            elif i % 10 == 5:
                probes = probes or self.all_probes(rng)[::-1]  # anew each round: they follow the step
                probe = probes.pop()
                data = probe if isinstance(probe, bytes) else peer.frame(*probe)
            else:
                data = mutate(peer.frame(*self.valid(rng)), rng, peer.link.tx)
            peer.send(data)
            if i % 16 == 15:
                self.pump()
            if i % PACE == PACE - 1:
                time.sleep(PAUSE_S)
        self.pump()
        return time.monotonic() - t0

    def play(self, count: int, rng: np.random.Generator) -> None:
        """Handshake, ``begin``, the barrage, ``after`` it, ``end``; the answers in each phase."""
        _wait(self.ready, 60, f"the {self.role}'s handshakes", self.pump)
        answers, start = {"unit": self.answer_unit}, self.answers()
        self.begin()
        answers["before"], start = self.answers() - start, self.answers()
        self.extra["seconds"] = self.barrage(count, rng)
        answers["during"], start = self.answers() - start, self.answers()
        self.after(rng)
        answers["after"] = self.answers() - start
        self.extra["answers"] = answers
        self.end()

    def ready(self) -> bool:
        return self.hostile.link.ready

    def answers(self) -> int:
        """How often the role has answered so far (datagrams heard; the edge<-cloud: plant steps)."""
        return sum(self.hostile.heard.values())

    def begin(self) -> None:
        """Before the barrage (subclasses)."""

    def after(self, rng: np.random.Generator) -> None:
        """Well behaved after the barrage: ``AFTER`` valid datagrams, 1 ms apart, then up to
        ``AFTER_WAIT_S`` for an answer (a cloud with a backlog of updates answers late)."""
        start = self.answers()
        for _ in range(AFTER):
            self.hostile.send(self.hostile.frame(*self.valid(rng)))
            time.sleep(0.001)
            self.pump()
        end = time.monotonic() + AFTER_WAIT_S
        while self.answers() == start and time.monotonic() < end:
            time.sleep(0.005)
            self.pump()

    def end(self) -> None:
        """BYE: the role must stop on it."""
        self.hostile.bye()

    def finish(self) -> dict[str, Any]:
        """Wait for the role to end on the BYE; its exit, its report, the accounting."""
        try:
            self.proc.proc.wait(30)
            on_bye = True
        except subprocess.TimeoutExpired:
            on_bye = False
        code = self.proc.stop()
        err = self._stderr()
        path = self.run_dir / "report.json"
        report = json.loads(path.read_text()) if path.exists() else {}
        result = {"link": self.name, "role": self.role, "peer": self.peer, "exit_code": code,
                  "ended_on_bye": on_bye, "traceback": any("Traceback" in line for line in err),
                  "stderr_tail": err[-3:],
                  **accounting(report, self.peer, self.hostile.sent, report.get("oversize", 0)),
                  "answered": dict(self.hostile.heard), **self.extra, **self.outcome(report)}
        result["ok"] = bool(code == 0 and on_bye and not result["traceback"]
                            and result["accounted_ok"]
                            and all(b["accounted_ok"] for b in result.get("beside", {}).values()))
        return result

    def outcome(self, report: dict) -> dict[str, Any]:
        """Link-specific figures from the role's report."""
        return {}

    def _stderr(self) -> list[str]:
        path = self.run_dir / f"{self.role}.log"
        return path.read_text(errors="replace").strip().splitlines() if path.exists() else []


class PlantFromEdge(LinkFuzz):
    """The plant, with this process as its edge: ACTIONs for its steps, hostile ones between."""

    name = "plant<-edge"

    def __init__(self, cfg: Config, run_dir: Path, port: int, pacing: str = "lockstep") -> None:
        super().__init__(cfg, run_dir, port, pacing)
        self.step = 0

    def heard(self, msg_type: int, payload) -> None:
        if msg_type == MsgType.SENSOR:
            self.step = messages.decode_sensor(payload)[0]

    def valid(self, rng):
        return MsgType.ACTION, messages.encode_action(self.step, 0, 2, 1, rng.uniform(-0.3, 0.3, 4))

    def probes(self):
        return action_probes(self.cfg, self.step)

    def outcome(self, report):
        keys = ("steps", "resends", "bad_actions", "stale_actions", "resets", "failure")
        return {"plant": {k: report.get(k) for k in keys}}


class EdgeFromPlant(LinkFuzz):
    """The edge, with this process as its plant (SENSORs that follow the edge's answers, and
    honour its reset requests) and as a well-behaved cloud: one blob, heartbeats."""

    name = "edge<-plant"

    def __init__(self, cfg: Config, run_dir: Path, port: int, pacing: str = "lockstep") -> None:
        super().__init__(cfg, run_dir, port, pacing)
        self.cloud = Peer("cloud", "edge", cfg, self.address, None)
        self.cloud.on_message = lambda t, payload: answer_rows(self.cloud, t, payload, cfg, 1)
        self.peers["cloud"] = self.cloud.address
        self.step = self.life = 0  # the next reading, the step the plant's life began
        self.applied = Z

    def up(self) -> bool:
        return super().up() and self.cloud.endpoint.wait(0.0)

    def heard(self, msg_type: int, payload) -> None:
        if msg_type != MsgType.ACTION:
            return
        step, _, _, _, flags, action = messages.decode_action(payload)
        self.step, self.applied = max(self.step, step + 1), action
        if flags & messages.ACTION_RESET:
            self.life = self.step  # the edge saw damage: a new life at the next reading

    def sensor(self, step: int, life_time: float | None = None, phi=Z, applied=None) -> Probe:
        t = (step - self.life) * self.cfg.sim.dt if life_time is None else life_time
        return MsgType.SENSOR, messages.encode_sensor(step, t, phi, applied or self.applied)

    def valid(self, rng):
        return self.sensor(self.step)

    def probes(self):
        return sensor_probes(self.cfg, self.step, self.sensor)

    def pump(self) -> None:
        super().pump()
        self.cloud.pump()
        self.cloud.beat()

    def ready(self) -> bool:
        return self.hostile.link.ready and self.cloud.link.ready

    def begin(self) -> None:
        blob = actor.encode_blob(*actor.xavier_weights(self.cfg.network.actor_shape(self.cfg.task.state_dim)))
        for c in chunks.split(blob, 1, 1024):  # the actor runs on the hostile readings too
            self.cloud.send(self.cloud.frame(MsgType.WEIGHTS_CHUNK, c))

    def end(self) -> None:
        for probe in (self.sensor(2**53 - 1, 0.0), self.sensor(2**53, 0.0)):  # the last step, one past
            self.hostile.send(self.hostile.frame(*probe))
            time.sleep(0.02)
            self.pump()
        self.cloud.bye()
        super().end()

    def outcome(self, report):
        edge = report.get("edge", {})
        cloud = {**accounting(report, "cloud", self.cloud.sent), "heard": dict(self.cloud.heard)}
        return {"beside": {"cloud": cloud},
                "edge_counters": edge.get("counters"), "edge_weight_version": edge.get("weight_version"),
                "lives": report.get("lives"), "sync": report.get("sync"),
                "last_step_answered": self.step - 1}


class EdgeFromCloud(LinkFuzz):
    """The edge, with this process as its cloud and a live plant (a ``PlantCore`` over UDP in a
    thread): extreme weights installed, the barrage, boundary versions, the plant served all along."""

    name = "edge<-cloud"
    paced = False  # the cloud paces nothing
    answer_unit = "steps of the live plant"
    probe_field = "updates"

    def __init__(self, cfg: Config, run_dir: Path, port: int, pacing: str = "lockstep") -> None:
        super().__init__(cfg, run_dir, port, pacing)
        self.plant_endpoint = UdpEndpoint((LOCAL, 0))
        self.peers["plant"] = self.plant_endpoint.address
        links = Links("plant", cfg.hash(), {"edge": self.address}, pacing=pacing)
        self.plant = PlantCore(cfg, links, pacing, resend_s=0.05 if pacing == "sync" else 0.002)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=udp.serve, daemon=True, args=(
            self.plant, self.plant_endpoint, time.monotonic, self._stop.is_set))
        self.shape = cfg.network.actor_shape(cfg.task.state_dim)
        self.blob = actor.encode_blob(*actor.xavier_weights(self.shape, seed=1))
        self.version = 1000  # the barrage's chunks: a new version each round of probes
        self._chunks = chunks.split(self.blob, self.version, 1024)
        self.ack_step = 0  # the last step of the newest TRANSITIONS
        self.turns: Counter[int] = Counter()  # the actor's turns by weight version (rows heard)

    def role_args(self):
        return [*super().role_args(), "--log", str(self.run_dir / "steps.npz")]

    def up(self) -> bool:
        return super().up() and self.plant_endpoint.wait(0.0)

    def heard(self, msg_type: int, payload) -> None:
        r = answer_rows(self.hostile, msg_type, payload, self.cfg, self.version)
        if r is not None and len(r):
            self.ack_step = int(r["step"][-1])
            acted = np.isin(r["source"], (tr.SOURCE_ACTOR, tr.SOURCE_FALLBACK))  # the actor's turns
            self.turns.update(r["version"][acted].tolist())

    def valid(self, rng):
        kind = int(rng.integers(0, 3))
        if kind == 0:
            return MsgType.HEARTBEAT, messages.encode_cold({"updates": int(rng.integers(0, 2**31))})
        if kind == 1:
            return MsgType.BATCH_ACK, messages.encode_batch_ack(self.ack_step, self.version)
        return MsgType.WEIGHTS_CHUNK, self._chunks[int(rng.integers(0, len(self._chunks)))]

    def probes(self):
        self.version += 3  # each round newer versions (probes at two, chunks at the third)
        self._chunks = chunks.split(self.blob, self.version, 1024)
        return weight_probes(self.cfg, self.version - 2, self.ack_step)

    def pump(self) -> None:
        super().pump()
        self.hostile.beat()

    def steps(self, n: int, until=None, timeout: float = 30.0) -> int:
        """Let the plant run ``n`` steps or ``until()`` (the cloud beating); the steps it ran."""
        start = self.plant.counters.steps
        end = time.monotonic() + timeout
        while (self.plant.counters.steps - start < n and not (until and until())
               and time.monotonic() < end and not self.plant.finished):
            self.pump()
            time.sleep(0.002)
        return self.plant.counters.steps - start

    def install(self, blob: bytes, version: int) -> None:
        for c in chunks.split(blob, version, 1024):
            self.hostile.send(self.hostile.frame(MsgType.WEIGHTS_CHUNK, c))

    def answers(self) -> int:
        return self.plant.counters.steps

    def begin(self) -> None:
        """The plant starts; plant steps alone, then under each extreme blob in turn."""
        self._thread.start()
        _wait(lambda: self.plant.started_at is not None, 60, "the plant's handshake", self.pump)
        self.steps(STEPS_UNDER)
        self.extra["installs"] = installs = []
        for version, (name, blob, taken) in enumerate(extreme_blobs(self.cfg), start=1):
            self.install(blob, version)
            steps = self.steps(MAX_UNDER if taken else STEPS_UNDER // 2,
                               lambda v=version: self.turns[v] >= TURNS)
            installs.append({"weights": name, "version": version, "must_take": taken,
                             "steps": steps, "turns": self.turns[version]})

    def after(self, rng) -> None:
        """Versions at the boundaries (only 2^31 - 1 may be taken), then plant steps."""
        xavier = actor.encode_blob(*actor.xavier_weights(self.shape, seed=2))
        for version in (0, 2**31, 2**32 - 1, 2**31 - 1):
            self.install(xavier, version)
            self.extra["installs"].append({"weights": "xavier", "version": version,
                                           "must_take": version == 2**31 - 1,
                                           "steps": self.steps(STEPS_UNDER // 2),
                                           "turns": self.turns[version]})
        self.steps(STEPS_UNDER)

    def end(self) -> None:
        super().end()
        self._stop.set()  # the plant's BYE ends the edge
        self._thread.join(10)
        self.plant_endpoint.close()

    def outcome(self, report):
        edge = report.get("edge", {})
        log = self.run_dir / "steps.npz"
        ran: dict[int, dict] = {}
        if log.exists():
            with np.load(log) as a:
                for v in np.unique(a["version"]):
                    at = a["version"] == v
                    ran[int(v)] = {"rows": int(at.sum()), "actor": int((a["source"][at] == 1).sum()),
                                   "fallback": int((a["source"][at] == 2).sum()),
                                   "mean_cost": float(a["cost"][at].mean())}
        for i in self.extra.get("installs", []):  # (rows carry version 0 before any install)
            got = ran.get(i["version"], {}) if i["version"] else dict.fromkeys(ran.get(0, {}))
            i.update(ran_rows=got.get("rows", 0), actor_rows=got.get("actor", 0),
                     fallback_rows=got.get("fallback", 0))
        p = self.plant.report(time.monotonic())
        plant_link = accounting(report, "plant", self.plant.links.links["edge"].tx.sent)
        return {"beside": {"plant": plant_link}, "edge_counters": edge.get("counters"),
                "edge_weight_version": edge.get("weight_version"), "guard": edge.get("guard"),
                "weights": report.get("weights"), "versions_run": ran,
                "plant": {k: p[k] for k in ("steps", "resends", "resets", "stale_actions", "failure")},
                "damage_events": len(report.get("damage_events", []))}


class CloudFromEdge(LinkFuzz):
    """The cloud, with this process as its edge: TRANSITIONS with hostile rows, HEARTBEATs with
    hostile versions, BATCH_ACKs and other types it never expects."""

    name = "cloud<-edge"

    def __init__(self, cfg: Config, run_dir: Path, port: int, pacing: str = "lockstep") -> None:
        super().__init__(cfg, run_dir, port, pacing)
        self.step = 0
        self.per = messages.rows_per_datagram(  # as many rows as the edge sends in one
            cfg.task.state_dim, wire.MAX_DATAGRAM - wire.HEADER_SIZE - wire.TAG_SIZE)

    def role_args(self):
        return ["--nice", "0"]  # no pacing; the trainer not starved by this process

    def valid(self, rng):
        if rng.integers(0, 4):
            self.step += self.per
            return MsgType.TRANSITIONS, messages.encode_transitions(rows(self.cfg, self.step, self.per))
        return MsgType.HEARTBEAT, messages.encode_cold({"weights_version": 0})

    def probes(self):
        return transitions_probes(self.cfg, self.step)

    def outcome(self, report):
        keys = ("rows", "trained_on", "updates", "published_version", "edge_version", "acks",
                "dropped_updates")
        return {"cloud": {k: report.get(k) for k in keys}}


def describe(r: dict[str, Any]) -> str:
    """A link's result as text: sent, answered, received, rejected by reason, accounted, exit."""
    yes = {True: "yes", False: "NO"}
    reasons = ", ".join(f"{k} {v}" for k, v in sorted(r["rejected_by_reason"].items(),
                                                      key=lambda kv: -kv[1]))
    a = r["answers"]
    lines = [f"{r['link']}: sent {r['sent']}, heard {r['answered']}; answered ({a['unit']}) "
             f"{a['before']} before, {a['during']} during the barrage, {a['after']} after; "
             f"received {r['received']}, "
             f"rejected {r['rejected']} ({reasons}), oversize {r['oversize']}; accounted "
             f"{yes[r['accounted_ok']]}; exit {r['exit_code']}"
             f"{'' if r['ended_on_bye'] else ' (not on the BYE)'}"]
    lines += [f"  beside, the {peer} link: sent {b['sent']}, accounted {yes[b['accounted_ok']]}"
              for peer, b in r.get("beside", {}).items()]
    if "installs" in r:
        runs = ", ".join(f"{i['weights']} v{i['version']}: {i['ran_rows']} rows ({i['actor_rows']} "
                         f"actor, {i['fallback_rows']} fallback)" for i in r["installs"])
        lines.append(f"  installs: {runs}; the edge's final version {r['edge_weight_version']}")
    if r["traceback"]:
        lines.append("  TRACEBACK: " + " | ".join(r["stderr_tail"]))
    return "\n".join(lines)


FUZZERS = {f.name: f for f in (PlantFromEdge, EdgeFromPlant, EdgeFromCloud, CloudFromEdge)}


def run(links: tuple[str, ...] = LINKS, count: int = 100_000, seed: int = 0,
        pacing: str = "lockstep") -> list[dict[str, Any]]:
    """Fuzz ``links`` (names in ``LINKS``) with ``count`` datagrams each; a result per link.

    Every role starts at once (their start-up is most of the time); the links are then played
    one after the other, each with its own seeded stream.
    """
    unknown = sorted(set(links) - set(LINKS))
    if unknown:
        raise ValueError(f"unknown links {unknown}; valid: {list(LINKS)}")
    cfg = load_config(condition="load1-60hz")  # the roles' default
    with TemporaryDirectory(prefix="crl2rt-fuzz-") as tmp:
        # the roles' ports stay bound here while this process binds its peers' sockets, so that
        # no peer is given one of them (it was: "cannot bind ... Address already in use")
        held = [UdpEndpoint((LOCAL, 0)) for _ in links]
        try:
            fuzzers = [FUZZERS[name](cfg, Path(tmp) / name.replace("<-", "-from-"),
                                     h.address[1], pacing) for name, h in zip(links, held, strict=True)]
        finally:
            for h in held:
                h.close()
        try:
            for f in fuzzers:
                f.start()
            _wait(lambda: all(f.up() for f in fuzzers), 180, "the roles to start")
            results = []
            for f in fuzzers:
                f.play(count, np.random.default_rng([seed, LINKS.index(f.name)]))
                results.append(f.finish())
        finally:
            for f in fuzzers:
                if f.proc is not None and f.proc.proc.poll() is None:
                    f.proc.stop()
    return results


__all__ = ["FUZZERS", "LINKS", "ROLE_LINKS", "LinkFuzz", "Peer", "describe", "run"]
