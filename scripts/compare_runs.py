"""Two ``crl2rt experiment`` output folders side by side: the Table 11 analog of the first with
the second's improvement in a "before" column, and the count of targets met in each.

Usage: python scripts/compare_runs.py NEW_DIR OLD_DIR [--seeds 0,1]

Both folders hold results.json (``crl2rt experiment --out DIR``). Costs are seed means over
the seeds present in each (or only those given). Prints Markdown.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from crl2rt.experiment.tables import table11


def _records(folder: Path, seeds: set[int] | None) -> list[dict]:
    rows = json.loads((folder / "results.json").read_text())["cells"]
    rows = [r for r in rows if r["mode"] != "rl" and (seeds is None or r["seed"] in seeds)]
    return table11(rows)[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("new", type=Path)
    ap.add_argument("old", type=Path)
    ap.add_argument("--seeds", default=None, help="comma-separated seeds to keep (default: all)")
    args = ap.parse_args()
    seeds = {int(s) for s in args.seeds.split(",")} if args.seeds else None
    new, old = _records(args.new, seeds), _records(args.old, seeds)
    before = {(r["controller"], r["condition"]): r for r in old}
    print("| controller | condition | classical | CRL2RT | improvement | before | paper improvement "
          "| seeds | CRL2RT damage | target |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in new:
        b = before.get((r["controller"], r["condition"]))
        need = 0.0 if r["condition"].endswith("20hz") else r["paper_improvement"]
        print(f"| {r['controller'].upper()} | {r['condition']} | {r['classical']:.4f} | {r['crl2rt']:.4f} "
              f"| {100 * r['improvement']:+.1f} % | "
              + (f"{100 * b['improvement']:+.1f} %" if b else "") +
              f" | {100 * r['paper_improvement']:+.1f} % | {r['seeds']} | {r['damage']} | "
              f"{'met' if r['target_met'] else 'not met'} (≥ {100 * need:+.1f} %) |")
    better = sum(r["improvement"] > 0 for r in new)
    print(f"\n{sum(r['target_met'] for r in new)} of {len(new)} targets met (before: "
          f"{sum(r['target_met'] for r in old)} of {len(old)}); CRL2RT better than the controller "
          f"alone in {better} (before: {sum(r['improvement'] > 0 for r in old)}).")


if __name__ == "__main__":
    main()
