"""The plant core against a scripted edge, by hand on a manual clock (no ports, no sleeps):
lockstep steps once per ACTION and re-sends its SENSOR on its timer, a silent edge ends a
lockstep run with a failure and a BYE; realtime ticks, counts missed deadlines (the held
action applied, zero torque once the edge is silent past the watchdog) and overruns."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from crl2rt.config import load_config
from crl2rt.plant.simulator import Plant
from crl2rt.protocol import messages
from crl2rt.protocol.wire import MsgType
from crl2rt.roles.links import Links
from crl2rt.roles.plant import PlantCore

PLANT, EDGE = ("10.0.0.1", 9100), ("10.0.0.2", 9101)
DT = 5e-4
TICK_S = 1e-6


def _action(k: int) -> np.ndarray:
    return np.full(4, 0.01 * (1 + k % 7))  # never zero: the safe action is told apart


class ScriptedEdge:
    """A plant core and an edge's links: ``answer_after_us(k)`` is how long after SENSOR k
    the edge answers (None: never); ACTIONs for the steps in ``reset_at`` carry the reset flag."""

    def __init__(self, pacing: str, steps: int, answer_after_us=lambda k: 100, reset_at=(),
                 **plant_args) -> None:
        self.cfg = load_config(condition="load1-60hz")
        h = self.cfg.hash()
        self.plant = PlantCore(self.cfg, Links("plant", h, {"edge": EDGE}, pacing=pacing), pacing,
                               steps, **plant_args)
        self.edge = Links("edge", h, {"plant": PLANT}, pacing=pacing)
        self.answer_after_us, self.reset_at = answer_after_us, set(reset_at)
        self.now = 0.0
        self.due: list[tuple[float, int]] = []
        self.sensors: list[tuple[float, int, float, tuple]] = []  # (now, k, life time, applied)
        self.stall: tuple[int, float] | None = None  # at step k, the driver sleeps this long

    def _to_edge(self) -> None:
        for data, _to in self.plant.links.take_datagrams():
            for _link, header, payload in self.edge.receive(data, PLANT, self.now):
                assert header.msg_type == MsgType.SENSOR
                k, life_time, _phi, applied = messages.decode_sensor(payload)
                self.sensors.append((self.now, k, life_time, applied))
                delay = self.answer_after_us(k)
                if delay is not None:
                    heapq.heappush(self.due, (self.now + delay * 1e-6, k))

    def _answer(self) -> None:
        while self.due and self.due[0][0] <= self.now:
            _, k = heapq.heappop(self.due)
            flags = messages.ACTION_RESET if k in self.reset_at else 0
            self.edge.send("plant", MsgType.ACTION,
                           messages.encode_action(k, 1, 2, 0, _action(k), flags), self.now)
        for data, _to in self.edge.take_datagrams():
            self.plant.receive_datagram(data, EDGE, self.now)

    def run(self, until=lambda: False) -> PlantCore:
        plant = self.plant
        self.edge.say_hello(0.0)
        self._answer()
        while not plant.finished and not until():
            self._to_edge()
            timer = plant.get_timer()
            t = min(math.inf if timer is None else timer, self.due[0][0] if self.due else math.inf)
            assert t < math.inf, "nothing left to happen"
            if self.stall is not None and plant.k >= self.stall[0]:
                t, self.stall = t + self.stall[1], None
            # a timer due and handled without effect (its deadline rounds a hair early): the
            # clock's least step, as drivers/inprocess.Network does
            self.now = max(self.now + TICK_S, t) if t <= self.now else t
            self._answer()
            timer = plant.get_timer()
            if timer is not None and timer <= self.now:
                plant.handle_timer(self.now)
        self._to_edge()
        return plant

    def applied(self) -> dict[int, tuple]:
        """Per SENSOR step, the action the plant reports it integrated over the step before."""
        return {k: applied for _t, k, _life, applied in self.sensors}


# -- lockstep ------------------------------------------------------------------------------

def test_lockstep_steps_once_per_action_and_integrates_exactly_that_action():
    s = ScriptedEdge("lockstep", 200)
    plant = s.run()
    assert plant.finished and plant.failure is None and plant.k == 200
    assert [k for _t, k, _l, _a in s.sensors] == list(range(200))  # SENSOR k+1 after ACTION k
    assert plant.counters.resends == 0 and plant.counters.missed_deadlines == 0
    ref = Plant(s.cfg)
    for k in range(200):
        ref.step(_action(k))
        assert k == 199 or s.applied()[k + 1] == tuple(_action(k))
    np.testing.assert_array_equal(plant.plant.phi, ref.phi)
    # the clock never ticks by itself: each step took the edge's 100 µs
    assert plant.report(s.now)["wall_s"] == pytest.approx(200 * 100e-6)


def test_lockstep_re_sends_the_sensor_on_its_timer_until_an_action_comes():
    # the first SENSOR 5 goes unanswered (its ACTION was lost): 2 ms later it is re-sent, and
    # the re-sent reading's ACTION moves the plant on
    fives = []

    def answer(k):
        if k == 5:
            fives.append(k)
            return None if len(fives) == 1 else 100
        return 100

    s = ScriptedEdge("lockstep", 20, answer)
    plant = s.run(until=lambda: bool(fives))
    assert plant.get_timer() == pytest.approx(s.now + 0.002)
    plant = s.run()
    sent = [t for t, k, _l, _a in s.sensors if k == 5]
    assert len(sent) == 2 and sent[1] - sent[0] == pytest.approx(0.002)
    assert plant.counters.resends == 1 and plant.counters.stale_actions == 0 and plant.k == 20
    assert [k for _t, k, _l, _a in s.sensors] == [*range(6), *range(5, 20)]


def test_lockstep_a_duplicated_action_moves_the_plant_once():
    s = ScriptedEdge("lockstep", 30, lambda k: 100)
    s.run(until=lambda: s.plant.k >= 10)
    k = s.plant.k
    for _ in range(2):  # ACTION k - 1 again, twice: steps already taken
        s.edge.send("plant", MsgType.ACTION,
                    messages.encode_action(k - 1, 1, 2, 0, _action(k - 1)), s.now)
    s._answer()
    assert s.plant.k == k and s.plant.counters.stale_actions == 2
    s.run()
    assert s.plant.k == 30


def test_lockstep_a_silent_edge_ends_the_run_with_a_failure_and_a_bye():
    # the edge answers steps 0-9 and then dies: the plant re-sends SENSOR 10 every 2 ms and,
    # 50 ms after it last heard the edge, gives up instead of re-sending forever (issue 25)
    s = ScriptedEdge("lockstep", 1000, lambda k: 100 if k < 10 else None, peer_timeout_s=0.05)
    plant = s.run()
    assert plant.finished and plant.k == 10
    assert "silent" in plant.failure and "step 10" in plant.failure
    assert 24 <= plant.counters.resends <= 25  # 2 ms apart, until 50 ms after the last ACTION
    assert s.edge.links["plant"].said_bye and plant.get_timer() is None
    assert plant.report(s.now)["failure"] == plant.failure
    assert plant.ended_at - plant.links.links["edge"].last_heard == pytest.approx(0.05, abs=1e-5)


def test_lockstep_a_reset_flag_restarts_the_plant_from_rest_for_the_next_step():
    s = ScriptedEdge("lockstep", 40, reset_at={20})
    plant = s.run()
    assert plant.counters.resets == 1 and plant.reset_events[0]["step"] == 20  # not integrated
    life = {k: life_time for _t, k, life_time, _a in s.sensors}
    assert life[20] == pytest.approx(20 * DT) and life[21] == 0.0 and life[22] == DT
    assert s.applied()[21] == (0.0,) * 4  # a new life reports no action held


# -- realtime ------------------------------------------------------------------------------

def test_realtime_every_deadline_met_when_the_edge_answers_in_time():
    s = ScriptedEdge("realtime", 200, lambda k: 100)
    plant = s.run()
    c = plant.counters
    assert c.steps == 200 and c.missed_deadlines == 0 and c.stale_actions == 0 and c.overruns == 0
    ticks = np.diff([t for t, _k, _l, _a in s.sensors])
    np.testing.assert_allclose(ticks, DT, atol=1e-9)  # SENSOR k+1 on the tick, whatever the edge


def test_realtime_late_and_missing_actions_are_missed_deadlines_and_the_held_action_applies():
    late, missing = {10, 50, 51}, {20, 90}
    s = ScriptedEdge("realtime", 120, lambda k: None if k in missing else 700 if k in late else 100)
    plant = s.run()
    reported = s.applied()
    assert plant.counters.missed_deadlines == len(late) + len(missing)
    assert plant.counters.stale_actions == len(late)  # they came, after their tick
    # the same physics as a plant fed action k-1 (held) on the missed steps, and each SENSOR
    # k + 1 says which action step k integrated
    ref = Plant(s.cfg)
    held = np.zeros(4)
    for k in range(120):
        if k not in late | missing:
            held = _action(k)
        ref.step(held)
        assert k == 119 or reported[k + 1] == tuple(held), k
    np.testing.assert_allclose(plant.plant.phi, ref.phi, atol=1e-12)
    assert reported[0] == (0.0,) * 4


def test_realtime_a_silent_edge_gets_zero_torque_after_the_watchdog():
    # the edge answers steps 0-49, then nothing: the held action until 0.1 s of silence, then
    # zero torque (the safe action) on every missed step
    s = ScriptedEdge("realtime", 500, lambda k: 100 if k < 50 else None, watchdog_s=0.1)
    plant = s.run()
    c = plant.counters
    assert c.steps == 500 and c.missed_deadlines == 450
    applied = s.applied()
    zero_from = min(k for k in range(51, 500) if applied[k] == (0.0,) * 4)
    assert all(applied[k] == tuple(_action(49)) for k in range(51, zero_from))  # held
    assert all(applied[k] == (0.0,) * 4 for k in range(zero_from, 500))
    assert (zero_from - 50) * DT == pytest.approx(0.1, abs=2 * DT)
    assert c.watchdog_zero == 500 - zero_from + 1


def test_realtime_a_tick_handled_late_is_an_overrun_and_the_clock_resynchronises():
    s = ScriptedEdge("realtime", 100, lambda k: 100)
    s.stall = (50, 0.005)  # the driver does not run for 5 ms (ten periods) at step 50
    plant = s.run()
    c = plant.counters
    assert c.steps == 100 and c.overruns == 1
    ticks = np.diff([t for t, _k, _l, _a in s.sensors])
    assert (ticks > 5 * DT).sum() == 1  # one gap ...
    assert np.sum(np.abs(ticks - DT) < 1e-9) == len(ticks) - 1  # ... then a period apart again


def test_realtime_runs_of_missed_deadlines_are_counted_by_length_and_a_reset_after_one_names_it():
    missing = {*range(20, 27), 40, 41, 60, *range(80, 91)}  # runs of 7, 2, 1 and 11 steps
    s = ScriptedEdge("realtime", 320, lambda k: None if k in missing else 100, reset_at={95, 300})
    plant = s.run()
    report = plant.report(s.now)
    assert report["miss_runs"] == {"1": 1, "2": 1, "3-4": 0, "5-8": 1, "9-16": 1, "17+": 0}
    assert report["longest_miss_run"] == 11
    assert report["miss_bursts"] == [{"step": 20, "steps": 7}, {"step": 80, "steps": 11}]
    # damage 5 steps after the 11-step run is put down to it; 209 steps after, to nothing
    assert report["reset_events"] == [{"step": 95, "after_miss_burst": {"step": 80, "steps": 11}},
                                      {"step": 300, "after_miss_burst": None}]
    assert plant.counters.resets == 2 and plant.counters.missed_deadlines == len(missing)


def test_realtime_a_late_reset_request_of_this_life_resets_the_plant_and_the_next_life_starts_at_zero():
    # step 30's request comes late: after its tick, and after step 31's ACTION, so the plant
    # integrates 30 and 31 and resets on the step after (32); step 60's comes on time
    s = ScriptedEdge("realtime", 100, lambda k: 700 if k == 30 else 100, reset_at={30, 60})
    plant = s.run()
    assert plant.counters.resets == 2 and plant.counters.stale_actions == 1
    assert [e["step"] for e in plant.reset_events] == [32, 60]
    life = {k: life_time for _t, k, life_time, _a in s.sensors}
    assert life[0] == 0.0 and life[32] == 32 * DT
    assert life[33] == 0.0 and life[34] == DT  # the new life's first and second readings
    assert life[61] == 0.0 and life[99] == 38 * DT
