"""One link under fuzz: this process as the role's peer, and the driver of one link's barrage.

``Peer`` is this process as one peer of a role: its own socket, handshake and framing through
``roles/links.py``, every datagram sent counted and everything heard counted by type.
``LinkFuzz`` is one link of ``crl2rt fuzz`` (ops/fuzz.py has the four): it starts the role's
process, handshakes, plays the barrage (valid datagrams, probes, mutations; made in
ops/hostile.py), a while well behaved after it, the BYE, and then reads the role's report for
the accounting (received + rejected + oversize = sent) and its exit.
"""

from __future__ import annotations

import json
import subprocess
import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from crl2rt.config import Config
from crl2rt.errors import Crl2rtError, ProtocolError
from crl2rt.ops.demo import Role
from crl2rt.ops.hostile import HEADERS, Probe, cold_probes, forge, mutate
from crl2rt.protocol import handshake, messages
from crl2rt.protocol.udp import UdpEndpoint
from crl2rt.protocol.wire import MsgType
from crl2rt.roles.links import Links

LOCAL = "127.0.0.1"
PACE, PAUSE_S = 64, 0.006  # a pause after this many datagrams lets the role drain its socket
HEARTBEAT_S = 0.01  # the fuzzer as the cloud beats this often (the edge's watchdog: 40 ms)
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


def wait_for(until, timeout: float, what: str, pump=None) -> None:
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
        wait_for(self.ready, 60, f"the {self.role}'s handshakes", self.pump)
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
