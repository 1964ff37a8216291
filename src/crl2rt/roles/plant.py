"""The plant role core, sans-IO: the simulator behind the wire, in each pacing.

lockstep and sync: one step per ACTION. SENSOR k goes out; when ACTION k arrives the plant
integrates one dt and sends SENSOR k+1. A SENSOR is re-sent if no ACTION comes within
``resend_s``; an edge silent for ``peer_timeout_s`` ends the run (``failure``). (sync differs
from lockstep at the edge, which holds each ACTION that closes a TRANSITIONS batch until the
cloud has answered it: roles/edge.py.)
realtime: a 2000 Hz clock. The ACTION for step k must arrive before the tick that ends step k;
the plant integrates step k as soon as it does and sends SENSOR k+1 on the tick. An ACTION not
in by then is a missed deadline: the plant integrates with the held action (zero-order hold),
or zero torque (the safe action) if the edge has been silent for ``watchdog_s``. A tick handled
more than a period late is an overrun. Runs of consecutive missed deadlines are counted by
length, those of ``BURST_STEPS`` or more logged with their first step; a reset (damage) within
``STALL_WINDOW`` steps of the end of one is reported with it.
Each SENSOR carries the action integrated over the step before it and the time since the life
began (0.0 on a life's first reading). A damage event (|E| > 90°) is the edge's to detect: its
ACTION then carries the reset flag and the plant restarts from rest for the next step; a reset
flag on a late ACTION of the current life is honoured too (edge/lives.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from crl2rt.config import Config
from crl2rt.errors import PlantInputError, ProtocolError
from crl2rt.plant.simulator import Plant
from crl2rt.protocol import messages
from crl2rt.protocol.wire import MsgType
from crl2rt.roles.core import RoleCore, earliest
from crl2rt.roles.links import Links
from crl2rt.roles.pacing import check_pacing

RUN_BINS = ("1", "2", "3-4", "5-8", "9-16", "17+")
BURST_STEPS = 5  # a run of missed deadlines this long is logged with its step
MAX_EVENTS = 100
STALL_WINDOW = 100  # steps after a burst in which a reset is put down to it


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


class PlantCore(RoleCore):
    """The plant behind ``links`` (one peer, "edge"), for ``steps`` steps (None: until stopped)."""

    def __init__(self, cfg: Config, links: Links, pacing: str = "lockstep", steps: int | None = None,
                 resend_s: float | None = None, watchdog_s: float = 0.25, peer_timeout_s: float = 10.0,
                 integrator: str | None = None) -> None:
        self.cfg, self.links, self.pacing = cfg, links, check_pacing(pacing)
        self.max_steps = steps
        self.plant = Plant(cfg, integrator)
        self.plant.step(np.zeros(4))  # compile the integrator now, not on the first tick
        self.plant.reset()
        self.period = cfg.sim.dt
        if resend_s is None:  # in sync the edge may wait for the cloud: no hurry to re-send
            resend_s = 0.05 if pacing == "sync" else 0.002
        self.resend_s, self.watchdog_s, self.peer_timeout_s = resend_s, watchdog_s, peer_timeout_s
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
        self.started_at: float | None = None
        self.ended_at: float | None = None
        self.finished = False
        self.failure: str | None = None  # why the run ended early (a silent edge)
        self._last_sent = -math.inf
        self._next_tick = math.inf
        self._integrated = False  # realtime: step k integrated ahead, its SENSOR due at the tick

    @property
    def done(self) -> bool:
        return self.max_steps is not None and self.k >= self.max_steps

    # -- driver interface -------------------------------------------------------------------
    def get_timer(self) -> float | None:
        if self.finished:
            return None
        if self.started_at is None:
            return earliest(self.links.hello_timer(), self.links.next_due())
        if self.pacing == "realtime":
            return earliest(self._next_tick, self.links.next_due())
        edge = self.links.links["edge"]
        return earliest(self._last_sent + self.resend_s, edge.last_heard + self.peer_timeout_s,
                         self.links.next_due())

    def handle_timer(self, now: float) -> None:
        if self.finished:
            return
        self._take_due(now)
        if self.started_at is None:
            self.links.say_hello(now)
        elif self.pacing == "realtime":
            if now >= self._next_tick:
                self._tick(now)
        elif now - self.links.links["edge"].last_heard > self.peer_timeout_s:
            self.failure = (f"the edge has been silent for {self.peer_timeout_s:g} s "
                            f"(at step {self.k}; --peer-timeout-s sets how long)")
            self.stop(now)
            return
        elif now - self._last_sent >= self.resend_s:
            self.counters.resends += 1
            self._send_sensor(now)
        self._after(now)

    def stop(self, now: float, reason: str = "stop") -> None:
        """End the run: the open miss run closed, BYE to the edge."""
        if self.finished:
            return
        if self._miss_run:
            self._end_miss_run()
        self.finished = True
        self.ended_at = now
        self.links.bye(now, self.failure or reason)

    # -- the steps --------------------------------------------------------------------------
    def _after(self, now: float) -> None:
        if self.finished:
            return
        if self.started_at is None and self.links.ready("edge"):
            self._begin(now)
        if self.done or self.links.links["edge"].said_bye:
            self.stop(now)

    def _begin(self, now: float) -> None:
        self.plant.reset()
        self.started_at = now
        self._next_tick = now + self.period
        self._send_sensor(now)

    def _send_sensor(self, now: float) -> None:
        life_time = (self.k - self._life_start) * self.period
        self.links.send("edge", MsgType.SENSOR,
                        messages.encode_sensor(self.k, life_time, self.plant.phi, self.applied), now)
        self._last_sent = now

    def _on_message(self, link, header, payload, now: float) -> None:
        msg_type = header.msg_type
        if msg_type != MsgType.ACTION:
            link.rx.reject("unexpected")
            return
        try:
            step, _version, _mode, _source, flags, action = messages.decode_action(payload)
        except ProtocolError as exc:
            link.rx.reject(exc.reason)
            return
        if self.started_at is None or self.finished:
            return
        if step != self.k:  # a re-sent or late ACTION for a step already taken
            self.counters.stale_actions += 1
            if flags & messages.ACTION_RESET and self._life_start <= step < self.k:
                self._reset_next = True  # damage in this life: reset at the next step
            return
        self.action[:] = action
        self._reset_next = self._reset_next or bool(flags & messages.ACTION_RESET)
        self._action_step = step
        if self.pacing != "realtime":
            self._integrate()
            if not self.done:
                self._send_sensor(now)
        elif not self._integrated:
            self._integrate()  # step k's interval, computed ahead of the tick that ends it
            self._integrated = True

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

    def _tick(self, now: float) -> None:
        """realtime: the tick that ends step k (the held or zero action if ACTION k is late)."""
        c = self.counters
        if not self._integrated:
            c.missed_deadlines += 1
            if not self._miss_run:
                self._miss_start = self.k
            self._miss_run += 1
            if now - self.links.links["edge"].last_heard > self.watchdog_s:
                self.action[:] = 0.0
                c.watchdog_zero += 1
            self._integrate()
        elif self._miss_run:
            self._end_miss_run()
        self._integrated = False
        self._next_tick += self.period
        if now > self._next_tick + self.period:  # more than a whole step late: resynchronise
            c.overruns += 1
            self._next_tick = now + self.period
        if not self.done:
            self._send_sensor(now)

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

    def status(self, now: float) -> dict:
        return self.report(now)

    def report(self, now: float) -> dict:
        c = self.counters
        wall = 0.0
        if self.started_at is not None:
            wall = (self.ended_at if self.ended_at is not None else now) - self.started_at
        return {"role": "plant", "pacing": self.pacing, "steps": self.k, "wall_s": wall,
                "control_hz": self.k / wall if wall > 0 else 0.0,
                "resends": c.resends, "bad_actions": c.bad_actions,
                "stale_actions": c.stale_actions, "missed_deadlines": c.missed_deadlines,
                "overruns": c.overruns, "watchdog_zero": c.watchdog_zero, "resets": c.resets,
                "miss_runs": dict(zip(RUN_BINS, c.miss_runs, strict=True)),
                "longest_miss_run": c.longest_miss_run, "resets_after_stall": c.resets_after_stall,
                "miss_bursts": self.miss_bursts, "reset_events": self.reset_events,
                "failure": self.failure, **self.links.counters()}
