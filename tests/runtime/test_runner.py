"""The in-process runner: deterministic, same reference for both modes, counters reconcile."""

from __future__ import annotations

import numpy as np
import pytest

from crl2rt.runtime import runner
from crl2rt.runtime.classical import run_classical

pytest.importorskip("torch")

SMALL = {"composer.segment_steps": 200, "learner.critic_batch": 64, "runner.publish_every": 20}


def test_classical_only_matches_the_classical_loop(cfg):
    log = runner.run(cfg, "apid", 1500, classical_only=True)
    ref = run_classical(cfg, "apid", 1500)
    assert np.array_equal(log.costs, ref.costs)
    assert log.updates == 0 and np.all(log.sources == 0) and np.all(log.versions == 0)


def test_crl2rt_run_is_deterministic_and_interleaves(cfg):
    small = cfg.replace(**SMALL)
    a = runner.run(small, "pid", 1200, device="cpu")
    b = runner.run(small, "pid", 1200, device="cpu")
    assert np.array_equal(a.costs, b.costs) and np.array_equal(a.versions, b.versions)
    s = a.summary()
    assert s["updates"] > 1000 and s["weights_installed"] >= 40
    assert s["learner"]["segments"] == 1200 // 200
    installed = a.versions > 0
    # once weights are in, the paper's schedule: odd steps actor (or its fallback)
    odd = np.arange(1200) % 2 == 1
    assert np.all(a.sources[installed & odd] != 0) and np.all(a.sources[installed & ~odd] == 0)


def test_both_modes_see_the_same_reference(cfg):
    # without the TICP gain, the two modes are the same loop until the first weights arrive
    small = cfg.replace(**SMALL, **{"edge.ticp": 0.0})
    classical = runner.run(small, "pid", 300, classical_only=True)
    crl2rt = runner.run(small, "pid", 300, device="cpu")
    first = int(np.argmax(crl2rt.versions > 0))
    assert first > 10
    assert np.array_equal(classical.costs[:first], crl2rt.costs[:first])
    assert not np.array_equal(classical.costs, crl2rt.costs)


def test_run_log_saves_steps_and_summary(cfg, tmp_path):
    log = runner.run(cfg, "pid", 500, classical_only=True)
    out = log.save(tmp_path / "run")
    data = np.load(out / "steps.npz")
    assert np.array_equal(data["cost"], log.costs)
    import json

    summary = json.loads((out / "summary.json").read_text())
    for key in ("cost_last_quarter", "damage_events", "steps", "updates"):
        assert key in summary


def test_a_learner_made_for_another_controller_is_refused(cfg):
    pytest.importorskip("torch")
    from crl2rt.cloud.learner import Learner

    with pytest.raises(ValueError, match="made for 'pid'"):
        runner.run(cfg, "apid", 10, learner=Learner(cfg, "cpu"))
