"""``crl2rt``: the umbrella command (baselines, bench, run, demo). Parses, loads config, runs, prints.

SIGTERM is handled as Ctrl-C: the same clean-up runs (process pools terminated, children
stopped, partial results kept), so a ``kill`` of the parent leaves no worker behind.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from pathlib import Path

from crl2rt import __version__
from crl2rt.cli import bench, experiment, run
from crl2rt.cli.args import add_set_option, choices_list, overrides, positive
from crl2rt.cli.progress import progress_bar
from crl2rt.errors import Crl2rtError
from crl2rt.paper import CONDITIONS, CONTROLLERS


def cmd_baselines(args: argparse.Namespace) -> int:
    from crl2rt.config import load_config
    from crl2rt.experiment.baselines import run_baselines

    steps = int(round(args.seconds / load_config().sim.dt))
    cells = len(args.conditions) * len(args.controllers)
    with progress_bar(cells, "baselines", "cell", disable=args.json or args.quiet) as bar:
        results = run_baselines(steps, args.conditions, args.controllers, args.integrator,
                                overrides(args.set), args.workers,
                                on_done=lambda r: bar.update(1))
    if args.plot:
        from crl2rt.plots import plot_baselines

        written = plot_baselines(results, args.plot)
        if not args.json:
            print(f"plot written to {written}")
    if args.json:
        print(json.dumps([r.to_dict() for r in results], indent=2))
        return 0
    print(f"Classical controllers alone, {args.seconds:g} s per cell, mean cost over the last quarter")
    print(f"{'condition':<12} {'controller':<10} {'ours':>9} {'paper':>9} {'ours/paper':>10} {'damage':>6}")
    for r in results:
        print(f"{r.condition:<12} {r.controller:<10} {r.cost:9.5f} {r.paper_cost:9.5f} "
              f"{r.ratio_to_paper:10.2f} {r.damage_events:6d}")
    return 0


def demo_rt(args: argparse.Namespace) -> bool:
    """``--rt`` / ``--no-rt``, else the real-time layout wherever SCHED_FIFO is permitted, except
    in lockstep (there the trainer takes the CPU the loop leaves). In sync it keeps the edge's
    tail down: the loop on its own CPU, the trainer that sets the pace on the other."""
    from crl2rt.ops.scheduling import can_realtime

    return args.rt if args.rt is not None else args.pacing != "lockstep" and can_realtime()


def cmd_demo(args: argparse.Namespace) -> int:
    from datetime import datetime

    import numpy as np

    from crl2rt.config.record import check_writable
    from crl2rt.ops.demo import run_demo
    from crl2rt.plots import plot_demo

    run_dir = check_writable(args.out or Path("runs") / datetime.now().strftime("demo-%Y%m%d-%H%M%S"))
    sets = [*args.set, *([f"seed={args.seed}"] if args.seed is not None else [])]
    rt = demo_rt(args)
    with progress_bar(args.steps, "demo", "step", disable=args.json or args.quiet) as bar:
        def progress(status: dict) -> None:
            plant, edge, cloud = (status.get(r, {}) for r in ("plant", "edge", "cloud"))
            bar.n = plant.get("steps", 0)
            cost = edge.get("recent_cost")
            bar.set_postfix_str(
                f"{plant.get('control_hz', 0):,.0f} Hz | actor/classical "
                f"{edge.get('actor_steps', 0)}/{edge.get('classical_steps', 0)} | "
                f"weights v{edge.get('weight_version', 0)} | "
                f"cost {cost:.4f} | updates {cloud.get('updates', 0)}" if cost is not None else
                "starting", refresh=False)
        if args.netns:
            from crl2rt.ops.netns import run_netns_demo

            loss, delay = args.netem
            report = run_netns_demo(args.steps, run_dir, loss, delay, args.condition, progress)
        else:
            report = run_demo(args.steps, run_dir, args.condition, args.controller, args.pacing,
                              sets, progress, faults=args.faults, rt=rt, config=args.config)
        bar.n = report["steps"]  # the bar ends at the run's end, not at its last status line
    alone = run_dir / "classical_steps.npz"
    plot_demo(run_dir, np.load(alone)["cost"] if alone.exists() else None)
    report["run_dir"] = str(run_dir)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    where = "three network namespaces" if "netns" in report else "loopback"
    print(f"Demo over {where}, {report['steps']} steps on {args.condition} with {args.controller} "
          f"({report['pacing']}): {report['control_hz']:,.0f} steps/s, "
          f"{report['weights_installed']} weight versions installed "
          f"(last v{report['final_weight_version']}), "
          f"{report['updates']} learner updates, {report['damage_events']} damage events")
    if "netns" in report:
        n = report["netns"]
        print(f"namespaces: {', '.join(n['namespaces'])}; loss {n['loss']:g}, delay {n['delay_ms']:g} ms "
              f"applied by {n['impairment']}")
    if report["pacing"] == "realtime":
        print(f"deadlines: {report['missed_deadlines']} missed of {report['steps']} "
              f"({100 * report['missed_deadlines'] / max(1, report['steps']):.3f} %), "
              f"{report['overruns']} overruns, longest run of missed deadlines "
              f"{report['longest_miss_run']} steps (the plant open loop on the held action)")
        if report["damage_after_stall"]:
            print(f"  {report['damage_after_stall']} of the damage events came within 100 steps of "
                  f"such a run of 5 or more: the host starved the loop (try --rt)")
    by = report["cost_by_source"]
    if report.get("improvement_pct") is not None:
        print(f"cost, last quarter: {report['cost_last_quarter']:.5f} in CRL2RT against "
              f"{report['classical_cost_last_quarter']:.5f} for {args.controller} alone on the same "
              f"seed and reference: {report['improvement_pct']:+.1f} %")
    print(f"cost by who acted: classical steps {by['classical']:.5f}, actor steps "
          + (f"{by['actor']:.5f}" if by["actor"] else "none"))
    pace = {"sync": "trainer-paced: the cloud trains on each batch before the loop goes on",
            "lockstep": "the trainer gets the CPU the loop leaves",
            "realtime": "the trainer gets the CPU the loop leaves"}[report["pacing"]]
    print(f"learner: {report['updates']} updates, {report['updates_per_step']:.3f} per control step "
          f"({report['pacing']}: {pace})")
    flight = report.get("weights_in_flight_us") or {}
    if flight.get("count"):
        print(f"weights in flight (the cloud's send to the edge's install, {int(flight['count'])} "
              f"versions): median {flight['median_us'] / 1e3:.2f} ms, p99 {flight['p99_us'] / 1e3:.2f} ms")
    print(f"{'edge stage':<16} {'count':>7} {'median µs':>10} {'p99 µs':>8} {'p99.9 µs':>9} {'max µs':>8}")
    for name, st in report["latency_us"].items():
        if st["count"]:
            print(f"{name:<16} {int(st['count']):7d} {st['median_us']:10.2f} {st['p99_us']:8.2f} "
                  f"{st['p999_us']:9.2f} {st['max_us']:8.1f}")
    print(f"{'link':<14} {'sent':>8} {'received':>9} {'rejected':>9} {'lost':>6}")
    for name, c in report["links"].items():
        print(f"{name:<14} {c['sent']:8d} {c['received']:9d} {c['rejected']:9d} {c['lost']:6d}")
    t = report["transitions"]
    dropped = f" + {t['dropped']} dropped" if t["dropped"] else ""
    print(f"transitions: {t['made']} made = {t['sent']} sent + {t['unsent']} unsent{dropped} "
          f"({t['amended']} amended to the action the plant held); "
          f"{t['received']} received, {t['not_received']} lost or rejected on the way, "
          f"{t['trained_on']} trained on: " + ("reconciled" if t["reconciled"] else "NOT reconciled"))
    print(f"run directory: {run_dir} (report.json, edge_steps.npz, cost.png, latency.png, logs)")
    return 0


def _netem(text: str) -> tuple[float, float]:
    try:
        loss, delay = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LOSS,DELAY_MS e.g. 0.05,1, got {text!r}") from None
    if not (0 <= loss < 1 and delay >= 0):
        raise argparse.ArgumentTypeError(f"loss must be in [0, 1) and delay >= 0, got {text!r}")
    return loss, delay


def cmd_soak(args: argparse.Namespace) -> int:
    from datetime import datetime

    from crl2rt.ops.soak import run_soak
    from crl2rt.plots import plot_soak

    out = args.out or Path("runs") / datetime.now().strftime("soak-%Y%m%d-%H%M%S")
    total = int(round(args.minutes * 60 * 2000))
    with progress_bar(total, "soak", "step", disable=args.json or args.quiet) as bar:
        def progress(statuses: dict, rec) -> None:
            bar.n = statuses.get("plant", {}).get("steps", 0)
            last = rec.intervals[-1] if rec.intervals else None
            if last is not None:
                bar.set_postfix_str(f"interval {len(rec.intervals)}: edge max {last.edge_max_us:.0f} µs, "
                                    f"missed {last.missed}", refresh=False)
        result = run_soak(args.minutes, out, args.interval_s, args.rt, args.condition, progress)
    plot_soak(result["intervals"], out / "soak.png",
              f"soak {args.minutes:g} min, {result['layout']} layout, {args.condition}")
    v = result["verdict"]
    if args.json:
        print(json.dumps(result, indent=2))
    elif v["intervals"] < 3:
        print(f"soak: only {v['intervals']} intervals; run longer or shorten --interval-s")
    else:
        growth = ", ".join(f"{r} {100 * g:+.1f} %" for r, g in v["memory_growth"].items())
        print(f"soak {args.minutes:g} min ({result['layout']} layout): {v['steps']} steps, "
              f"{v['missed_deadlines']} missed deadlines ({100 * v['missed_fraction']:.3f} %), "
              f"{v['overruns']} overruns\n"
              f"memory growth after the first interval: {growth} (limit +5 %): "
              f"{'ok' if v['memory_ok'] else 'GROWING'}\n"
              f"edge slowest step per {args.interval_s:g} s: median "
              f"{v['edge_max_us_first_third_median']:.0f} µs "
              f"over the first third, {v['edge_max_us_last_third_median']:.0f} µs over the last: "
              f"{v['latency_drift']:.2f}x (limit 1.5x): {'ok' if v['latency_ok'] else 'DRIFTING'}\n"
              f"written: {out}/soak.json, soak.png, the demo's logs")
    return 0 if v["ok"] else 1


def cmd_fuzz(args: argparse.Namespace) -> int:
    from crl2rt.ops import fuzz

    results = fuzz.run(fuzz.ROLE_LINKS[args.role], args.count, args.seed, pacing=args.pacing)
    print(json.dumps(results, indent=2) if args.json else "\n".join(map(fuzz.describe, results)))
    return 0 if all(r["ok"] for r in results) else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="crl2rt", description="CRL2RT: real-time cloud/edge RL control of a tandem-wing platform.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    base = sub.add_parser("baselines", help="run PID, APID and MRAC alone on the six conditions",
                          description="Run each classical controller alone on each operating "
                          "condition and compare the last-quarter cost with the paper's Table 11.")
    base.add_argument("--seconds", type=positive(float), default=10.0,
                      help="plant time per cell in seconds (default 10)")
    base.add_argument("--conditions", type=choices_list(CONDITIONS), default=list(CONDITIONS),
                      help="comma-separated subset of: " + ", ".join(CONDITIONS))
    base.add_argument("--controllers", type=choices_list(CONTROLLERS), default=list(CONTROLLERS),
                      help="comma-separated subset of: " + ", ".join(CONTROLLERS))
    base.add_argument("--integrator", choices=("fast", "radau"), default=None,
                      help="plant integrator (default: sim.integrator from the config)")
    base.add_argument("--workers", type=positive(int), default=None,
                      help="parallel processes (default: one per core)")
    add_set_option(base, "override a config value, e.g. --set plant.motor.const_motor=0.08")
    base.add_argument("--plot", metavar="PNG", default=None,
                      help="also write a bar chart of ours vs the paper to this PNG file")
    base.add_argument("--json", action="store_true", help="print the results as JSON")
    base.add_argument("--quiet", action="store_true", help="no progress bar")
    base.set_defaults(func=cmd_baselines)

    bench.add_parser(sub)
    run.add_parser(sub)
    experiment.add_parser(sub)
    demo = sub.add_parser("demo", help="loopback demo: plant, edge and cloud as processes on 127.0.0.1",
                          description="Start the three roles on this machine, run, report, stop.")
    demo.add_argument("--steps", type=positive(int), default=16_000,
                      help="plant steps (default 16000 = 8 s of plant time: in sync, about 2.5 min "
                      "on 2 cores)")
    demo.add_argument("--condition", choices=CONDITIONS, default="load1-60hz",
                      help="operating condition (default load1-60hz)")
    demo.add_argument("--controller", choices=CONTROLLERS, default="pid",
                      help="classical controller (default pid)")
    demo.add_argument("--pacing", choices=("sync", "lockstep", "realtime"), default="sync",
                      help="sync (default): the trainer sets the pace, the actor learns as in "
                      "process; lockstep: the plant waits for each ACTION, the trainer gets the "
                      "CPU the loop leaves; realtime: a 2000 Hz wall clock")
    demo.add_argument("--netns", action="store_true",
                      help="three hosts for real: each role in its own network namespace, veth links "
                      "between them, HMAC on (root and iproute2; lockstep)")
    demo.add_argument("--netem", type=_netem, default=(0.0, 0.0), metavar="LOSS,DELAY_MS",
                      help="with --netns: loss fraction and delay on every link, e.g. 0.05,1 "
                      "(tc netem; the roles' fault injection where the kernel has no netem)")
    demo.add_argument("--rt", action=argparse.BooleanOptionalAction, default=None,
                      help="real-time layout: plant and edge pinned to the last CPU under SCHED_FIFO "
                      "(edge above plant), the cloud on the others; needs root or CAP_SYS_NICE "
                      "(default: on in sync and realtime pacing wherever SCHED_FIFO is permitted; "
                      "--no-rt to run every role where the OS puts it)")
    demo.add_argument("--seed", type=int, default=None,
                      help="seed (default: seed from the config; the same on every role)")
    demo.add_argument("--config", default=None, metavar="YAML",
                      help="YAML config for every role (default: the shipped default)")
    add_set_option(demo, "override a config value on every role")
    demo.add_argument("--faults", default=None, metavar="SPEC",
                      help="fault injection on every link, e.g. loss=0.1,dup=0.05,reorder=0.05,corrupt=0.01")
    demo.add_argument("--out", "--run-dir", dest="out", type=Path, default=None, metavar="DIR",
                      help="the run directory (default runs/demo-<time>)")
    demo.add_argument("--json", action="store_true", help="print the report as JSON")
    demo.add_argument("--quiet", action="store_true", help="no progress bar")
    demo.set_defaults(func=cmd_demo)
    sk = sub.add_parser("soak", help="the realtime loop for N minutes: memory and latency drift")
    sk.add_argument("--minutes", type=positive(float), default=30.0, help="duration (default 30)")
    sk.add_argument("--interval-s", type=positive(float), default=10.0,
                    help="seconds per recorded interval (default 10)")
    sk.add_argument("--rt", action="store_true",
                    help="the real-time layout (SCHED_FIFO, pinned; root or CAP_SYS_NICE)")
    sk.add_argument("--condition", choices=CONDITIONS, default="load1-60hz")
    sk.add_argument("--out", type=Path, default=None, help="default runs/soak-<time>")
    sk.add_argument("--json", action="store_true", help="print the result as JSON")
    sk.add_argument("--quiet", action="store_true", help="no progress bar")
    sk.set_defaults(func=cmd_soak)
    fz = sub.add_parser("fuzz", help="hostile datagrams on every link of the live roles: they "
                        "must survive, keep answering and count every one")
    fz.add_argument("--role", choices=("plant", "edge", "cloud", "all"), default="all",
                    help="whose links: plant (from the edge), edge (from the plant and from the "
                    "cloud, a live plant beside), cloud (from the edge); default all")
    fz.add_argument("--count", type=positive(int), default=100_000,
                    help="hostile datagrams per link (default 100000)")
    fz.add_argument("--seed", type=int, default=0, help="mutation seed")
    fz.add_argument("--pacing", choices=("lockstep", "sync", "realtime"), default="lockstep",
                    help="the plant's and the edge's pacing (default lockstep)")
    fz.add_argument("--json", action="store_true", help="print the results as JSON")
    fz.set_defaults(func=cmd_fuzz)
    return parser


def _terminated(signum, frame):
    raise KeyboardInterrupt  # SIGTERM takes Ctrl-C's clean-up path


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _terminated) if in_main else None
    try:
        return args.func(args)
    except Crl2rtError as exc:
        print(f"crl2rt: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("crl2rt: interrupted", file=sys.stderr)
        return 130
    finally:
        if in_main:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
