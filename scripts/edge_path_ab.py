"""The edge's per-reading path of two source trees, alternated in fresh processes.

Usage: python scripts/edge_path_ab.py OLD_SRC NEW_SRC [--controller pid] [--steps 8000] [--reps 4]

Each run is one fresh interpreter with ``PYTHONPATH`` set to the tree's ``src``: the path of
``crl2rt.bench.edge._path`` (load1-60hz, guard margins out of reach, no audits, as ``crl2rt
bench edge`` sets them) after a 200-reading warm-up, then the NumPy actor's inference timed
right after it in the same process, so that each run can be placed at the machine's speed
of the moment. An old tree need only have ``_path`` and ``_infer_us``. Prints one line per
run (path median and p99.9, inference median, stage medians, µs) and the medians per tree.
(docs/edge.md, "Stage timing in one call", was made with this.)
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

RUN = r'''
import json, numpy as np
from crl2rt.bench import edge as be
from crl2rt.config import load_config
from crl2rt.control.actor import NumpyActor, decode_blob, encode_blob, xavier_weights
cfg = load_config(condition="load1-60hz").replace(**{"edge.controller": CONTROLLER,
    "edge.shield_deg": 0.0, "edge.guard_margin": 100.0, "edge.guard_regress_margin": 100.0,
    "edge.guard_audit_every_steps": 0})
shape = cfg.network.actor_shape(cfg.task.state_dim)
blob = encode_blob(*xavier_weights(shape, cfg.seed))
be._path(cfg, blob, 200)
s = be._path(cfg, blob, STEPS).node.telemetry.summary()
states = np.random.default_rng(0).uniform(-1, 1, (5000, cfg.task.state_dim))
infer = float(np.median(be._infer_us(NumpyActor(shape), decode_blob(blob, shape), states)))
print(json.dumps({"path": s["total"]["median_us"], "p999": s["total"]["p999_us"], "infer": infer,
                  "stages": {k: round(v["median_us"], 1) for k, v in s.items() if v["count"]}}))
'''


def one(src: str, controller: str, steps: int) -> dict:
    code = RUN.replace("CONTROLLER", repr(controller)).replace("STEPS", str(steps))
    env = {**os.environ, "PYTHONPATH": src}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("old_src")
    p.add_argument("new_src")
    p.add_argument("--controller", default="pid", choices=("pid", "apid", "mrac"))
    p.add_argument("--steps", type=int, default=8000)
    p.add_argument("--reps", type=int, default=4)
    args = p.parse_args()
    trees = {"old": args.old_src, "new": args.new_src}
    runs: dict[str, list[dict]] = {name: [] for name in trees}
    for _ in range(args.reps):
        for name, src in trees.items():
            r = one(src, args.controller, args.steps)
            runs[name].append(r)
            print(f"{name}: path {r['path']:.1f} p99.9 {r['p999']:.1f} inference {r['infer']:.1f}"
                  f" | {r['stages']}", flush=True)
    for name, rs in runs.items():
        print(f"{name}: path median of runs {statistics.median(r['path'] for r in rs):.1f} µs, "
              f"inference {statistics.median(r['infer'] for r in rs):.1f} µs")
    return 0


if __name__ == "__main__":
    sys.exit(main())
