"""How much a classical controller's cost varies from one window of steps to the next: the
noise the composer's segment judgements (and its abort margin) have to stand above.

Usage: python scripts/cost_noise.py RUN_DIR [--windows 1000,2000] [--mode classical]

RUN_DIR is a ``crl2rt experiment --out DIR`` folder. For each cell of the mode (default: the
classical controller alone, whose cost is stationary) the 500-step cost curve
(``cells/*/curve.npy``) is cut into windows from step 0, aligned with the composer's segments,
and the mean cost of each window is taken. Prints Markdown: per cell and window length the
coefficient of variation (std / mean of the window means) and max / mean, then the range over
each controller's cells.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from crl2rt.experiment.cells import CURVE_BIN


def window_means(curve: np.ndarray, window_steps: int) -> np.ndarray:
    """Mean cost of each whole ``window_steps`` window of a ``CURVE_BIN``-step curve."""
    per = window_steps // CURVE_BIN
    n = len(curve) // per * per
    return curve[:n].reshape(-1, per).mean(axis=1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", type=Path)
    ap.add_argument("--windows", default="1000,2000", help="window lengths in steps (default: 1000,2000)")
    ap.add_argument("--mode", default="classical", choices=("classical", "crl2rt", "rl"))
    args = ap.parse_args()
    windows = [int(w) for w in args.windows.split(",")]
    bad = [w for w in windows if w <= 0 or w % CURVE_BIN]
    if bad:
        raise SystemExit(f"--windows: {bad} not a positive multiple of the curve's {CURVE_BIN}-step bins")
    results = args.run / "results.json"
    if not results.exists():
        raise SystemExit(f"{results}: not found (give a `crl2rt experiment --out DIR` folder)")
    rows = [r for r in json.loads(results.read_text())["cells"] if r["mode"] == args.mode]
    heads = "".join(f" CV {w} | max/mean {w} |" for w in windows)
    print(f"| cell |{heads}")
    print("|---|" + "---|---|" * len(windows))
    spread = {}  # (controller, window) -> [(cv, max/mean)]
    for r in sorted(rows, key=lambda r: r["cell"]):
        curve = np.load(args.run / "cells" / r["cell"] / "curve.npy")
        cols = ""
        for w in windows:
            m = window_means(curve, w)
            if len(m) < 2:
                cols += " – | – |"
                continue
            cv, peak = m.std() / m.mean(), m.max() / m.mean()
            spread.setdefault((r["controller"], w), []).append((cv, peak))
            cols += f" {cv:.3f} | {peak:.2f} |"
        print(f"| {r['cell']} |{cols}")
    print()
    for (controller, w), got in sorted(spread.items()):
        cv, peak = np.array(got).T
        print(f"{controller}, {w}-step windows, {len(got)} cells: CV {cv.min():.3f}-{cv.max():.3f}, "
              f"max/mean {peak.min():.2f}-{peak.max():.2f}")


if __name__ == "__main__":
    main()
