"""CRL2RT in process over the simulated faulty wire: faults counted and survived, nothing
corrupted accepted, learning goes on, deterministic for a seed."""

from __future__ import annotations

import numpy as np
import pytest

from crl2rt.config import load_config
from crl2rt.protocol.faults import FaultSpec
from crl2rt.runtime.classical import run_classical
from crl2rt.runtime.wire_runner import run_over_faults

pytest.importorskip("torch")

MIX = FaultSpec.parse("loss=0.1,dup=0.05,reorder=0.05,corrupt=0.01")


@pytest.mark.slow
def test_the_fault_mix_is_counted_and_survived_and_learning_goes_on():
    cfg = load_config(condition="load1-60hz")
    r = run_over_faults(cfg, "pid", 2500, MIX, fault_seed=3)
    assert r["damage_events"] == 0 and r["weights_installed"] >= 1 and r["updates"] > 1000
    framing = ("crc", "length", "version", "magic", "type", "truncated", "oversize", "hmac")
    for name, c in r["links"].items():
        inj, rej = c["injected"], c["rejected_by_reason"]
        assert sum(rej.get(x, 0) for x in framing) == inj.get("corrupted", 0), name  # none got in
        assert c["lost"] >= inj.get("dropped", 0), name
        assert c["received"] > 0.7 * c["sent"], name
    rows = r["rows"]
    assert rows["sent"] <= rows["made"] and rows["received"] < rows["sent"]  # 10 % loss on the way
    # one update per row trained on, from the learner's start_step on
    assert rows["received"] - cfg.learner.start_step - 2 <= r["updates"] <= rows["received"]


def test_without_faults_every_datagram_arrives_and_the_run_is_deterministic():
    cfg = load_config(condition="load1-60hz")
    a = run_over_faults(cfg, "pid", 600, None, classical_only=True)
    b = run_over_faults(cfg, "pid", 600, None, classical_only=True)
    assert a["cost_last_quarter"] == b["cost_last_quarter"]
    assert a["rows"]["made"] == 600
    # a clean wire changes nothing: the same costs as the loop without one
    assert a["cost_last_quarter"] == pytest.approx(run_classical(cfg, "pid", 600).cost_last_quarter(),
                                                   rel=1e-12)
    for name in ("plant->edge", "edge->plant"):
        c = a["links"][name]
        assert c["sent"] == c["received"] == 600 and c["lost"] == 0 and c["rejected"] == 0


def test_under_loss_every_damage_is_one_plant_reset_and_one_new_life():
    # a 10° damage limit so that the PID alone damages the plant hundreds of times; 30 % loss
    # on every link in realtime pacing drops or delays many of the reset requests
    cfg = load_config(condition="load1-60hz", overrides={"task.damage_deg": 10})
    r = run_over_faults(cfg, "pid", 3000, FaultSpec.parse("loss=0.3"), fault_seed=1,
                        pacing="realtime", classical_only=True)
    assert r["missed_deadlines"] > 1000 and r["damage_events"] > 100
    assert r["plant_resets"] == r["damage_events"]  # none lost, none repeated
    assert r["lives"] - r["plant_resets"] in (0, 1)  # the first life; the last may not be seen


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
    r = run_over_faults(cfg, "pid", 1500, FaultSpec.parse("loss=0.2"), fault_seed=2, pacing="realtime")
    assert r["damage_events"] == 0 and len(integrated) == 1500  # no reset: one step per k
    assert r["missed_deadlines"] > 100 and r["rows"]["amended"] > 50
    assert len(rows) > 900
    worst = max(np.abs(rows[k] - integrated[k]).max() for k in rows)
    assert worst < 1e-6  # float32 on the wire
