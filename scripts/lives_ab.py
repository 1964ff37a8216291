"""Two ``crl2rt experiment`` runs life by life: each CRL2RT life's last-quarter cost over its
controller alone's (same seed and reference) in A and in B, with the guard's trips, the
composer's aborts and B's held share; then the lives within 1.02 in each, how many B made
better or worse by half a point or more, and the mean standard deviation over seeds of the
cells with more than one.

Usage: python scripts/lives_ab.py A B

A and B are ``--out`` folders (results.json, or cells/*/summary.json while a run is under
way) or results.json files. A life is compared where both have it; the controller alone is
taken from A, or from B where A lacks it (a classical life is the same in every run of its
seed on one kind of CPU).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

BOUND = 1.02
POINT = 0.005  # half a point of the ratio: "better" or "worse"


def lives(spec: str) -> dict[str, dict]:
    path = Path(spec)
    if path.is_dir() and not (path / "results.json").exists():
        return {s["cell"]: s for s in (json.loads(f.read_text())
                                       for f in path.glob("cells/*/summary.json"))}
    results = path if path.is_file() else path / "results.json"
    return {c["cell"]: c for c in json.loads(results.read_text())["cells"]}


def rows(a: dict[str, dict], b: dict[str, dict]) -> list[tuple]:
    out = []
    for name in sorted(b):
        if b[name]["mode"] != "crl2rt" or name not in a:
            continue
        alone = name.replace("crl2rt", "classical")
        base = (a.get(alone) or b[alone])["cost_last_quarter"]
        out.append((name, a[name]["cost_last_quarter"] / base, b[name]["cost_last_quarter"] / base,
                    a[name]["guard"]["trips"], b[name]["guard"]["trips"],
                    a[name].get("composer_branches", {}).get("abort", 0),
                    b[name].get("composer_branches", {}).get("abort", 0),
                    b[name]["guard"]["held_fraction"]))
    return out


def spread(ratios: dict[str, list[float]]) -> float:
    sds = [np.std([100 * (1 - r) for r in v], ddof=1) for v in ratios.values() if len(v) > 1]
    return float(np.mean(sds)) if sds else float("nan")


def main(a_spec: str, b_spec: str) -> None:
    table = rows(lives(a_spec), lives(b_spec))
    print(f"{'life':30s} {'A':>6s} {'B':>6s} {'d':>7s}  trips A/B  aborts A/B  heldB")
    for name, ra, rb, ta, tb, aa, ab, held in table:
        print(f"{name:30s} {ra:6.3f} {rb:6.3f} {rb - ra:+7.3f}  {ta:4d}/{tb:<4d}  {aa:4d}/{ab:<4d}"
              f"  {100 * held:4.0f}%")
    if not table:
        return
    ra, rb = np.array([r[1] for r in table]), np.array([r[2] for r in table])
    print(f"n {len(table)}: within {BOUND} A {np.sum(ra <= BOUND)} B {np.sum(rb <= BOUND)}; "
          f"largest A {ra.max():.3f} B {rb.max():.3f}; mean ratio A {ra.mean():.3f} "
          f"B {rb.mean():.3f}; B better by {POINT} or more {np.sum(rb < ra - POINT)}, "
          f"worse {np.sum(rb > ra + POINT)}")
    by_cell: dict[str, tuple[list, list]] = {}
    for name, ra_, rb_, *_ in table:
        pair = by_cell.setdefault(name.rsplit("-s", 1)[0], ([], []))
        pair[0].append(ra_)
        pair[1].append(rb_)
    n = sum(len(v[0]) > 1 for v in by_cell.values())
    if n:
        print(f"cells with more than one seed: {n}; mean sd of the improvement (points) "
              f"A {spread({k: v[0] for k, v in by_cell.items()}):.1f} "
              f"B {spread({k: v[1] for k, v in by_cell.items()}):.1f}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        raise SystemExit(__doc__.split("\n\n")[1])
    main(sys.argv[1], sys.argv[2])
