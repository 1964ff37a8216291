"""The three role cores in one process (drivers/inprocess.py, ``crl2rt run`` and the experiment
matrix): deterministic for a seed, the same reference in both modes, learning that beats the
controller alone, and over faulty links every fault counted and survived, every damage one
plant reset and one new life, every row carrying the action the plant applied."""

from __future__ import annotations

import json

import numpy as np
import pytest

from crl2rt.config import load_config
from crl2rt.drivers import inprocess
from crl2rt.drivers.classical import run_classical
from crl2rt.protocol import rows as tr
from crl2rt.protocol.faults import FaultSpec

pytest.importorskip("torch")

SMALL = {"composer.segment_steps": 200, "learner.critic_batch": 64, "runner.publish_every": 20}
MIX = FaultSpec.parse("loss=0.1,dup=0.05,reorder=0.05,corrupt=0.01")
FRAMING = ("crc", "length", "version", "magic", "type", "truncated", "oversize", "hmac")


def test_crl2rt_run_is_deterministic_and_interleaves(cfg):
    # the guard off: in so short a run its probe would hold the first weights off (edge/guard.py)
    small = cfg.replace(**SMALL, **{"edge.guard_window_steps": 0})
    steps = 800
    a = inprocess.run(small, "pid", steps, device="cpu")
    b = inprocess.run(small, "pid", steps, device="cpu")
    assert np.array_equal(a.costs, b.costs) and np.array_equal(a.versions, b.versions)
    s = a.summary()
    assert s["pacing"] == "sync" and s["steps"] == steps
    # one update per row, from the learner's start_step on, every 20 a version installed
    assert steps - small.learner.start_step - 2 <= s["updates"] <= steps
    assert s["weights_installed"] >= steps // 20 - 2
    # the last batch too reached the cloud; the rows before the first weights are no segment's
    assert s["learner"]["segments"] == int(np.sum(~np.isin(a.sources, tr.ALONE_SOURCES))) // 200
    # once weights are in, the paper's schedule: odd steps actor (or its fallback), but for
    # the step that installed the first weights, a classical slot (a batch closes every 4th
    # row, so the weights that came with its answer are in from the odd step after it)
    installed = a.versions > 0
    first = int(np.argmax(installed))
    assert a.steps_of_rows[first] % 4 == 1 and a.sources[first] == 0
    odd = np.arange(steps) % 2 == 1
    after = installed & (np.arange(steps) > first)
    assert np.all(a.sources[after & odd] != 0) and np.all(a.sources[installed & ~odd] == 0)


def test_the_driver_times_where_a_run_goes_without_changing_it(cfg):
    import time

    small = cfg.replace(**SMALL, **{"edge.guard_window_steps": 0})
    plain = inprocess.run(small, "pid", 600, device="cpu")
    timed = inprocess.run(small, "pid", 600, device="cpu", clock_ns=time.perf_counter_ns)
    assert np.array_equal(plain.costs, timed.costs) and plain.updates == timed.updates
    spent = timed.wire["spent_s"]
    assert set(spent) == {"plant", "edge", "cloud", "train"}
    assert all(v > 0 for v in spent.values()) and not any(plain.wire["spent_s"].values())


def test_both_modes_see_the_same_reference(cfg):
    # without the TICP gain, the two modes are the same loop until the first weights arrive
    small = cfg.replace(**SMALL, **{"edge.ticp": 0.0})
    classical = inprocess.run(small, "pid", 300, classical_only=True)
    crl2rt = inprocess.run(small, "pid", 300, device="cpu")
    first = int(np.argmax(crl2rt.versions > 0))
    assert first > 10
    assert np.array_equal(classical.costs[:first], crl2rt.costs[:first])
    assert not np.array_equal(classical.costs, crl2rt.costs)


def test_run_log_saves_steps_and_summary(cfg, tmp_path):
    log = inprocess.run(cfg, "pid", 500, classical_only=True)
    out = log.save(tmp_path / "run")
    data = np.load(out / "steps.npz")
    assert np.array_equal(data["cost"], log.costs)
    assert np.array_equal(data["step"], np.arange(500))
    # the controller alone: the action in the actor's terms, its deviation, is exactly zero
    assert data["action"].shape == (500, 4) and not data["action"].any()
    summary = json.loads((out / "summary.json").read_text())
    for key in ("cost_last_quarter", "damage_events", "steps", "updates", "pacing", "wire"):
        assert key in summary


def test_a_learner_made_for_another_controller_is_refused(cfg):
    from crl2rt.cloud.learner import Learner

    with pytest.raises(ValueError, match="made for 'pid'"):
        inprocess.run(cfg, "apid", 10, learner=Learner(cfg, "cpu"))


def test_on_a_clean_wire_every_datagram_arrives_and_the_run_is_deterministic(cfg):
    a = inprocess.run(cfg, "pid", 600, classical_only=True, pacing="lockstep")
    b = inprocess.run(cfg, "pid", 600, classical_only=True, pacing="lockstep")
    assert np.array_equal(a.costs, b.costs)
    assert a.wire["rows"]["made"] == 600
    # a clean wire changes nothing: the same costs as the loop without one
    assert np.array_equal(a.costs, run_classical(cfg, "pid", 600).costs)
    links = a.wire["links"]
    assert set(links) == {"plant->edge", "edge->plant"}
    for name, c in links.items():
        assert c["lost"] == 0 and c["rejected"] == 0, name
    # all but the BYE copies that came after their receiver had stopped
    missing = sum(c["sent"] - c["received"] for c in links.values())
    assert missing == a.wire["undeliverable"] == 5  # the edge's 3 and the plant's last 2
    assert links["plant->edge"]["received"] >= 600 + 1  # every SENSOR, and the first BYE


def _faults_counted(r, tail: int = 8) -> None:
    """Every link's faults counted: no corrupted datagram got in, and every datagram sent is
    received, rejected, dropped, or (a few at the end) still in flight or sent to a role that
    had stopped."""
    w = r.wire
    unaccounted = 0
    for name, c in w["links"].items():
        inj, rej = c["injected"], c["rejected_by_reason"]
        assert sum(rej.get(x, 0) for x in FRAMING) == inj.get("corrupted", 0), name  # none got in
        assert rej.get("duplicate", 0) + rej.get("reordered", 0) <= inj.get("duplicated", 0) + \
            inj.get("held_back", 0), name
        left = c["sent"] + inj.get("duplicated", 0) - c["received"] - c["rejected"] - \
            inj.get("dropped", 0)
        assert 0 <= left <= tail, name
        unaccounted += left
        assert c["received"] > 0.7 * c["sent"], name
        assert inj.get("dropped", 0) > 0, name
    assert unaccounted >= w["undeliverable"]


@pytest.mark.slow
@pytest.mark.parametrize("pacing", ["lockstep", "sync"])
def test_the_fault_mix_is_counted_and_survived_and_learning_goes_on(pacing):
    cfg = load_config(condition="load1-60hz")
    steps = 2500
    r = inprocess.run(cfg, "pid", steps, pacing=pacing, faults=MIX, fault_seed=3, device="cpu")
    assert r.damage_events == 0 and r.summary()["weights_installed"] >= 1 and r.updates > 1000
    assert r.wire["plant"]["steps"] == steps and r.wire["plant"]["failure"] is None
    _faults_counted(r)
    rows = r.wire["rows"]
    assert rows["sent"] <= rows["made"]
    if pacing == "sync":  # a batch lost, or its answer, is sent again until answered
        assert rows["received"] == rows["sent"]
    else:  # lossy on the way
        assert rows["received"] < rows["sent"]
    # one update per row trained on, from the learner's start_step on
    assert rows["received"] - cfg.learner.start_step - 2 <= r.updates <= rows["received"]
    if pacing == "sync":  # lost batches and answers are sent again; no hold runs out
        assert r.wire["sync"]["batch_resends"] > 0 and r.wire["sync"]["hold_timeouts"] == 0


def test_under_loss_every_damage_is_one_plant_reset_and_one_new_life():
    # a 10° damage limit so that the PID alone damages the plant hundreds of times; 30 % loss
    # on every link in realtime pacing drops or delays many of the reset requests
    cfg = load_config(condition="load1-60hz", overrides={"task.damage_deg": 10})
    r = inprocess.run(cfg, "pid", 3000, pacing="realtime", faults=FaultSpec.parse("loss=0.3"),
                      fault_seed=1, classical_only=True)
    plant = r.wire["plant"]
    assert plant["steps"] == 3000
    assert plant["missed_deadlines"] > 1000 and r.damage_events > 100
    assert plant["resets"] == r.damage_events  # none lost, none repeated
    assert r.wire["lives"]["started"] - plant["resets"] in (0, 1)  # the first; the last unseen


def test_in_realtime_the_learner_gets_the_actions_the_plant_applied(monkeypatch):
    # realtime pacing and 20 % loss: many ACTIONs miss their deadline and the plant holds the
    # one before; many SENSORs are lost, so the next reading is often a few steps on. Every row
    # the learner gets must carry the action the plant integrated over its step; the direct
    # actor so that the row's action is the plant's action itself
    from crl2rt.cloud.learner import Learner
    from crl2rt.plant.simulator import Plant
    from crl2rt.protocol import rows as tr

    cfg = load_config(condition="load1-60hz", overrides={"edge.actor_mode": "direct",
                                                          "learner.critic_batch": 32})
    integrated, rows = [], {}
    plant_step, observe = Plant.step, Learner.observe

    def step(self, action):
        integrated.append(np.array(action, dtype=float))
        return plant_step(self, action)

    def seen(self, row):
        rows[int(row[tr.STEP])] = row[-4:].copy()
        return observe(self, row)

    monkeypatch.setattr(Plant, "step", step)
    monkeypatch.setattr(Learner, "observe", seen)
    r = inprocess.run(cfg, "pid", 1500, pacing="realtime", faults=FaultSpec.parse("loss=0.2"),
                      fault_seed=2, device="cpu")
    warm_up = len(integrated) - 1500  # the plant core compiles its integrator with a step
    assert warm_up in (0, 1) and not np.any(integrated[:warm_up])
    integrated = integrated[warm_up:]
    assert r.damage_events == 0 and r.wire["plant"]["resets"] == 0  # one step per k
    assert r.wire["plant"]["missed_deadlines"] > 100 and r.wire["rows"]["amended"] > 50
    assert len(rows) > 900
    worst = max(np.abs(rows[k] - integrated[k]).max() for k in rows)
    assert worst < 1e-6  # float32 on the wire


CONVERGENCE_STEPS = 16_000  # the demo's default
SEEDS = (0, 1)


@pytest.mark.slow
def test_crl2rt_pid_beats_pid_alone_on_load1_60hz():
    """Convergence in a short deterministic run, on two seeds, each CRL2RT cell in its own
    process (both cores): the better life costs at least 10 % less than PID alone over its last
    quarter, neither is more than 5 % worse (the guard), and neither damages the plant.
    A life is the same to the bit only on one CPU model: torch's float arithmetic differs
    between instruction sets, and each difference is a new draw of the life. Measured
    2026-12-17 on an Intel Xeon, CRL2RT / PID alone 0.40 and 0.46 at 16 000 steps; 2026-12-18 on
    an AMD EPYC, 0.45 and 1.023 (the seed-1 life tripped the guard twice and did not learn)."""
    from crl2rt.experiment.cells import Cell, run_cell
    from crl2rt.experiment.pool import interruptible_pool

    cells = [Cell("load1-60hz", "pid", "crl2rt", s, CONVERGENCE_STEPS) for s in SEEDS]
    with interruptible_pool(len(SEEDS)) as pool:
        crl2rt = [row for row, _curve in pool.map(run_cell, cells)]
    ratios = []
    for seed, row in zip(SEEDS, crl2rt, strict=True):
        alone, _ = run_cell(Cell("load1-60hz", "pid", "classical", seed, CONVERGENCE_STEPS))
        assert row["damage_events"] == 0, row
        ratios.append(row["cost_last_quarter"] / alone["cost_last_quarter"])
    assert min(ratios) < 0.9 and max(ratios) < 1.05, ratios
