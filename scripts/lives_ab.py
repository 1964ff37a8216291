"""Two ``crl2rt experiment`` runs life by life: each CRL2RT life's last-quarter cost over its
controller alone's (same seed and reference) in A and in B, with the guard's trips, the
composer's aborts and B's held share; then the lives within 1.02 in each, how many B made
better or worse by half a point or more, and the mean standard deviation over seeds of the
cells with more than one.

Usage: python scripts/lives_ab.py A B

A and B are ``--out`` folders (their cells/*/summary.json, current while a run is under way
and after one was stopped; results.json where there is no cells/) or results.json files,
each with its controller-alone lives (a classical life is the same in every run of its seed
on one kind of CPU, so a run may copy them in). A life is compared
where both have it. The ratios, the bound and the spread are ``experiment.tables.lives_table``'s,
over the lives the two runs share.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from crl2rt.experiment.tables import NEVER_WORSE, lives_table

POINT = 0.005  # half a point of the ratio: "better" or "worse"


def cells(spec: str) -> dict[str, dict]:
    path = Path(spec)
    if path.is_dir() and (path / "cells").is_dir():
        return {s["cell"]: s for s in (json.loads(f.read_text())
                                       for f in path.glob("cells/*/summary.json"))}
    results = path if path.is_file() else path / "results.json"
    return {c["cell"]: c for c in json.loads(results.read_text())["cells"]}


def shared_lives(a: dict[str, dict], b: dict[str, dict]) -> tuple[list[dict], list[dict]]:
    """``lives_table``'s records of each run over the CRL2RT lives both have."""
    both = {n for n in a.keys() & b.keys() if b[n]["mode"] == "crl2rt"}
    keep = both | {n.replace("crl2rt", "classical") for n in both}
    return tuple(lives_table([run[n] for n in keep if n in run])[1] for run in (a, b))


def by_life(records: list[dict]) -> dict[str, dict]:
    return {f"{r['condition']}-{r['controller']}-crl2rt-s{life['seed']}": life
            for r in records for life in r["lives"]}


def mean_sd(records: list[dict]) -> float:
    return float(np.mean([r["sd"] for r in records if r["sd"] is not None]))


def main(a_spec: str, b_spec: str) -> None:
    a, b = cells(a_spec), cells(b_spec)
    rec_a, rec_b = shared_lives(a, b)
    lives_a, lives_b = by_life(rec_a), by_life(rec_b)
    print(f"{'life':30s} {'A':>6s} {'B':>6s} {'d':>7s}  trips A/B  aborts A/B  heldB")
    for name in sorted(lives_b):
        la, lb = lives_a[name], lives_b[name]
        aa, ab = (run[name].get("composer_branches", {}).get("abort", 0) for run in (a, b))
        print(f"{name:30s} {la['ratio']:6.3f} {lb['ratio']:6.3f} {lb['ratio'] - la['ratio']:+7.3f}"
              f"  {la['trips']:4d}/{lb['trips']:<4d}  {aa:4d}/{ab:<4d}  {100 * lb['held']:4.0f}%")
    if not lives_b:
        return
    ra = np.array([lives_a[n]["ratio"] for n in sorted(lives_b)])
    rb = np.array([lives_b[n]["ratio"] for n in sorted(lives_b)])
    print(f"n {len(rb)}: within {NEVER_WORSE} A {np.sum(ra <= NEVER_WORSE)} "
          f"B {np.sum(rb <= NEVER_WORSE)}; largest A {ra.max():.3f} B {rb.max():.3f}; mean ratio "
          f"A {ra.mean():.3f} B {rb.mean():.3f}; B better by {POINT} or more "
          f"{np.sum(rb < ra - POINT)}, worse {np.sum(rb > ra + POINT)}")
    n = sum(r["sd"] is not None for r in rec_b)
    if n:
        print(f"cells with more than one seed: {n}; mean sd of the improvement (points) "
              f"A {mean_sd(rec_a):.1f} B {mean_sd(rec_b):.1f}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        raise SystemExit(__doc__.split("\n\n")[1])
    main(sys.argv[1], sys.argv[2])
