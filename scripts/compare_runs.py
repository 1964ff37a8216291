"""Two ``crl2rt experiment`` output folders side by side: the Table 11 analog of the first with
the second's improvement in a "before" column, and the count of targets met in each.

Usage: python scripts/compare_runs.py NEW_DIR [OLD_DIR] [--seeds 0,1] [--per-seed]

Both folders hold results.json (``crl2rt experiment --out DIR``; a results JSON file itself is
taken too). Either may be several joined by ``+`` (``A+B``), whose cells are pooled: a CRL2RT
cell in two of them is an error; a controller alone is the same life in every run of its seed,
and the first is kept. Costs are seed means over the seeds present in each (or only those
given); ``--per-seed`` adds each seed's improvement in NEW_DIR as a column (blank where that
seed lacks the cell), and the count of cells better than the controller alone in every seed
they have. Without OLD_DIR the "before" column and counts are left out. Prints Markdown.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from crl2rt.experiment.tables import table11


def _cells(spec: Path) -> list[dict]:
    """The cells of one folder (or results file), or of several joined by '+'."""
    seen: dict[tuple, dict] = {}
    for part in map(Path, str(spec).split("+")):
        for r in json.loads((part if part.is_file() else part / "results.json").read_text())["cells"]:
            key = (r["condition"], r["controller"], r["mode"], r["seed"])
            if key in seen and r["mode"] != "classical":
                raise SystemExit(f"compare_runs: cell {key} is in two of the folders {spec}")
            seen.setdefault(key, r)
    return list(seen.values())


def _records(spec: Path, seeds: set[int] | None) -> list[dict]:
    rows = [r for r in _cells(spec) if r["mode"] != "rl" and (seeds is None or r["seed"] in seeds)]
    return table11(rows)[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("new", type=Path)
    ap.add_argument("old", type=Path, nargs="?", help="the folder to compare with (optional)")
    ap.add_argument("--seeds", default=None, help="comma-separated seeds to keep (default: all)")
    ap.add_argument("--per-seed", action="store_true", help="a column per seed of NEW_DIR")
    args = ap.parse_args()
    seeds = {int(s) for s in args.seeds.split(",")} if args.seeds else None
    new = _records(args.new, seeds)
    old = _records(args.old, seeds) if args.old else []
    before = {(r["controller"], r["condition"]): r for r in old}
    per_seed = {}  # seed -> {(controller, condition): improvement}
    if args.per_seed:
        present = {r["seed"] for r in _cells(args.new)}
        for s in sorted(present if seeds is None else present & seeds):
            per_seed[s] = {(r["controller"], r["condition"]): r["improvement"]
                           for r in _records(args.new, {s})}
    seed_heads = "".join(f" seed {s} |" for s in per_seed)
    before_head = " before |" if old else ""
    print(f"| controller | condition | classical | CRL2RT | improvement |{seed_heads}{before_head}"
          " paper improvement | seeds | CRL2RT damage | target |")
    print("|---|---|---|---|---|" + "---|" * (len(per_seed) + bool(old)) + "---|---|---|---|")
    for r in new:
        key = (r["controller"], r["condition"])
        b = before.get(key)
        need = 0.0 if r["condition"].endswith("20hz") else r["paper_improvement"]
        seed_cols = "".join(f" {100 * imp[key]:+.1f} % |" if key in imp else " |"
                            for imp in per_seed.values())
        print(f"| {r['controller'].upper()} | {r['condition']} | {r['classical']:.4f} | {r['crl2rt']:.4f} "
              f"| {100 * r['improvement']:+.1f} % |{seed_cols}"
              + ((f" {100 * b['improvement']:+.1f} %" if b else "") + " |" if old else "") +
              f" {100 * r['paper_improvement']:+.1f} % | {r['seeds']} | {r['damage']} | "
              f"{'met' if r['target_met'] else 'not met'} (≥ {100 * need:+.1f} %) |")
    if per_seed:
        every = sum(all(imp[key] > 0 for imp in per_seed.values() if key in imp)
                    for key in ((r["controller"], r["condition"]) for r in new))
        print(f"\nBetter than the controller alone in every seed: {every} of {len(new)}.")
    better = sum(r["improvement"] > 0 for r in new)
    change = [100 * (r["improvement"] - before[(r["controller"], r["condition"])]["improvement"])
              for r in new if (r["controller"], r["condition"]) in before]
    if change:
        print(f"\nImprovement against before: {sum(change) / len(change):+.1f} points on average, "
              f"up in {sum(c > 0 for c in change)} of {len(change)} cells.")
    if not old:
        print(f"\n{sum(r['target_met'] for r in new)} of {len(new)} targets met; CRL2RT better "
              f"than the controller alone in {better}.")
        return
    print(f"\n{sum(r['target_met'] for r in new)} of {len(new)} targets met (before: "
          f"{sum(r['target_met'] for r in old)} of {len(old)}); CRL2RT better than the controller "
          f"alone in {better} (before: {sum(r['improvement'] > 0 for r in old)}).")


if __name__ == "__main__":
    main()
