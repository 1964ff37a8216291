"""Which of the shipped stack's paper lives the held-majority rule could change at all.

Usage (from the repository root): python docs/data/held-majority-2026-12-25/engage_bound.py

The rule makes the actor wait only while more than half of the life's rows so far come from the
guard's holds after a trip (source 4). Until it first engages, a life runs exactly as on the
shipped stack. So a shipped life whose share of held rows never exceeds 1/2 is unchanged.
results.json records no per-row sources, so this script bounds the share from above, at every
500 steps:

- each trip's hold lasts at most 1 000 x 4^(n-1) steps (n trips so far: the longest streak);
- it lasts at most until the next trip (a trip comes only from acting);
- it lasts at most until the step looked at;
- the total is at most the life's final held share (audits and probes included).

A life whose bound stays at or below 1/2 is "never": it cannot change.
"""

import json
from pathlib import Path

N = 450_000
HOLD, GROWTH, MAX_STREAK = 1000, 4, 16  # edge.guard_hold_steps; guard.py's backoff

cells = json.loads(Path("docs/data/paper-s012-amd-2026-12-18/results.json").read_text())["cells"]
for cell in cells:
    if cell["mode"] != "crl2rt":
        continue
    guard = cell["guard"]
    trips = [step for step, _tier in guard["trip_steps"]]
    if len(trips) < guard["trips"]:
        print(f"{cell['cell']:28s} more trips than recorded: no bound")
        continue
    held_total = guard["held_fraction"] * N
    worst = 0.0
    for t in range(1000, N + 1, 500):
        held = 0
        for n, start in enumerate(s for s in trips if s < t):
            gap = trips[n + 1] - start if n + 1 < len(trips) else N
            held += min(HOLD * GROWTH ** min(n, MAX_STREAK - 1), gap, t - start)
        worst = max(worst, min(held, held_total) / t)
    verdict = "can engage" if worst > 0.5 else "never"
    print(f"{cell['cell']:28s} held {guard['held_fraction']:.2f} trips {guard['trips']:2d}  "
          f"share <= {worst:.2f}  {verdict}")
