"""The interpreted work on the edge's per-reading path: bytecodes per reading, by function.

Usage: python scripts/edge_path_census.py [--readings 400] [--top 30] [--controller pid]

It counts the same on any day, where timings do not: this VM's speed changes by up to 2x
within minutes. The path is that of ``crl2rt.bench.edge._path``: load1-60hz, the guard's
margins out of reach and no audits (``bench.edge.path_config``). After a 300-reading
warm-up, ``sys.settrace`` counts the bytecodes that each Python function executes inside the
edge core's ``receive_datagram`` for each SENSOR datagram. Compiled code (numba kernels, NumPy,
struct, zlib) counts only as the bytecodes of the call into it. The script prints the total per
reading and the functions that execute the most. (docs/edge.md, "The batch's rows and the step
log", was made with this.)
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter

from crl2rt.bench import edge as be
from crl2rt.control.actor import encode_blob, xavier_weights
from crl2rt.drivers.inprocess import PLANT
from crl2rt.roles.edge import EdgeCore

WARM_UP = 300


def census(controller: str, readings: int) -> tuple[Counter, int]:
    """Bytecodes by function over ``readings`` readings, and the readings counted."""
    cfg = be.path_config("load1-60hz", controller)
    blob = encode_blob(*xavier_weights(cfg.network.actor_shape(cfg.task.state_dim), cfg.seed))
    counts: Counter = Counter()
    seen = [0]

    def tracer(frame, event, _arg):
        if event == "call":
            frame.f_trace_opcodes = True
        elif event == "opcode":
            code = frame.f_code
            counts[f"{code.co_filename.rsplit('/src/', 1)[-1]}:{code.co_name}"] += 1
        return tracer

    receive = EdgeCore.receive_datagram

    def traced(self, data, address, now):
        seen[0] += address == PLANT
        if address != PLANT or not WARM_UP < seen[0] <= WARM_UP + readings:
            return receive(self, data, address, now)
        sys.settrace(tracer)
        try:
            return receive(self, data, address, now)
        finally:
            sys.settrace(None)

    EdgeCore.receive_datagram = traced
    try:
        be._path(cfg, blob, WARM_UP + readings)
    finally:
        EdgeCore.receive_datagram = receive
    return counts, min(readings, max(0, seen[0] - WARM_UP))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--readings", type=int, default=400)
    ap.add_argument("--top", type=int, default=30)
    ap.add_argument("--controller", default="pid", choices=("pid", "apid", "mrac"))
    args = ap.parse_args()
    if args.readings < 1:
        ap.error(f"--readings {args.readings}: valid is 1 or more")
    counts, n = census(args.controller, args.readings)
    print(f"{sum(counts.values()) / n:.0f} bytecodes a reading over {n} readings "
          f"({args.controller}, load1-60hz)")
    for name, count in counts.most_common(args.top):
        print(f"{count / n:8.1f}  {name}")


if __name__ == "__main__":
    main()
