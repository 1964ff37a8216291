"""The plant role: the simulator behind the wire, in lockstep or real-time pacing.

lockstep: one step per ACTION. SENSOR k goes out; when ACTION k arrives the plant integrates
one dt and sends SENSOR k+1. A SENSOR is re-sent if no ACTION comes within ``resend_s``.
realtime: a 2000 Hz wall clock. The ACTION for step k must arrive before the tick that ends
step k; the plant integrates step k as soon as it does (the physics is the same, the 40 µs
integration leaves the critical path) and sends SENSOR k+1 on the tick. An ACTION not in by
then is a missed deadline: the plant integrates with the held action (zero-order hold), or zero
torque (the safe action) if the edge has been silent for ``watchdog_s``. Each SENSOR carries
the action integrated over the step before it, so the edge learns from what was applied. A tick that starts
more than a period late is an overrun. Runs of consecutive missed deadlines (the plant open
loop for that long) are counted by length, and those of ``BURST_STEPS`` or more are logged
with their first step; a reset (damage) within ``STALL_WINDOW`` steps of the end of one is
reported with it. A host that starves the edge shows up here, not as a mystery.
A damage event (|E| > 90°) is the edge's to detect: its ACTION then carries the reset flag and
the plant restarts from rest for the next step (a new single life). Each SENSOR carries the
time since the life began (0.0 on a life's first reading), which is how the edge knows the
reset happened; a reset flag on a late ACTION is honoured too (unless it is from before the
last reset), and the edge repeats the request until it sees the new life (edge/lives.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from crl2rt.config import Config
from crl2rt.errors import PlantInputError, ProtocolError
from crl2rt.plant.simulator import Plant
from crl2rt.protocol import messages
from crl2rt.protocol.wire import MsgType
from crl2rt.runtime.peers import Peers


@dataclass
class PlantCounters:
    steps: int = 0
    resends: int = 0
    bad_actions: int = 0
    stale_actions: int = 0
    missed_deadlines: int = 0
    overruns: int = 0
    watchdog_zero: int = 0
    resets: int = 0
    # runs of consecutive missed deadlines by length: 1, 2, 3-4, 5-8, 9-16, 17+
    miss_runs: list[int] = field(default_factory=lambda: [0] * len(RUN_BINS))
    longest_miss_run: int = 0
    resets_after_stall: int = 0  # resets within STALL_WINDOW steps of a run of BURST_STEPS+


RUN_BINS = ("1", "2", "3-4", "5-8", "9-16", "17+")
BURST_STEPS = 5  # a run of missed deadlines this long is logged with its step
MAX_EVENTS = 100
STALL_WINDOW = 100  # steps after a burst in which a reset is put down to it


class PlantRole:
    def __init__(self, cfg: Config, peers: Peers, pacing: str = "lockstep", steps: int | None = None,
                 resend_s: float = 0.05, watchdog_s: float = 0.25, spin_s: float = 0.0) -> None:
        if pacing not in ("lockstep", "realtime"):
            raise ValueError(f"pacing must be lockstep or realtime, got {pacing!r}")
        self.cfg, self.peers, self.pacing, self.max_steps = cfg, peers, pacing, steps
        self.plant = Plant(cfg)
        self.plant.step(np.zeros(4))  # compile the integrator now, not on the first tick
        self.plant.reset()
        self.resend_s, self.watchdog_s = resend_s, watchdog_s
        self.spin_s = spin_s  # realtime: spin (not sleep) this long before each tick
        self.counters = PlantCounters()
        self._miss_run, self._miss_start = 0, 0  # consecutive missed deadlines, the first's step
        self.miss_bursts: list[dict] = []  # the first MAX_EVENTS runs of BURST_STEPS or more
        self._last_burst: dict | None = None
        self.reset_events: list[dict] = []  # the first MAX_EVENTS resets, with the run before
        self.k = 0
        self.action = np.zeros(4)  # the action held (ACTION k's, once it is in)
        self.applied = np.zeros(4)  # the action the last step integrated
        self._action_step = -1  # the step the held action was computed for
        self._reset_next = False
        self._life_start = 0  # the step the current life began at
        self._t_start: float | None = None
        self._t_end: float | None = None
        self._last_sent = -math.inf

    def _send_sensor(self, now: float) -> None:
        phi = self.plant.phi
        life_time = (self.k - self._life_start) * self.cfg.sim.dt
        self.peers.send("edge", MsgType.SENSOR,
                        messages.encode_sensor(self.k, life_time, phi, self.applied), now)
        self._last_sent = now

    def _integrate(self) -> None:
        if self._reset_next:  # the edge saw damage: a new life starts from rest
            self._reset_next = False
            self.plant.reset()
            self.action[:] = 0.0  # a new life starts from rest, with no action held
            self.applied[:] = 0.0
            self.counters.resets += 1
            burst = self._recent_burst()
            self.counters.resets_after_stall += burst is not None
            if len(self.reset_events) < MAX_EVENTS:
                self.reset_events.append({"step": self.k, "after_miss_burst": burst})
            self.k += 1
            self.counters.steps += 1
            self._life_start = self.k
            return
        try:
            self.plant.step(self.action)
        except PlantInputError:
            self.counters.bad_actions += 1
            self.action[:] = 0.0
            self.plant.step(self.action)
        self.applied[:] = self.action  # what step k integrated, reported in SENSOR k+1
        self.k += 1
        self.counters.steps += 1

    def _take_actions(self, now: float) -> bool:
        """Apply ACTIONs from the edge; True if the one for the current step arrived."""
        got = False
        for link, header, payload in self.peers.poll(now):
            if header.msg_type != MsgType.ACTION:
                continue
            try:
                step, _version, _mode, _source, flags, action = messages.decode_action(payload)
            except ProtocolError as exc:
                link.rx.reject(exc.reason)
                continue
            if step != self.k:  # a re-sent or late ACTION for a step already taken
                self.counters.stale_actions += 1
                if flags & messages.ACTION_RESET and self._life_start <= step < self.k:
                    self._reset_next = True  # damage in this life: reset at the next step
                continue
            self.action[:] = action
            self._reset_next = self._reset_next or bool(flags & messages.ACTION_RESET)
            self._action_step = step
            got = True
        return got

    def _end_miss_run(self) -> None:
        n, c = self._miss_run, self.counters
        self._miss_run = 0
        c.miss_runs[min(max(n - 1, 0).bit_length(), len(RUN_BINS) - 1)] += 1
        c.longest_miss_run = max(c.longest_miss_run, n)
        if n >= BURST_STEPS:
            self._last_burst = {"step": self._miss_start, "steps": n}
            if len(self.miss_bursts) < MAX_EVENTS:
                self.miss_bursts.append(self._last_burst)

    def _recent_burst(self) -> dict | None:
        """The run of BURST_STEPS or more missed deadlines that ended in the last STALL_WINDOW steps."""
        if self._miss_run >= BURST_STEPS:
            return {"step": self._miss_start, "steps": self._miss_run}
        last = self._last_burst
        if last and self.k - (last["step"] + last["steps"]) <= STALL_WINDOW:
            return last
        return None

    @property
    def done(self) -> bool:
        return self.max_steps is not None and self.k >= self.max_steps

    def run(self, clock: Callable[[], float], stop: Callable[[], bool], on_status=None) -> None:
        """Handshake with the edge, then pace until ``steps`` or ``stop()``."""
        self._clock = clock
        peers = self.peers
        while not peers.ready("edge"):
            if stop():
                return
            now = clock()
            peers.say_hello(now)
            for _ in peers.poll(now):
                pass
            peers.wait(0.05, clock())
        self.plant.reset()
        now = clock()
        self._t_start = now
        self._send_sensor(now)
        last_status = now
        period = self.cfg.sim.dt
        next_tick = now + period
        integrated = False  # realtime: step k already integrated, its SENSOR due at the tick
        while not stop() and not self.done and not peers.links["edge"].said_bye:
            now = clock()
            if self.pacing == "lockstep":
                if self._take_actions(now):
                    self._integrate()
                    self._send_sensor(clock())
                    continue
                if now - self._last_sent > self.resend_s:
                    self.counters.resends += 1
                    self._send_sensor(now)
                peers.wait(self.resend_s / 4, clock())
            else:
                self._take_actions(now)
                if not integrated and self._action_step == self.k:
                    self._integrate()  # step k's interval, computed ahead of the tick that ends it
                    integrated = True
                    now = clock()
                if now < next_tick:
                    if next_tick - now > self.spin_s:  # sleep, but wake early and spin the rest
                        peers.wait(next_tick - now - self.spin_s, now)
                    continue
                if not integrated:  # no ACTION for step k: the held action, or zero if silent
                    self.counters.missed_deadlines += 1
                    if not self._miss_run:
                        self._miss_start = self.k
                    self._miss_run += 1
                    if now - peers.links["edge"].last_heard > self.watchdog_s:
                        self.action[:] = 0.0
                        self.counters.watchdog_zero += 1
                    self._integrate()
                elif self._miss_run:
                    self._end_miss_run()
                self._send_sensor(clock())
                integrated = False
                next_tick += period
                if clock() > next_tick + period:  # more than a whole step late: resynchronise
                    self.counters.overruns += 1
                    next_tick = clock() + period
            if on_status is not None and now - last_status >= 1.0:
                last_status = now
                on_status(self.report())
        if self._miss_run:
            self._end_miss_run()
        self._t_end = clock()
        peers.bye(self._t_end)

    def report(self) -> dict:
        c = self.counters
        wall = 0.0
        if self._t_start is not None:
            wall = (self._t_end if self._t_end is not None else self._clock()) - self._t_start
        return {"role": "plant", "pacing": self.pacing, "steps": self.k, "wall_s": wall,
                "control_hz": self.k / wall if wall > 0 else 0.0,
                "resends": c.resends, "bad_actions": c.bad_actions,
                "stale_actions": c.stale_actions, "missed_deadlines": c.missed_deadlines,
                "overruns": c.overruns, "watchdog_zero": c.watchdog_zero, "resets": c.resets,
                "miss_runs": dict(zip(RUN_BINS, c.miss_runs, strict=True)),
                "longest_miss_run": c.longest_miss_run, "resets_after_stall": c.resets_after_stall,
                "miss_bursts": self.miss_bursts, "reset_events": self.reset_events,
                **self.peers.counters()}
