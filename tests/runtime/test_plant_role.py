"""The plant role in realtime pacing against a scripted edge, through the in-memory network and
a manual clock: deadlines met and missed are counted exactly, the held action is applied."""

from __future__ import annotations

import numpy as np

from crl2rt.config import load_config
from crl2rt.plant.simulator import Plant
from crl2rt.protocol import messages
from crl2rt.protocol.wire import MsgType
from crl2rt.runtime.peers import Peers
from crl2rt.runtime.plant_role import PlantRole

from .memlink import MemoryNetwork

PLANT, EDGE = ("10.0.0.1", 9100), ("10.0.0.2", 9101)
TICK_US = 20  # the manual clock advances this much on every reading


def _run(steps: int, answer_after_us, reset_at=(), seen=None,
         applied=None) -> tuple[PlantRole, list[np.ndarray]]:
    """``answer_after_us(k)``: µs after SENSOR k the edge answers, or None for never; the ACTIONs
    for the steps in ``reset_at`` carry the reset flag (the edge saw damage); ``seen`` gets
    (step, life time) of every SENSOR, and ``applied`` the applied action it reports."""
    cfg = load_config(condition="load1-60hz")
    net = MemoryNetwork()
    plant_peers = Peers("plant", cfg.hash(), PLANT, {"edge": EDGE}, endpoint=net.endpoint(PLANT))
    edge = Peers("edge", cfg.hash(), EDGE, {"plant": PLANT}, endpoint=net.endpoint(EDGE))
    role = PlantRole(cfg, plant_peers, "realtime", steps)
    t = [0.0]
    due: list[tuple[float, int]] = []
    actions = []

    def clock() -> float:  # every reading moves time on and lets the scripted edge act
        t[0] += TICK_US * 1e-6
        for _link, header, payload in edge.poll(t[0]):
            if header.msg_type == MsgType.SENSOR:
                k, life_time, _, action = messages.decode_sensor(payload)
                if seen is not None:
                    seen.append((k, life_time))
                if applied is not None:
                    applied[k] = action
                delay = answer_after_us(k)
                if delay is not None:
                    due.append((t[0] + delay * 1e-6, k))
        for when, k in [d for d in due if d[0] <= t[0]]:
            due.remove((when, k))
            a = np.full(4, 0.01 * (k % 7))
            actions.append(a)
            flags = messages.ACTION_RESET if k in reset_at else 0
            edge.send("plant", MsgType.ACTION, messages.encode_action(k, 1, 2, 0, a, flags), t[0])
        return t[0]

    edge.say_hello(0.0)
    role.run(clock, lambda: False)
    return role, actions


def test_every_deadline_met_when_the_edge_answers_in_time():
    role, _ = _run(200, lambda k: 100)
    assert role.counters.steps == 200
    assert role.counters.missed_deadlines == 0 and role.counters.stale_actions == 0


def test_late_and_missing_actions_are_missed_deadlines_and_the_held_action_applies():
    late, missing = {10, 50, 51}, {20, 90}
    reported = {}
    role, _ = _run(120, lambda k: None if k in missing else 700 if k in late else 100,
                   applied=reported)
    assert role.counters.missed_deadlines == len(late) + len(missing)
    assert role.counters.stale_actions == len(late)  # they came, after their tick
    # the same physics as a plant fed action k-1 (held) on the missed steps, and each SENSOR
    # k + 1 says which action step k integrated
    cfg = load_config(condition="load1-60hz")
    ref = Plant(cfg)
    held = np.zeros(4)
    for k in range(120):
        if k not in late | missing:
            held = np.full(4, 0.01 * (k % 7))
        ref.step(held)
        assert k == 119 or reported[k + 1] == tuple(held), k
    np.testing.assert_allclose(role.plant.phi, ref.phi, atol=1e-12)
    assert reported[0] == (0.0,) * 4


def test_runs_of_missed_deadlines_are_counted_by_length_and_a_reset_after_one_names_it():
    missing = {*range(20, 27), 40, 41, 60, *range(80, 91)}  # runs of 7, 2, 1 and 11 steps
    role, _ = _run(320, lambda k: None if k in missing else 100, reset_at={95, 300})
    report = role.report()
    assert report["miss_runs"] == {"1": 1, "2": 1, "3-4": 0, "5-8": 1, "9-16": 1, "17+": 0}
    assert report["longest_miss_run"] == 11
    assert report["miss_bursts"] == [{"step": 20, "steps": 7}, {"step": 80, "steps": 11}]
    # damage 5 steps after the 11-step run is put down to it; 209 steps after, to nothing
    assert report["reset_events"] == [{"step": 95, "after_miss_burst": {"step": 80, "steps": 11}},
                                      {"step": 300, "after_miss_burst": None}]
    assert role.counters.resets == 2 and role.counters.missed_deadlines == len(missing)


def test_a_late_reset_request_of_this_life_resets_the_plant_and_the_next_life_starts_at_zero():
    seen = []
    # step 30's request comes late: after its tick, and after step 31's ACTION, so the plant
    # integrates 30 and 31 and resets on the step after (32); step 60's comes on time
    role, _ = _run(100, lambda k: 700 if k == 30 else 100, reset_at={30, 60}, seen=seen)
    assert role.counters.resets == 2 and role.counters.stale_actions == 1
    assert [e["step"] for e in role.reset_events] == [32, 60]
    life = dict(seen)
    assert life[0] == 0.0 and life[32] == 32 * 5e-4
    assert life[33] == 0.0 and life[34] == 5e-4  # the new life's first and second readings
    assert life[61] == 0.0 and life[99] == 38 * 5e-4
