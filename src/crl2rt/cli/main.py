"""``crl2rt``: the umbrella command (baselines, bench, run). Parses, loads config, runs, prints."""

from __future__ import annotations

import argparse
import json
import sys

from crl2rt.cli import bench, run
from crl2rt.cli.args import choices_list, overrides, positive
from crl2rt.errors import Crl2rtError
from crl2rt.paper import CONDITIONS, CONTROLLERS


def cmd_baselines(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from crl2rt.config import load_config
    from crl2rt.runtime.baselines import run_baselines

    steps = int(round(args.seconds / load_config().sim.dt))
    cells = len(args.conditions) * len(args.controllers)
    with tqdm(total=cells, desc="baselines", unit="cell", disable=args.json or args.quiet,
              file=sys.stderr) as bar:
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



def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="crl2rt", description="CRL2RT: real-time cloud/edge RL control of a tandem-wing platform.")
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
    base.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                      help="override a config value, e.g. --set plant.motor.const_motor=0.08")
    base.add_argument("--plot", metavar="PNG", default=None,
                      help="also write a bar chart of ours vs the paper to this PNG file")
    base.add_argument("--json", action="store_true", help="print the results as JSON")
    base.add_argument("--quiet", action="store_true", help="no progress bar")
    base.set_defaults(func=cmd_baselines)

    bench.add_parser(sub)
    run.add_parser(sub)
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
