"""The in-process driver: the three role cores in one process, over an in-memory network.

``Network`` holds cores by address and a FIFO of datagrams between them, on a manual clock:
it delivers every datagram at once (through the links' seeded fault injectors where faults
are given, as over UDP), lets the cloud run every update it owes as soon as it owes it, and
moves the clock only when somebody waits: in ``lockstep`` and ``sync`` to the plant's time
(step k at k·dt) as the plant steps, in ``realtime`` on the plant's ticks, and otherwise to the
next timer. Nothing here decides what a role does: that is the cores' (roles/). ``run`` is
``crl2rt run`` and the experiment matrix: deterministic for a seed on one kind of CPU, and in
``sync`` equal, step for step, to the three processes over UDP (tests/drivers/). Given a
``clock_ns``, the network adds up the time each core spends on its datagrams and the cloud on
its updates (``spent_ns``: ``crl2rt bench cell``); the driver reads that clock, the cores never.
"""

from __future__ import annotations

from collections import deque
from typing import Any

from crl2rt.config import Config
from crl2rt.drivers.runlog import RunLog
from crl2rt.edge.hygiene import realtime_loop
from crl2rt.protocol.faults import FaultSpec
from crl2rt.roles.cloud import CloudCore
from crl2rt.roles.edge import EdgeCore
from crl2rt.roles.links import Links
from crl2rt.roles.plant import PlantCore

PLANT, EDGE, CLOUD = ("10.0.0.1", 9100), ("10.0.0.2", 9101), ("10.0.0.3", 9102)
ADDRESS = {"plant": PLANT, "edge": EDGE, "cloud": CLOUD}
TICK_S = 1e-6  # the clock's least step, when a timer fell due and nothing else moved


class Network:
    """Cores by address, the datagrams between them, and the manual clock ``now``."""

    def __init__(self, cores: dict[tuple[str, int], Any], plant_time: float | None = None,
                 clock_ns=None) -> None:
        self.cores = cores
        self.clock_ns = clock_ns
        names = {PLANT: "plant", EDGE: "edge", CLOUD: "cloud"}
        self.spent_ns = {name: 0 for name in (*names.values(), "train")}
        self._name = names
        self.queue: deque[tuple[bytes, tuple, tuple]] = deque()
        self.now = 0.0
        self.plant_time = plant_time  # dt: the clock follows the plant's steps (lockstep, sync)
        self.undeliverable = 0
        self.trainers = [c for c in cores.values() if hasattr(c, "train")]

    def collect(self, address) -> None:
        for data, to in self.cores[address].links.take_datagrams():
            self.queue.append((data, address, to))

    def deliver(self, plant: PlantCore | None = None, done=None) -> None:
        """Every datagram queued, and every one they cause, at ``now`` (until ``done()``)."""
        queue, cores = self.queue, self.cores
        while queue:
            if done is not None and done():
                return
            data, src, dst = queue.popleft()
            core = cores.get(dst)
            if core is None or core.finished:
                self.undeliverable += 1
                continue
            if self.clock_ns is None:
                core.receive_datagram(data, src, self.now)
            else:
                t0 = self.clock_ns()
                core.receive_datagram(data, src, self.now)
                self.spent_ns[self._name[dst]] += self.clock_ns() - t0
            self.collect(dst)
            for trainer in self.trainers:
                while trainer.training_due and not trainer.finished:
                    self._train(trainer)
            if plant is not None and self.plant_time is not None:
                t = plant.k * self.plant_time
                if t > self.now:
                    self.now = t
                    self.fire()

    def _train(self, trainer) -> None:
        t0 = self.clock_ns() if self.clock_ns is not None else 0
        trainer.train(1 << 30, self.now)
        if self.clock_ns is not None:
            self.spent_ns["train"] += self.clock_ns() - t0
        self.collect(CLOUD)

    def fire(self) -> bool:
        """Handle every timer due by ``now``; True if any was."""
        fired = False
        for address, core in self.cores.items():
            t = core.get_timer()
            if t is not None and t <= self.now:
                core.handle_timer(self.now)
                self.collect(address)
                fired = True
        return fired

    def next_timer(self) -> float | None:
        times = [t for c in self.cores.values() if (t := c.get_timer()) is not None]
        return min(times) if times else None

    def run_until(self, done, plant: PlantCore | None = None) -> None:
        """Deliver and move the clock until ``done()`` (or nothing is left to happen)."""
        self.fire()
        while not done():
            self.deliver(plant, done)
            if done():
                return
            t = self.next_timer()
            if t is None:
                return
            self.now = max(self.now + TICK_S, t) if t <= self.now else t
            self.fire()


class Stack:
    """The three cores of one run on one ``Network`` (no cloud when classical only)."""

    def __init__(self, cfg: Config, steps: int, *, pacing: str = "sync",
                 classical_only: bool = False, learner=None, faults: FaultSpec | None = None,
                 fault_seed: int = 0, integrator: str | None = None, key: bytes | None = None,
                 clock_ns=None) -> None:
        h = cfg.hash()

        def links(role: str, peers: tuple[str, ...], paced: bool = True) -> Links:
            return Links(role, h, {p: ADDRESS[p] for p in peers}, key, faults, fault_seed,
                         pacing if paced else None)

        self.plant = PlantCore(cfg, links("plant", ("edge",)), pacing, steps, integrator=integrator)
        self.edge = EdgeCore(cfg, links("edge", ("plant",) if learner is None else ("plant", "cloud")),
                             pacing, classical_only=classical_only, log_steps=steps + 8)
        cores: dict[tuple[str, int], Any] = {PLANT: self.plant, EDGE: self.edge}
        self.cloud = None
        if learner is not None:
            self.cloud = CloudCore(cfg, links("cloud", ("edge",), paced=False), learner)
            cores[CLOUD] = self.cloud
        self.net = Network(cores, None if pacing == "realtime" else cfg.sim.dt, clock_ns)

    def run_until(self, done) -> None:
        with realtime_loop(freeze_gc=False):
            self.net.run_until(done, self.plant)


def run(cfg: Config, controller: str, steps: int, *, pacing: str = "sync",
        classical_only: bool = False, device: str | None = None, learner=None,
        faults: FaultSpec | None = None, fault_seed: int = 0, integrator: str | None = None,
        key: bytes | None = None, progress=None, clock_ns=None) -> RunLog:
    """``steps`` plant steps of ``controller`` (with the learner unless ``classical_only``)
    through the three role cores; ``progress(n, info)`` every 1000 steps; with ``clock_ns``
    the log's ``wire["spent_s"]`` says where the time went."""
    cfg = cfg.for_controller(controller)
    if learner is not None and learner.cfg.edge.controller != controller:
        raise ValueError(f"the learner was made for {learner.cfg.edge.controller!r}, "
                         f"the run is of {controller!r}")
    if learner is None and not classical_only:
        from crl2rt.cloud.learner import Learner

        learner = Learner(cfg, device)
    stack = Stack(cfg, steps, pacing=pacing, classical_only=classical_only, learner=learner,
                  faults=faults, fault_seed=fault_seed, integrator=integrator, key=key,
                  clock_ns=clock_ns)
    plant, edge = stack.plant, stack.edge
    shown = [0]

    def done() -> bool:
        if progress is not None and plant.k - shown[0] >= 1000:
            _progress(progress, edge, shown, plant.k)
        return plant.finished

    stack.run_until(done)
    stack.net.deliver()  # the shutdown, as over UDP: the plant's BYE stops the edge, whose last
    # batch reaches the cloud before its own BYE
    return _runlog(cfg, controller, classical_only, pacing, plant, edge, stack.cloud, stack.net)


def _progress(progress, edge: EdgeCore, shown: list[int], k: int) -> None:
    n = (k - shown[0]) // 1000 * 1000
    shown[0] += n
    log = edge.log
    progress(n, {"cost": log.recent_cost(1000) or 0.0,
                 "version": edge.node.version, "damage": edge.node.counters.damage})


def _runlog(cfg, controller, classical_only, pacing, plant, edge, cloud, net) -> RunLog:
    arrays = edge.log.arrays()
    learner_info: dict[str, Any] = {}
    updates = 0
    if cloud is not None:
        learner = cloud.learner
        c = learner.counters
        updates = c.updates
        learner_info = {"updates": c.updates, "tuples": c.tuples, "segments": c.segments,
                        "exported": c.exported, "branches": learner.branches(),
                        "level_exponent": learner.composer.level_exponent,
                        "device": str(learner.device), "dropped_updates": cloud.dropped_updates}
    now = net.now
    edge_report = edge.report(now)
    cores = {"plant": plant, "edge": edge, "cloud": cloud}
    wire = {"sim_time_s": now, "undeliverable": net.undeliverable,
            "spent_s": {k: v * 1e-9 for k, v in net.spent_ns.items()},
            "plant": {k: v for k, v in plant.report(now).items() if k != "links"},
            "rows": {**edge_report["rows"], "sent": edge.transitions_sent,  # by the edge, and
                     "received": cloud.rows_in if cloud is not None else 0},  # by the cloud
            "sync": edge_report["sync"], "lives": edge_report["lives"],
            "links": {f"{peer}->{role}": {**c, "sent": cores[peer].links.links[role].tx.sent}
                      for role, core in cores.items() if core is not None
                      for peer, c in core.links.counters()["links"].items()}}  # sent: the peer's
    return RunLog(cfg.condition.name, controller, classical_only, arrays["cost"], arrays["source"],
                  arrays["version"], edge.node.counters.damage, updates, edge.node.report(),
                  learner_info, arrays["step"], pacing, wire, arrays["action"])
