"""Wall time and composer branches per cell of a ``crl2rt experiment`` output folder.

Usage: python scripts/cell_stats.py RUN_DIR [--mode crl2rt] [--condition 40hz]

Prints Markdown: one row per cell (condition, controller, seed, wall time, updates, and how
often each composer branch was taken, ``abort`` included), then the median and total wall
time per mode. ``--mode`` and ``--condition`` keep the cells whose mode equals / condition
contains the value. The figures docs/results.md quotes for "per-cell wall time" and "aborts
per life" come from here.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from crl2rt.cloud.composer import BRANCHES


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--mode", default=None, help="classical, crl2rt or rl (default: all)")
    ap.add_argument("--condition", default="", help="keep conditions containing this, e.g. 40hz")
    args = ap.parse_args()
    rows = json.loads((args.run_dir / "results.json").read_text())["cells"]
    rows = [r for r in rows if (args.mode is None or r["mode"] == args.mode)
            and args.condition in r["condition"]]
    if not rows:
        raise SystemExit(f"no cells in {args.run_dir} match --mode {args.mode} "
                         f"--condition {args.condition!r}")
    print("| condition | controller | mode | seed | wall s | updates | " + " | ".join(BRANCHES) + " |")
    print("|---|---|---|---|---|---|" + "---|" * len(BRANCHES))
    for r in sorted(rows, key=lambda r: (r["mode"], r["controller"], r["condition"], r["seed"])):
        b = r.get("composer_branches", {})
        counts = " | ".join(str(b.get(name, "")) for name in BRANCHES)
        print(f"| {r['condition']} | {r['controller']} | {r['mode']} | {r['seed']} | "
              f"{r['wall_s']:.0f} | {r['updates']} | {counts} |")
    print()
    for mode in sorted({r["mode"] for r in rows}):
        walls = [r["wall_s"] for r in rows if r["mode"] == mode]
        print(f"{mode}: {len(walls)} cells, median {statistics.median(walls):.0f} s, "
              f"total {sum(walls) / 60:.1f} min (one core each)")


if __name__ == "__main__":
    main()
