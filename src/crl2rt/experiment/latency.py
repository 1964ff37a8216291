"""Table 7 analog: the edge's per-stage time and the slowest control frequency, in process
(``crl2rt bench edge``) and over the loopback demo (three processes, lockstep), beside the
paper's CRL2RT column. The paper's stages map onto ours by what they do (docs/results.md)."""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

# (our stage, the paper's row, the paper's CRL2RT-column seconds or None where it gives none)
ROWS = (
    ("sensor_unpack", "Sensor data unpacking", 9.06e-6),
    ("cpg", "Shared section: CPG command", 1.04e-4),
    ("state", "Shared section: state generation", 4.54e-5),
    ("cost", "Shared section: reward generation", 7.25e-6),
    ("classical", "Classical control", 1.69e-5),
    ("actor", "Network inference (direct matrix)", 4.78e-5),
    ("weight_install", "Reception, analysis and loading of weights", 1.58e-7),
    ("transition_pack", "Memory buffer: data packing", 5.47e-5),
    ("send", "Transmission of action (+ buffer send)", 4.78e-5),
    ("total", "Slowest execution time (our p99.9 total)", 3.95e-4),
)
PAPER_SLOWEST_HZ = 2534.21


def measure(steps: int = 20_000, condition: str = "load1-60hz", progress=None) -> dict[str, Any]:
    from crl2rt.bench import edge as bench_edge
    from crl2rt.ops.demo import run_demo

    in_process = bench_edge.run(steps, condition)["stages"]
    with tempfile.TemporaryDirectory() as tmp:
        wire = run_demo(steps, Path(tmp) / "demo", condition, progress=progress)["latency_us"]
    return {"steps": steps, "condition": condition, "in_process": in_process, "loopback": wire}


def _cell(s: dict | None) -> str:
    return f"{s['median_us']:.1f} / {s['p999_us']:.1f} µs" if s and s["count"] else "—"


def table7(m: dict[str, Any]) -> str:
    lines = ["| stage | paper (CRL2RT column) | ours in process, median / p99.9 | "
             "ours over loopback, median / p99.9 |", "|---|---|---|---|"]
    for ours, paper_name, paper_s in ROWS:
        a, b = m["in_process"].get(ours), m["loopback"].get(ours)
        if not a and not b:
            continue
        paper = f"{paper_s * 1e6:.1f} µs" if paper_s is not None else "—"
        lines.append(f"| {ours} ({paper_name}) | {paper} | {_cell(a)} | {_cell(b)} |")
    hz_in, hz_wire = (1e6 / m[k]["total"]["p999_us"] for k in ("in_process", "loopback"))
    lines.append(f"| slowest control frequency (1 / p99.9 total) | {PAPER_SLOWEST_HZ:,.0f} Hz | "
                 f"{hz_in:,.0f} Hz | {hz_wire:,.0f} Hz |")
    return "\n".join(lines) + "\n"
