"""The baselines runner and its CLI: real closed loops, JSON with the paper's figure beside."""

from __future__ import annotations

import json

from crl2rt.cli.main import main
from crl2rt.drivers.classical import run_classical


def test_pid_alone_tracks_with_no_damage(cfg):
    run = run_classical(cfg, "pid", 2000)
    assert run.damage_events == 0
    assert 0.01 < run.cost_last_quarter() < 0.5  # tracks, imperfectly, at 60 Hz


def test_zero_gain_controller_is_much_worse_than_pid(cfg):
    weak = cfg.replace(**{"controllers.pid.kp": 0.0, "controllers.pid.kd": 0.0})
    assert run_classical(weak, "pid", 1000).cost_last_quarter() > \
        2 * run_classical(cfg, "pid", 1000).cost_last_quarter()


def test_baselines_json_has_paper_column(capsys):
    code = main(["baselines", "--seconds", "0.2", "--conditions", "load1-20hz",
                 "--controllers", "pid,mrac", "--workers", "1", "--json"])
    assert code == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["controller"] for r in rows] == ["pid", "mrac"]
    for r in rows:
        assert set(r) >= {"condition", "controller", "cost", "paper_cost"}
        assert r["condition"] == "load1-20hz" and r["cost"] > 0
    assert rows[0]["paper_cost"] == 0.022087


def test_baselines_plot_writes_a_png(tmp_path, capsys):
    out = tmp_path / "b.png"
    code = main(["baselines", "--seconds", "0.05", "--conditions", "load2-20hz",
                 "--controllers", "pid", "--workers", "1", "--quiet", "--plot", str(out)])
    assert code == 0 and "plot written" in capsys.readouterr().out
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
