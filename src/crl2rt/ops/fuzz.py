"""``crl2rt fuzz``: hostile datagrams on every link of every role, each played from the peer's side.

Each link's role runs as its own process (``crl2rt.cli.roles``); this process plays the peer
from the peer's own address (so datagrams pass the address check and reach the decoders),
handshakes through ``roles/links.py`` and then sends ``count`` datagrams: every 50th a valid
one, every 10th (from the 5th) a probe (well framed, one field hostile: numbers at and past the
boundaries, NaN and inf, another message type, cold maps with hostile values) and the rest
seeded mutations of valid ones (``mutate``: bit flips, truncation, extension to oversize,
random bytes, a valid header over garbage, forged lengths, NaN/inf/huge values); what is sent
is made in ``ops/hostile.py``. Then a while well behaved (does the role still answer?), BYE.
The peer and the play of one link are ``ops/fuzzlink.py``'s; here are the four links.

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
from crl2rt.ops.fuzzlink import LOCAL, LinkFuzz, Peer, accounting, answer_rows, wait_for
from crl2rt.ops.hostile import (
    Probe,
    Z,
    action_probes,
    extreme_blobs,
    rows,
    sensor_probes,
    transitions_probes,
    weight_probes,
)
from crl2rt.protocol import chunks, messages, wire
from crl2rt.protocol import rows as tr
from crl2rt.protocol.udp import UdpEndpoint
from crl2rt.protocol.wire import MsgType
from crl2rt.roles.links import Links
from crl2rt.roles.plant import PlantCore

LINKS = ("plant<-edge", "edge<-plant", "edge<-cloud", "cloud<-edge")
ROLE_LINKS = {"plant": LINKS[:1], "edge": LINKS[1:3], "cloud": LINKS[3:], "all": LINKS}
STEPS_UNDER = 800  # plant steps alone, and under each boundary version (0.4 s of plant time)
TURNS, MAX_UNDER = 200, 4000  # under each extreme blob: until the actor had this many turns
# (it acted, or fell back), or this many plant steps (2 s: the guard may hold the actor off)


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
        wait_for(lambda: self.plant.started_at is not None, 60, "the plant's handshake", self.pump)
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
            wait_for(lambda: all(f.up() for f in fuzzers), 180, "the roles to start")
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
