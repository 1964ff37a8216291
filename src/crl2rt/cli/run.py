"""``crl2rt run``: one condition x controller through the three role cores in one process
(drivers/inprocess.py), classical-only or CRL2RT, optionally over a faulty wire, with a run log."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from crl2rt.cli.args import overrides, positive
from crl2rt.cli.progress import progress_bar
from crl2rt.paper import CONDITIONS, CONTROLLERS
from crl2rt.roles.pacing import PACINGS


def cmd_run(args: argparse.Namespace) -> int:
    from crl2rt.config import load_config
    from crl2rt.config.record import check_writable, run_record, write_config
    from crl2rt.drivers import inprocess
    from crl2rt.extras import require_torch
    from crl2rt.protocol.faults import FaultSpec

    cfg = load_config(args.config, condition=args.condition,
                      overrides=overrides(args.set)).for_controller(args.controller)
    if args.seed is not None:
        cfg = cfg.replace(seed=args.seed)
    if args.steps_per_update is not None:
        cfg = cfg.replace(**{"runner.updates_per_step": 1.0 / args.steps_per_update})
    faults = FaultSpec.parse(args.faults) if args.faults else None
    if args.out:
        check_writable(args.out)  # now, not after the run
    if not args.classical_only:
        require_torch("crl2rt run (without --classical-only)")
    learner = None
    if not args.classical_only:
        from crl2rt.cloud.learner import Learner

        learner = Learner(cfg, args.device)
        if args.resume:
            from crl2rt.cloud import checkpoint

            checkpoint.load(learner, args.resume)
    with progress_bar(args.steps, f"{args.condition} {args.controller}", "step",
                      disable=args.json or args.quiet) as bar:
        def progress(n: int, info: dict) -> None:
            bar.update(n)
            bar.set_postfix(cost=f"{info['cost']:.4f}", w=info["version"], dmg=info["damage"])

        log = inprocess.run(cfg, args.controller, args.steps, pacing=args.pacing,
                            classical_only=args.classical_only, learner=learner, faults=faults,
                            fault_seed=args.fault_seed, progress=progress)
    summary = {**run_record(cfg, overrides(args.set)), **log.summary()}
    if args.out:
        from crl2rt.plots import plot_cost_over_time

        out = log.save(args.out, summary)
        write_config(out, cfg)
        baseline = None
        if args.baseline:
            import numpy as np

            baseline = np.load(Path(args.baseline) / "steps.npz")["cost"]
        plot_cost_over_time(log.costs, log.sources, log.versions, Path(out) / "cost.png",
                            f"{args.condition} {args.controller}"
                            f"{' alone' if args.classical_only else ' in CRL2RT'}, seed {cfg.seed}",
                            baseline)
        if learner is not None:
            from crl2rt.cloud import checkpoint

            checkpoint.save(learner, Path(out) / "learner.pt")
        summary["run_dir"] = str(out)
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    mode = "classical only" if args.classical_only else "CRL2RT"
    print(f"{args.condition} {args.controller} {mode} ({args.pacing}): {log.steps} steps, "
          f"last-quarter cost {summary['cost_last_quarter']:.5f}, "
          f"damage events {summary['damage_events']}, updates {summary['updates']}, "
          f"weights installed {summary['weights_installed']}")
    by = {k: v for k, v in summary["cost_by_source"].items() if v is not None}
    print("mean cost by who acted: " + ", ".join(f"{k} {v:.5f}" for k, v in by.items()))
    if learner is not None:
        print(f"composer branches: {summary['learner']['branches']}")
    if faults is not None:
        _print_wire(log.wire, args.faults)
    if args.out:
        print(f"run log written to {summary['run_dir']}")
    return 0


def _print_wire(wire: dict, spec: str) -> None:
    plant, rows = wire["plant"], wire["rows"]
    print(f"over faults ({spec}): SENSOR re-sends {plant['resends']}, missed deadlines "
          f"{plant['missed_deadlines']}, plant resets {plant['resets']}, "
          f"rows made {rows['made']} ({rows['amended']} amended to the held action, "
          f"{rows['dropped']} dropped)")
    for name, c in wire["links"].items():
        print(f"  {name:<12} sent {c['sent']:7d} received {c['received']:7d} rejected "
              f"{c['rejected']:6d}  {c['rejected_by_reason']}")


def add_parser(sub) -> None:
    p = sub.add_parser("run", help="one condition x controller in process (classical or CRL2RT)",
                       description="Run the plant, edge and (unless --classical-only) cloud role "
                       "cores in one process over an in-memory network, deterministic for a seed; "
                       "in sync pacing the same computation as the three processes over UDP.")
    p.add_argument("--condition", choices=CONDITIONS, default="load1-60hz",
                   help="operating condition (default load1-60hz)")
    p.add_argument("--controller", choices=CONTROLLERS, default="pid",
                   help="classical controller (default pid)")
    p.add_argument("--steps", type=positive(int), default=100_000,
                   help="control steps (default 100000 = 50 s of plant time)")
    p.add_argument("--classical-only", action="store_true", help="the classical controller alone")
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), default=None,
                   help="learner device (default: learner.device from the config)")
    p.add_argument("--steps-per-update", type=positive(float), default=None,
                   help="control steps per learner update (default: 1 / runner.updates_per_step)")
    p.add_argument("--seed", type=int, default=None, help="seed (default: seed from the config)")
    p.add_argument("--config", default=None, help="YAML config (default: the shipped default)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config value, e.g. --set learner.actor_lr=0.001")
    p.add_argument("--resume", metavar="CKPT", default=None, help="resume the learner from a checkpoint")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="write steps.npz, summary.json, cost.png and learner.pt here")
    p.add_argument("--baseline", metavar="DIR", default=None,
                   help="a classical-only run's --out directory, drawn in cost.png for comparison")
    p.add_argument("--faults", default=None, metavar="SPEC",
                   help="inject these faults on every link, e.g. "
                   "loss=0.1,dup=0.05,reorder=0.05,corrupt=0.01 (protocol/faults.py)")
    p.add_argument("--fault-seed", type=int, default=0, help="seed of the fault injection")
    p.add_argument("--pacing", choices=PACINGS, default="sync",
                   help="sync (default): the cloud trains on each batch before the edge answers "
                   "the reading that closed it; lockstep: the plant waits for each ACTION; "
                   "realtime: the plant holds the last action when one is late (a missed deadline)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_run)
