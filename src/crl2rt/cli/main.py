"""``crl2rt``: the umbrella command (baselines, bench plant|edge). Parses, loads config, runs, prints."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

import yaml

from crl2rt.errors import Crl2rtError
from crl2rt.paper import CONDITIONS, CONTROLLERS


def _overrides(pairs: list[str]) -> dict[str, Any]:
    out = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise SystemExit(f"crl2rt: --set expects KEY=VALUE (e.g. sim.integrator=radau), got {pair!r}")
        out[key] = yaml.safe_load(value)
    return out


def _positive(kind):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
        if value <= 0:
            raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
        return value
    return parse


def _choices_list(valid: tuple[str, ...]):
    def parse(text: str) -> list[str]:
        items = [t.strip() for t in text.split(",") if t.strip()]
        bad = [t for t in items if t not in valid]
        if bad or not items:
            raise argparse.ArgumentTypeError(f"unknown {bad or text!r}; valid: {', '.join(valid)}")
        return items
    return parse


def cmd_baselines(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from crl2rt.config import load_config
    from crl2rt.runtime.baselines import run_baselines

    steps = int(round(args.seconds / load_config().sim.dt))
    cells = len(args.conditions) * len(args.controllers)
    with tqdm(total=cells, desc="baselines", unit="cell", disable=args.json or args.quiet,
              file=sys.stderr) as bar:
        results = run_baselines(steps, args.conditions, args.controllers, args.integrator,
                                _overrides(args.set), args.workers,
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


def cmd_bench_plant(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from crl2rt.bench import plant

    with tqdm(total=len(args.conditions), desc="bench plant", unit="condition",
              disable=args.json or args.quiet, file=sys.stderr) as bar:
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
    from tqdm import tqdm

    from crl2rt.bench import edge

    with tqdm(total=args.steps, desc="bench edge", unit="step", disable=args.json or args.quiet,
              file=sys.stderr) as bar:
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
    print(f"total median {report['total_median_us']:.1f} µs (target <= {t['total_median_us']:g}), "
          f"p99.9 {report['total_p999_us']:.1f} µs (target <= {t['total_p999_us']:g})")
    if report["torch_infer_us"] is None:
        print(f"actor inference: NumPy {report['numpy_infer_us']:.2f} µs; torch not installed, "
              "no baseline")
    else:
        print(f"actor inference median: NumPy {report['numpy_infer_us']:.2f} µs, eager torch "
              f"{report['torch_infer_us']:.2f} µs: NumPy {report['numpy_vs_torch']:.1f}x faster "
              f"(target >= {t['numpy_vs_torch']:g}); whole step with the torch actor "
              f"{report['torch_edge_total_median_us']:.1f} µs median")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="crl2rt", description="CRL2RT: real-time cloud/edge RL control of a tandem-wing platform.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    base = sub.add_parser("baselines", help="run PID, APID and MRAC alone on the six conditions",
                          description="Run each classical controller alone on each operating "
                          "condition and compare the last-quarter cost with the paper's Table 11.")
    base.add_argument("--seconds", type=_positive(float), default=10.0,
                      help="plant time per cell in seconds (default 10)")
    base.add_argument("--conditions", type=_choices_list(CONDITIONS), default=list(CONDITIONS),
                      help="comma-separated subset of: " + ", ".join(CONDITIONS))
    base.add_argument("--controllers", type=_choices_list(CONTROLLERS), default=list(CONTROLLERS),
                      help="comma-separated subset of: " + ", ".join(CONTROLLERS))
    base.add_argument("--integrator", choices=("fast", "radau"), default=None,
                      help="plant integrator (default: sim.integrator from the config)")
    base.add_argument("--workers", type=_positive(int), default=None,
                      help="parallel processes (default: one per core)")
    base.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                      help="override a config value, e.g. --set plant.motor.const_motor=0.08")
    base.add_argument("--plot", metavar="PNG", default=None,
                      help="also write a bar chart of ours vs the paper to this PNG file")
    base.add_argument("--json", action="store_true", help="print the results as JSON")
    base.add_argument("--quiet", action="store_true", help="no progress bar")
    base.set_defaults(func=cmd_baselines)

    bench = sub.add_parser("bench", help="benchmarks (ratios against a baseline in the same run)")
    bench_sub = bench.add_subparsers(dest="bench", required=True, metavar="WHAT")
    bp = bench_sub.add_parser("plant", help="fast integrator vs SciPy Radau: speed and deviation")
    bp.add_argument("--seconds", type=_positive(float), default=1.0,
                    help="closed-loop plant time per condition (default 1)")
    bp.add_argument("--conditions", type=_choices_list(CONDITIONS), default=list(CONDITIONS),
                    help="comma-separated subset of: " + ", ".join(CONDITIONS))
    bp.add_argument("--substeps", type=_positive(int), default=None,
                    help="fast-integrator substeps per step (default: sim.substeps)")
    bp.add_argument("--json", action="store_true", help="print the report as JSON")
    bp.add_argument("--quiet", action="store_true", help="no progress bar")
    bp.set_defaults(func=cmd_bench_plant)
    be = bench_sub.add_parser("edge", help="edge node per-stage latency; NumPy vs torch actor")
    be.add_argument("--steps", type=_positive(int), default=40_000,
                    help="closed-loop control steps (default 40000 = 20 s of plant time)")
    be.add_argument("--condition", choices=CONDITIONS, default="load1-60hz",
                    help="operating condition (default load1-60hz)")
    be.add_argument("--controller", choices=CONTROLLERS, default="pid",
                    help="classical controller in the interleave (default pid)")
    be.add_argument("--json", action="store_true", help="print the report as JSON")
    be.add_argument("--quiet", action="store_true", help="no progress bar")
    be.set_defaults(func=cmd_bench_edge)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except Crl2rtError as exc:
        print(f"crl2rt: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("crl2rt: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
