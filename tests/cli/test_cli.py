"""The umbrella command: --help everywhere, clear errors for bad arguments."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from crl2rt.cli.main import main


@pytest.mark.parametrize("argv", [["--help"], ["baselines", "--help"], ["bench", "plant", "--help"],
                                  ["bench", "edge", "--help"], ["bench", "trainer", "--help"],
                                  ["bench", "wire", "--help"], ["bench", "cell", "--help"],
                                  ["run", "--help"], ["demo", "--help"],
                                  ["fuzz", "--help"], ["experiment", "--help"], ["soak", "--help"]])
def test_help_exits_zero(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 0
    assert "usage" in capsys.readouterr().out


def test_bad_condition_names_the_valid_ones(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["baselines", "--conditions", "load9-99hz"])
    assert exc.value.code == 2
    assert "load1-20hz" in capsys.readouterr().err


def test_negative_seconds_is_refused(capsys):
    with pytest.raises(SystemExit):
        main(["baselines", "--seconds", "-1"])
    assert "positive" in capsys.readouterr().err


def test_bad_config_override_is_a_clear_error(capsys):
    code = main(["baselines", "--seconds", "0.01", "--conditions", "load1-20hz",
                 "--controllers", "pid", "--workers", "1",
                 "--set", "plant.motor.const_motor=-3"])
    assert code == 2
    assert "plant.motor.const_motor" in capsys.readouterr().err


def test_bench_edge_json_has_the_issue_keys(capsys):
    assert main(["bench", "edge", "--steps", "2000", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    for key in ("total_median_us", "total_p999_us", "slowest_control_hz", "numpy_infer_us",
                "torch_infer_us", "numpy_vs_torch", "path_vs_actor", "path_p999_vs_median"):
        assert key in report
    assert report["slowest_control_hz"] == pytest.approx(1e6 / report["total_p999_us"])
    assert report["path_vs_actor"] == pytest.approx(report["total_median_us"]
                                                    / report["numpy_infer_us"])


def test_bench_edge_text_names_the_ratios_and_their_targets(capsys):
    assert main(["bench", "edge", "--steps", "2000", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "x the NumPy actor's" in out and "(target <= 3x)" in out
    assert out.splitlines()[2].split()[0] == "sensor_unpack"  # the stage table


def test_run_classical_only_json(capsys):
    assert main(["run", "--steps", "800", "--classical-only", "--json", "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out)
    for key in ("cost_last_quarter", "damage_events", "steps", "updates"):
        assert key in summary
    assert summary["steps"] == 800 and summary["updates"] == 0


def test_run_writes_a_run_directory_with_a_resumable_checkpoint(tmp_path, capsys):
    pytest.importorskip("torch")
    out = tmp_path / "run"
    args = ["run", "--steps", "400", "--quiet", "--json", "--set", "learner.critic_batch=32",
            "--set", "composer.segment_steps=100"]
    assert main([*args, "--out", str(out)]) == 0
    assert (out / "learner.pt").exists() and (out / "steps.npz").exists()
    capsys.readouterr()
    assert main([*args, "--resume", str(out / "learner.pt")]) == 0
    assert json.loads(capsys.readouterr().out)["learner"]["updates"] > 700  # continued


def test_resume_under_another_config_is_a_clear_error(tmp_path, capsys):
    pytest.importorskip("torch")
    out = tmp_path / "run"
    assert main(["run", "--steps", "50", "--quiet", "--out", str(out)]) == 0
    capsys.readouterr()
    code = main(["run", "--steps", "50", "--quiet", "--resume", str(out / "learner.pt"),
                 "--set", "learner.gamma=0.5"])
    assert code == 2 and "config" in capsys.readouterr().err


@pytest.mark.parametrize("role", ["plant", "edge", "cloud"])
def test_role_commands_have_help(role, capsys):
    from crl2rt.cli import roles

    with pytest.raises(SystemExit) as exc:
        getattr(roles, f"{role}_main")(["--help"])
    assert exc.value.code == 0 and "--bind" in capsys.readouterr().out


def test_role_command_bad_address_and_faults_are_clear_errors(capsys):
    from crl2rt.cli import roles

    with pytest.raises(SystemExit) as exc:
        roles.edge_main(["--bind", "nonsense"])
    assert exc.value.code == 2 and "HOST:PORT" in capsys.readouterr().err
    assert roles.edge_main(["--bind", "127.0.0.1:0", "--no-cloud", "--faults", "loss=3"]) == 2
    assert "probability" in capsys.readouterr().err


def test_every_role_takes_the_controller_into_the_config_the_handshake_compares():
    from crl2rt.cli import roles

    def cfg(role, peers, *argv):
        return roles.role_config(roles._parser(role, peers, 9100).parse_args(list(argv)))

    apid = [cfg(r, p, "--controller", "apid", "--condition", "load1-40hz")
            for r, p in (("plant", ["edge"]), ("edge", ["plant", "cloud"]), ("cloud", ["edge"]))]
    assert {c.hash() for c in apid} == {apid[0].hash()} and apid[0].edge.controller == "apid"
    assert cfg("cloud", ["edge"], "--condition", "load1-40hz").hash() != apid[0].hash()


def test_role_command_bad_scheduling_is_a_clear_error(capsys):
    from crl2rt.cli import roles

    with pytest.raises(SystemExit) as exc:
        roles.plant_main(["--cpus", "two"])
    assert exc.value.code == 2 and "CPU list" in capsys.readouterr().err
    assert roles.plant_main(["--bind", "127.0.0.1:0", "--rt-priority", "120"]) == 2
    assert "1-99" in capsys.readouterr().err


def test_bench_cell_splits_the_wall_time_and_sets_it_against_the_floors(capsys):
    pytest.importorskip("torch")
    assert main(["bench", "cell", "--steps", "2400", "--preset", "quick", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["updates"] > 0 and set(r["spent_s"]) == {"plant", "edge", "cloud", "train", "rest"}
    assert sum(r["spent_s"].values()) == pytest.approx(r["wall_s"])
    floors = r["floor_s"]
    assert r["vs_floor"] == pytest.approx(r["wall_s"] / sum(floors.values()))
    assert r["train_vs_floor"] == pytest.approx(r["spent_s"]["train"] / floors["train"])


def test_bench_trainer_json(capsys):
    pytest.importorskip("torch")
    assert main(["bench", "trainer", "--updates", "5", "--device", "cpu", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    row = report["devices"][0]
    assert row["device"] == "cpu" and row["updates_per_s"] > 0
    assert row["updates_per_control_step"] == pytest.approx(row["updates_per_s"] / 2000)
    assert row["vs_library_lion"] == pytest.approx(row["update_median_ms"]
                                                   / row["library_lion_median_ms"])


def test_experiment_and_soak_refuse_bad_arguments(capsys):
    for argv, says in ((["experiment", "--preset", "huge"], "invalid choice"),
                       (["experiment", "--seeds", "a,b"], "seeds"),
                       (["experiment", "--rl", "ppo"], "valid: td3, sac, none"),
                       (["soak", "--minutes", "-1"], "positive"),
                       (["demo", "--netem", "2,1"], "loss must be in [0, 1)")):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2 and says in capsys.readouterr().err, argv


def test_experiment_refuses_a_bad_override_before_running_a_cell(tmp_path, capsys):
    out = tmp_path / "ex"
    assert main(["experiment", "--preset", "smoke", "--set", "composer.noise_explore=-1",
                 "--quiet", "--out", str(out)]) == 2
    assert "composer.noise_explore" in capsys.readouterr().err
    assert not (out / "cells").exists()


def test_experiment_refuses_an_output_directory_another_run_holds(tmp_path, capsys):
    from crl2rt.experiment.engine import out_dir_lock

    with out_dir_lock(tmp_path):
        code = main(["experiment", "--preset", "smoke", "--out", str(tmp_path), "--rl", "none",
                     "--no-latency", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "in use by another crl2rt experiment (pid" in err
    assert not (tmp_path / "cells").exists()  # nothing ran


def test_experiment_smoke_writes_every_output(tmp_path, capsys):
    pytest.importorskip("torch")
    out = tmp_path / "ex"
    assert main(["experiment", "--preset", "smoke", "--conditions", "load1-60hz", "--controllers", "pid",
                 "--rl", "none", "--no-latency", "--quiet", "--out", str(out)]) == 0
    for name in ("results.json", "results.csv", "table11.md", "lives.md", "report.md", "fig-pid.png"):
        assert (out / name).exists(), name
    assert "Table 11 analog" in capsys.readouterr().out
    saved = json.loads((out / "results.json").read_text())
    life, = saved["meta"]["lives"][0]["lives"]  # one seed: one life, its guard beside its ratio
    assert life["seed"] == 0 and life["ratio"] > 0 and 0.0 <= life["held"] <= 1.0
    assert f"{int(life['ratio'] <= 1.02)} of 1 lives within 1.02" in (out / "lives.md").read_text()
    assert (out / "lives.md").read_text() in (out / "report.md").read_text()
    assert {c["mode"] for c in saved["cells"]} == {"classical", "crl2rt"}
    assert saved["meta"]["overrides"] == {}
    speed = saved["meta"]["speed"]  # the machine's speed, beside the wall times
    assert speed["plant_step_us"] > 0 and speed["edge_step_us"] > 0 and speed["learner_update_ms"] > 0
    assert "(2 run, 0 reused)" in (out / "report.md").read_text()
    assert "machine speed at the start: edge step" in (out / "report.md").read_text()
    # a re-run reuses both cells, measures nothing, and keeps the first run's timing in runs.jsonl
    assert main(["experiment", "--preset", "smoke", "--conditions", "load1-60hz", "--controllers", "pid",
                 "--rl", "none", "--no-latency", "--quiet", "--out", str(out)]) == 0
    first, again = (json.loads(line) for line in (out / "runs.jsonl").read_text().splitlines())
    assert (first["cells_run"], again["cells_run"], again["cells_reused"]) == (2, 0, 2)
    assert first["speed"] == speed and again["speed"] is None
    assert "(0 run, 2 reused)" in (out / "report.md").read_text()


def _children(pid: int) -> set[int]:
    kids = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue  # gone meanwhile
        if int(fields[1]) == pid:
            kids.add(int(stat.parent.name))
    return kids


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_sigterm_stops_the_experiment_and_its_workers(tmp_path):
    """A plain `kill` of the parent runs Ctrl-C's clean-up: no worker outlives it."""
    proc = subprocess.Popen([sys.executable, "-m", "crl2rt.cli.main", "experiment", "--preset", "smoke",
                             "--steps", "400000", "--conditions", "load1-60hz", "--controllers", "pid",
                             "--rl", "none", "--no-latency", "--workers", "2", "--quiet",
                             "--out", str(tmp_path / "m")], stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while len(workers := _children(proc.pid)) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)
        assert len(workers) >= 2, "the pool never started"
        time.sleep(1.0)  # let the workers get into their cells
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=60) == 130
        assert "interrupted" in proc.stderr.read()
        deadline = time.monotonic() + 10
        while (alive := {p for p in workers if Path(f"/proc/{p}").exists()}) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not alive, f"workers {alive} outlived the parent"
    finally:
        if proc.poll() is None:
            proc.kill()


def test_version_answers_from_the_command_and_from_python_dash_m(capsys):
    from importlib import metadata

    from crl2rt import __version__

    assert __version__ == metadata.version("crl2rt")  # the package's, as pyproject.toml says
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"crl2rt {__version__}"
    out = subprocess.run([sys.executable, "-m", "crl2rt", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip() == f"crl2rt {__version__}"


@pytest.mark.parametrize("command", [["baselines"], ["demo"], ["experiment"]])
def test_set_without_equals_is_an_argparse_error(command, capsys):
    with pytest.raises(SystemExit) as exc:
        main([*command, "--set", "noequals"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "error: argument --set" in err and "'noequals'" in err


def test_an_integer_count_may_be_written_with_an_exponent_and_a_fraction_is_refused(capsys):
    from crl2rt.cli.main import build_parser

    assert build_parser().parse_args(["demo", "--steps", "1e5"]).steps == 100_000
    with pytest.raises(SystemExit) as exc:
        main(["demo", "--steps", "1.5"])
    assert exc.value.code == 2 and "expected a positive integer, got '1.5'" in capsys.readouterr().err


_SMOKE = ["experiment", "--preset", "smoke", "--conditions", "load1-60hz", "--controllers", "pid",
          "--no-latency", "--quiet"]


@pytest.mark.parametrize(("absent", "extra_args", "says"), [
    ("stable_baselines3", [], "install crl2rt[rl] (pip install -e '.[rl]'"),
    ("torch", ["--rl", "none"], "needs torch: install crl2rt[cloud]"),
    ("ray", ["--rl", "none", "--ray", "local"], "install crl2rt[ray]"),
])
def test_experiment_names_the_missing_extra_before_any_work(absent, extra_args, says, tmp_path,
                                                             monkeypatch, capsys):
    """The module is made absent for this process (sys.modules[name] = None blocks its import)."""
    monkeypatch.setitem(sys.modules, absent, None)
    out = tmp_path / "ex"
    assert main([*_SMOKE, *extra_args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert says in err and err.count("\n") == 1 and not out.exists()


def test_bench_trainer_without_torch_says_install_the_cloud_extra(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "torch", None)
    assert main(["bench", "trainer", "--updates", "5"]) == 2
    assert "crl2rt bench trainer needs torch: install crl2rt[cloud]" in capsys.readouterr().err


def test_the_demo_takes_the_real_time_layout_by_default_where_permitted_except_in_lockstep():
    from crl2rt.cli.main import build_parser, demo_rt
    from crl2rt.ops.scheduling import can_realtime

    def rt(*argv):
        return demo_rt(build_parser().parse_args(["demo", *argv]))

    assert rt() == rt("--pacing", "realtime") == can_realtime()  # sync is the default pacing
    assert rt("--pacing", "lockstep") is False and rt("--no-rt") is False
    assert rt("--pacing", "lockstep", "--rt") is True
