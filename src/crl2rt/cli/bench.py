"""``crl2rt bench plant|edge|trainer|wire|cell``: benchmarks, each a ratio against a baseline in the
same run."""

from __future__ import annotations

import argparse
import json

from crl2rt.cli.args import choices_list, positive
from crl2rt.cli.progress import progress_bar
from crl2rt.extras import require_torch
from crl2rt.paper import CONDITIONS, CONTROLLERS


def cmd_bench_plant(args: argparse.Namespace) -> int:
    from crl2rt.bench import plant

    with progress_bar(len(args.conditions), "bench plant", "condition",
                      disable=args.json or args.quiet) as bar:
        report = plant.run(args.seconds, args.conditions, on_done=lambda r: bar.update(1),
                           substeps=args.substeps)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"Plant integrators, {args.seconds:g} s closed-loop PID per condition, "
          f"{report['conditions'][0]['substeps']} substeps "
          f"(reference: SciPy Radau rtol {report['conditions'][0]['radau_rtol']:g}, "
          f"atol {report['conditions'][0]['radau_atol']:g})")
    print(f"{'condition':<12} {'scipy µs':>9} {'fast µs':>8} {'fast p99':>8} {'speedup':>8} "
          f"{'vs loose':>8} {'max|Δφ|':>9} {'max|Δθ|':>9}")
    for r in report["conditions"]:
        print(f"{r['condition']:<12} {r['scipy_step_us']:9.1f} {r['fast_step_us']:8.1f} "
              f"{r['fast_p99_us']:8.1f} {r['speedup']:8.1f} {r['speedup_vs_loose']:8.1f} "
              f"{r['max_phi_dev_rad']:9.2e} {r['max_theta_dev_rad']:9.2e}")
    t = report["targets"]
    print(f"worst case: speedup {report['speedup']:.1f} (target >= {t['speedup']:g}), "
          f"max|Δφ| {report['max_phi_dev_rad']:.2e} (<= {t['max_phi_dev_rad']:g}), "
          f"max|Δθ| {report['max_theta_dev_rad']:.2e} (<= {t['max_theta_dev_rad']:g})")
    return 0


def cmd_bench_edge(args: argparse.Namespace) -> int:
    from crl2rt.bench import edge

    with progress_bar(args.steps, "bench edge", "step", disable=args.json or args.quiet) as bar:
        report = edge.run(args.steps, args.condition, args.controller, progress=bar.update)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"Edge node, {report['steps']} steps on {report['condition']} with {report['controller']} "
          f"(1:1 interleave, actor {'-'.join(str(layer[0]) for layer in report['network'])}-4), µs")
    print(f"{'stage':<16} {'count':>7} {'median':>8} {'p99':>8} {'p99.9':>8} {'max':>8}")
    for name, st in report["stages"].items():
        print(f"{name:<16} {int(st['count']):7d} {st['median_us']:8.2f} {st['p99_us']:8.2f} "
              f"{st['p999_us']:8.2f} {st['max_us']:8.2f}")
    t = report["targets"]
    print(f"slowest control frequency {report['slowest_control_hz']:,.0f} Hz "
          f"(1 / p99.9; {report['vs_paper_slowest']:.1f}x the paper's 395 µs cycle)")
    print(f"path median {report['total_median_us']:.1f} µs, {report['path_vs_actor']:.2f}x the "
          f"NumPy actor's {report['numpy_infer_us']:.2f} µs (target <= {t['path_vs_actor']:g}x); "
          f"p99.9 {report['total_p999_us']:.1f} µs, {report['path_p999_vs_median']:.2f}x the "
          f"median (target <= {t['path_p999_vs_median']:g}x); of it, take_applied "
          f"{report['take_applied_us']:.2f} µs")
    if report["torch_infer_us"] is None:
        print(f"actor inference: NumPy {report['numpy_infer_us']:.2f} µs; torch not installed, "
              "no baseline")
    else:
        print(f"actor inference median: NumPy {report['numpy_infer_us']:.2f} µs, eager torch "
              f"{report['torch_infer_us']:.2f} µs: NumPy {report['numpy_vs_torch']:.1f}x faster "
              f"(target >= {t['numpy_vs_torch']:g}); the actor stage inside the edge step: "
              f"NumPy {report['numpy_edge_actor_median_us']:.1f} µs, torch "
              f"{report['torch_edge_actor_median_us']:.1f} µs median")
    return 0


def cmd_bench_trainer(args: argparse.Namespace) -> int:
    require_torch("crl2rt bench trainer")
    from crl2rt.bench import trainer

    devices = None if args.device == "auto" else (args.device,)
    report = trainer.run(args.updates, devices)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"Learner updates (critic batch {report['critic_batch']}, critic "
          f"{report['critic_hidden']}; actor batch {report['actor_batch']})")
    print(f"{'device':<8} {'median ms':>9} {'p99 ms':>8} {'updates/s':>10} {'per 2 kHz step':>14} "
          f"{'floor ms':>8} {'floor p99':>9} {'vs floor':>8} {'library Lion ms':>15} {'ratio':>6}")
    for r in report["devices"]:
        print(f"{r['device']:<8} {r['update_median_ms']:9.2f} {r['update_p99_ms']:8.2f} "
              f"{r['updates_per_s']:10.0f} {r['updates_per_control_step']:14.3f} "
              f"{r['matmul_floor_median_ms']:8.2f} {r['matmul_floor_p99_ms']:9.2f} "
              f"{r['vs_matmul_floor']:8.2f} {r['library_lion_median_ms']:15.2f} "
              f"{r['vs_library_lion']:6.3f}")
    print(f"(floor: the update's {report['devices'][0]['matmul_products']} bare matrix products, "
          f"vs floor = update / floor, target <= {report['targets']['vs_matmul_floor']:g}; "
          "library Lion: the same update with lion-pytorch's per-parameter Lion; all three "
          "timed in alternation; ratio = ours / library)")
    return 0


def cmd_bench_wire(args: argparse.Namespace) -> int:
    from crl2rt.bench import wire

    report = wire.run(args.steps, args.seconds, args.condition, layouts=args.layouts)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    t = report["targets"]
    print(f"Loopback, three processes, {report['condition']}, trainer running")
    print(f"lockstep: {report['lockstep_steps']} steps at {report['lockstep_steps_per_s']:,.0f} steps/s "
          f"(target >= {t['lockstep_steps_per_s']:,.0f}); in process without sockets "
          f"{report['in_process_steps_per_s']:,.0f} steps/s: ratio {report['lockstep_vs_in_process']:.2f}")
    for hop, lat in report["lockstep_hops_us"].items():
        print(f"  one-way {hop:<14} median {lat['median_us']:7.1f} µs  p99 {lat['p99_us']:8.1f} µs  "
              f"max {lat['max_us']:9.1f} µs")
    for rt in report["realtime"]:
        print(f"realtime, {rt['layout']} layout: {rt['steps']} steps in {report['realtime_seconds']:g} s "
              f"at {rt['control_hz']:,.0f} Hz; missed deadlines {rt['missed_deadlines']} "
              f"({100 * rt['missed_fraction']:.3f} %, target <= {100 * t['realtime_missed_fraction']:g} %), "
              f"overruns {rt['overruns']}, longest run of missed deadlines {rt['longest_miss_run']} "
              f"steps, learner updates {rt['updates']}")
    if len(report["realtime"]) == 1:
        print("  (the rt layout needs SCHED_FIFO: root or CAP_SYS_NICE)")
    return 0


def cmd_bench_cell(args: argparse.Namespace) -> int:
    require_torch("crl2rt bench cell")
    from crl2rt.bench import cell

    with progress_bar(args.steps, "bench cell", "step", disable=args.json or args.quiet) as bar:
        report = cell.run(args.steps, args.condition, args.controller, args.preset,
                          progress=bar.update)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"A CRL2RT cell of the {report['preset']} preset, {report['controller']} on "
          f"{report['condition']}: {report['steps']} steps, {report['updates']} learner updates, "
          f"{report['wall_s']:.1f} s ({report['us_per_step']:.0f} µs a step)")
    print(f"{'part':<7} {'seconds':>8} {'share':>6} {'floor s':>8} {'vs floor':>8}")
    for part, spent in report["spent_s"].items():
        floor = report["floor_s"].get(part)
        ratio = report.get(f"{part}_vs_floor")
        print(f"{part:<7} {spent:8.2f} {100 * report['share'][part]:5.1f}% "
              f"{floor if floor is not None else float('nan'):8.2f} "
              f"{ratio if ratio is not None else float('nan'):8.2f}")
    per = report["floor_per"]
    print(f"wall / floors = {report['vs_floor']:.2f} (floors: edge step {per['edge'] * 1e6:.1f} µs, "
          f"plant step {per['plant'] * 1e6:.1f} µs, learner update {per['train'] * 1e3:.2f} ms, "
          "the mean of experiment/speed.py's medians before and after; rest: the driver and the "
          "timers)")
    return 0


def _add_life_options(parser, controller_help: str) -> None:
    """--condition, --controller, --json, --quiet: the options of a bench that runs one life."""
    parser.add_argument("--condition", choices=CONDITIONS, default="load1-60hz",
                        help="operating condition (default load1-60hz)")
    parser.add_argument("--controller", choices=CONTROLLERS, default="pid", help=controller_help)
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def add_parser(sub) -> None:
    bench = sub.add_parser("bench", help="benchmarks (ratios against a baseline in the same run)")
    bench_sub = bench.add_subparsers(dest="bench", required=True, metavar="WHAT")
    bp = bench_sub.add_parser("plant", help="fast integrator vs SciPy Radau: speed and deviation")
    bp.add_argument("--seconds", type=positive(float), default=1.0,
                    help="closed-loop plant time per condition (default 1)")
    bp.add_argument("--conditions", type=choices_list(CONDITIONS), default=list(CONDITIONS),
                    help="comma-separated subset of: " + ", ".join(CONDITIONS))
    bp.add_argument("--substeps", type=positive(int), default=None,
                    help="fast-integrator substeps per step (default: sim.substeps)")
    bp.add_argument("--json", action="store_true", help="print the report as JSON")
    bp.add_argument("--quiet", action="store_true", help="no progress bar")
    bp.set_defaults(func=cmd_bench_plant)
    be = bench_sub.add_parser("edge", help="edge node per-stage latency; NumPy vs torch actor")
    be.add_argument("--steps", type=positive(int), default=40_000,
                    help="closed-loop control steps (default 40000 = 20 s of plant time)")
    _add_life_options(be, "classical controller in the interleave (default pid)")
    be.set_defaults(func=cmd_bench_edge)
    bt = bench_sub.add_parser("trainer", help="learner updates per second on CPU (and CUDA)")
    bt.add_argument("--updates", type=positive(int), default=300, help="timed updates (default 300)")
    bt.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto",
                    help="auto: CPU, and CUDA when present (default)")
    bt.add_argument("--json", action="store_true", help="print the report as JSON")
    bt.set_defaults(func=cmd_bench_trainer)
    bw = bench_sub.add_parser("wire", help="three processes on loopback: lockstep rate, deadlines")
    bw.add_argument("--steps", type=positive(int), default=20_000, help="lockstep steps (default 20000)")
    bw.add_argument("--seconds", type=positive(float), default=60.0,
                    help="realtime pacing duration (default 60)")
    bw.add_argument("--condition", choices=CONDITIONS, default="load1-60hz")
    bw.add_argument("--layouts", type=choices_list(("default", "rt")), default=None,
                    help="realtime layouts to measure: default,rt (default: both where SCHED_FIFO "
                    "is allowed, else default)")
    bw.add_argument("--json", action="store_true", help="print the report as JSON")
    bw.set_defaults(func=cmd_bench_wire)
    bc = bench_sub.add_parser("cell", help="a CRL2RT cell's wall time by part, against the floors")
    bc.add_argument("--steps", type=positive(int), default=16_000,
                    help="control steps of the life (default 16000)")
    bc.add_argument("--preset", choices=("quick", "paper"), default="paper",
                    help="the preset whose config the cell takes (default paper)")
    _add_life_options(bc, "classical controller (default pid)")
    bc.set_defaults(func=cmd_bench_cell)
