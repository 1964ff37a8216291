"""``crl2rt experiment``: the paper's matrix in one command, with our numbers beside the paper's.

6 conditions x {PID, APID, MRAC} x {alone, inside CRL2RT} x seeds, plus TD3 and SAC on the
preset's conditions; cells in parallel (local pool or Ray), finished cells skipped on a re-run.
Writes to ``--out``: results.json, results.csv, table11.md, lives.md (every life against its
controller alone, per seed), table7.md, rl.md, fig-{pid,apid,mrac}.png, report.md (all of them
together), cells/<cell>/ (curve.npy, summary.json), and appends to runs.jsonl one line per
invocation (start time, cells run and reused, wall time, and the machine's speed measured
before the first cell). A second run on an ``--out`` that a run holds refuses (``.lock``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from datetime import UTC, datetime
from pathlib import Path

from crl2rt.cli.args import add_set_option, choices_list, overrides, positive
from crl2rt.extras import require_extras
from crl2rt.paper import CONDITIONS, CONTROLLERS, MATRIX_CONTROLLERS


def _seeds(text: str) -> list[int]:
    try:
        seeds = [int(t) for t in text.split(",") if t.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds: expected e.g. 0 or 0,1,2, got {text!r}") from None
    if not seeds:
        raise argparse.ArgumentTypeError(f"seeds: expected e.g. 0 or 0,1,2, got {text!r}")
    return seeds


def _require_extras(todo: list, args: argparse.Namespace) -> None:
    """The extras this run needs, checked before any work: torch for the learner (CRL2RT cells,
    the machine-speed and Table 7 measurements), stable-baselines3 for TD3/SAC cells, Ray."""
    if args.ray:
        require_extras("crl2rt experiment --ray", "ray")
    if any(c.mode == "rl" for c in todo):
        require_extras("crl2rt experiment (its TD3/SAC cells)", "cloud", "rl",
                       hint="; or leave them out with --rl none")
    if todo or not args.no_latency:
        require_extras("crl2rt experiment", "cloud")


def cmd_experiment(args: argparse.Namespace) -> int:
    from crl2rt.experiment.cells import RL_AGENTS, cells_for
    from crl2rt.experiment.engine import out_dir_lock, pending

    rl = [] if args.rl and "none" in args.rl else args.rl or list(RL_AGENTS)
    extra = overrides(args.set)
    cells = cells_for(args.preset, args.seeds, args.conditions, args.controllers, rl, args.steps,
                      tuple(extra.items()))
    cells[0].config()  # a bad key or value fails here, before any cell runs
    out = Path(args.out or f"runs/experiment-{args.preset}")
    _require_extras(pending(cells, out), args)  # so does a missing extra
    out.mkdir(parents=True, exist_ok=True)
    with out_dir_lock(out):  # a second run on ``out`` refuses
        return _run(args, cells, out, rl, extra)


def _run(args: argparse.Namespace, cells: list, out: Path, rl: list[str], extra: dict) -> int:
    """The matrix into ``out`` (held), its tables, report and runs.jsonl line."""
    from crl2rt.experiment import latency, speed, tables
    from crl2rt.experiment.cells import PRESETS
    from crl2rt.experiment.engine import pending, run_matrix

    todo = pending(cells, out)  # again, now that ``out`` is this run's
    started, started_utc = time.perf_counter(), datetime.now(UTC)
    n_run = len(todo)
    print(f"crl2rt experiment: preset {args.preset} ({PRESETS[args.preset].about}); {len(cells)} "
          f"cells into {out}, {n_run} to run, {len(cells) - n_run} finished before"
          + "".join(f"; {k}={v}" for k, v in extra.items()), file=sys.stderr)
    machine_speed = speed.measure() if n_run else None  # the speed the cells' wall times are at
    if machine_speed:
        print(f"machine speed: {speed.describe(machine_speed)}", file=sys.stderr)
    matrix_started = time.perf_counter()
    rows = run_matrix(cells, out, args.workers, args.ray, progress=not args.quiet)
    matrix_s = time.perf_counter() - matrix_started
    t11, records = tables.table11(rows)
    lives_md, lives = tables.lives_table(rows)
    rl_md = tables.rl_table(rows) if rl else ""
    figs = tables.figures(rows, out / "cells", out)
    t7 = ""
    if not args.no_latency:
        if not args.quiet:
            print("measuring the per-stage latency (Table 7): in process, then over loopback",
                  file=sys.stderr)
        t7 = latency.table7(latency.measure(args.latency_steps))
        (out / "table7.md").write_text(t7)
    meta = {"preset": args.preset, "seeds": args.seeds, "cells": len(cells), "overrides": extra,
            "started_utc": started_utc.isoformat(timespec="seconds"), "cells_run": n_run,
            "cells_reused": len(cells) - n_run,
            "matrix_wall_s": matrix_s, "total_wall_s": time.perf_counter() - started,
            "workers": args.workers or os.cpu_count(), "engine": "ray" if args.ray else "local",
            "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
            "speed": machine_speed,
            "table11": records, "lives": lives}
    tables.write_results(rows, out, meta)
    # every invocation's timing, kept: results.json describes only the latest, which after a
    # re-run that reuses every cell says nothing about the run that made them
    with open(out / "runs.jsonl", "a") as log:
        log.write(json.dumps({k: v for k, v in meta.items() if k not in ("table11", "lives")}) + "\n")
    (out / "table11.md").write_text(t11)
    (out / "lives.md").write_text(lives_md)
    if rl_md:
        (out / "rl.md").write_text(rl_md)
    met = sum(r["target_met"] for r in records)
    speed_line = (f"; machine speed at the start: {speed.describe(machine_speed)}" if machine_speed
                  else " (every cell was finished before; runs.jsonl has the runs that made them)")
    report = (f"# crl2rt experiment, preset {args.preset}\n\n{len(cells)} cells ({n_run} run, "
              f"{len(cells) - n_run} reused), seeds {args.seeds}, matrix {matrix_s / 60:.1f} min, "
              f"total {meta['total_wall_s'] / 60:.1f} min on {meta['machine']}{speed_line}."
              f"\n\n## Table 11 analog (last-quarter cost)\n\n{t11}\n"
              f"Targets met: {met} of {len(records)} cells.\n\n"
              f"## Every life against the controller alone (last-quarter cost ratio)\n\n{lives_md}\n"
              + (f"## Against off-the-shelf RL\n\n{rl_md}\n" if rl_md else "")
              + (f"## Table 7 analog (per-stage time)\n\n{t7}\n" if t7 else "")
              + "## Figures\n\n" + "".join(f"![{p.stem}]({p.name})\n" for p in figs))
    (out / "report.md").write_text(report)
    if args.json:
        print(json.dumps({"meta": meta, "cells": rows}, indent=2))
    else:
        print(report)
    return 0


def add_parser(sub) -> None:
    from crl2rt.experiment.cells import PRESETS, RL_AGENTS

    ex = sub.add_parser("experiment", help="the paper's matrix: Table 11, Figs. 10-12, Table 7, TD3/SAC",
                        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ex.add_argument("--preset", choices=tuple(PRESETS), default="quick",
                    help="; ".join(f"{k}: {p.about}" for k, p in PRESETS.items()) + " (default quick)")
    ex.add_argument("--out", type=Path, default=None,
                    help="output directory (default runs/experiment-PRESET)")
    ex.add_argument("--seeds", type=_seeds, default=[0], help="comma-separated seeds (default 0)")
    ex.add_argument("--conditions", type=choices_list(CONDITIONS), default=list(CONDITIONS),
                    help="comma-separated subset of: " + ", ".join(CONDITIONS))
    ex.add_argument("--controllers", type=choices_list(CONTROLLERS),
                    default=list(MATRIX_CONTROLLERS),
                    help="comma-separated subset of: " + ", ".join(CONTROLLERS)
                    + " (default: the paper's " + ",".join(MATRIX_CONTROLLERS) + ")")
    ex.add_argument("--rl", type=choices_list((*RL_AGENTS, "none")), default=None,
                    help="off-the-shelf agents: td3,sac (default) or none")
    ex.add_argument("--steps", type=positive(int), default=None,
                    help="control steps per cell instead of the preset's")
    ex.add_argument("--workers", type=positive(int), default=None,
                    help="local worker processes (default: one per CPU)")
    ex.add_argument("--ray", metavar="ADDRESS", default=None,
                    help="run the cells on Ray: a cluster address, 'auto', or 'local' to start one here")
    add_set_option(ex, "override a config value in every cell, after the preset's own, e.g. "
                   "--set composer.noise_scale=1 (part of each cell's spec: a re-run with "
                   "other values runs the cells again)")
    ex.add_argument("--no-latency", action="store_true", help="skip the Table 7 measurement")
    ex.add_argument("--latency-steps", type=positive(int), default=20_000,
                    help="steps of each Table 7 measurement (default 20000)")
    ex.add_argument("--json", action="store_true", help="print results as JSON instead of the report")
    ex.add_argument("--quiet", action="store_true", help="no progress bars")
    ex.set_defaults(func=cmd_experiment)
