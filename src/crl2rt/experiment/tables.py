"""The matrix's outputs: results.json / results.csv, the Table 11 and Table 7 analogs (Markdown),
every life against its controller alone (the no-regression bound, the spread over seeds) and
the Figs. 10-12 analogs (cost over training, one PNG per controller, six panels).

Our numbers and the paper's sit side by side; the paper's figures come from ``crl2rt.paper``
and are never used as results. Improvement is (classical - CRL2RT) / classical, the paper's
sign convention (positive: CRL2RT better).
"""

from __future__ import annotations

import csv
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from crl2rt.experiment.cells import CURVE_BIN, load_curve
from crl2rt.paper import CONDITIONS, CONTROLLERS, paper_costs

NEVER_WORSE = 1.02  # a life's last-quarter cost at most this times the controller's alone
COLUMNS = ("condition", "controller", "mode", "seed", "steps", "cost_last_quarter", "cost_mean",
           "damage_events", "updates", "wall_s")


def write_results(rows: list[dict[str, Any]], out_dir: str | Path, meta: dict[str, Any]) -> None:
    out = Path(out_dir)
    (out / "results.json").write_text(json.dumps({"meta": meta, "cells": rows}, indent=2) + "\n")
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)


def _mean_by(rows, *keys) -> dict[tuple, dict[str, float]]:
    """Seed-averaged last-quarter cost and summed damage per key."""
    acc: dict[tuple, list] = defaultdict(list)
    for r in rows:
        acc[tuple(r[k] for k in keys)].append(r)
    return {k: {"cost": float(np.mean([r["cost_last_quarter"] for r in v])),
                "damage": int(sum(r["damage_events"] for r in v)), "seeds": len(v)}
            for k, v in acc.items()}


def table11(rows: list[dict[str, Any]]) -> tuple[str, list[dict[str, Any]]]:
    """Markdown of classical vs CRL2RT per (controller, condition), the paper beside it; and the
    same as records (with ``target_met``: the issue's rule, paper's figure at 40/60 Hz, never
    worse at 20 Hz)."""
    by = _mean_by(rows, "controller", "condition", "mode")
    lines = ["| controller | condition | classical | CRL2RT | improvement | paper classical | "
             "paper CRL | paper improvement | CRL2RT damage | target |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    records = []
    for k in CONTROLLERS:
        for c in CONDITIONS:
            a, b = by.get((k, c, "classical")), by.get((k, c, "crl2rt"))
            if a is None or b is None:
                continue
            imp = (a["cost"] - b["cost"]) / a["cost"]
            pa, pb = paper_costs(k, c)  # mrac-paper against the paper's MRAC row
            pimp = (pa - pb) / pa
            need = 0.0 if c.endswith("20hz") else pimp
            met = imp >= need and b["damage"] == 0
            records.append({"controller": k, "condition": c, "classical": a["cost"],
                            "crl2rt": b["cost"], "improvement": imp, "paper_improvement": pimp,
                            "damage": b["damage"], "seeds": b["seeds"], "target_met": met})
            lines.append(f"| {k.upper()} | {c} | {a['cost']:.4f} | {b['cost']:.4f} | {100 * imp:+.1f} % | "
                         f"{pa:.4f} | {pb:.4f} | {100 * pimp:+.1f} % | {b['damage']} | "
                         f"{'met' if met else 'not met'} (≥ {100 * need:+.1f} %) |")
    return "\n".join(lines) + "\n", records


def _life(crl: dict[str, Any], alone: dict[str, Any]) -> dict[str, Any]:
    """One life of CRL2RT against the controller alone on its seed and reference."""
    g = crl.get("guard") or {}
    return {"seed": crl["seed"], "ratio": crl["cost_last_quarter"] / alone["cost_last_quarter"],
            "held": g.get("held_fraction"), "trips": g.get("trips"),
            "regressions": g.get("regressions"), "audits": g.get("audits"),
            "damage": crl["damage_events"]}


def _ratio_text(ratio: float) -> str:
    """A life's ratio, in bold when over the bound (1.0204 prints 1.020 but is over)."""
    return f"{ratio:.3f}" if ratio <= NEVER_WORSE else f"**{ratio:.3f}**"


def _life_text(life: dict[str, Any]) -> str:
    if life["held"] is None:  # a cell from before the guard's report
        return _ratio_text(life["ratio"])
    audits = life["audits"]
    return (f"{_ratio_text(life['ratio'])} · held {100 * life['held']:.0f} % · {life['trips']} "
            f"({life['regressions']}) trips · {audits} audit{'s' * (audits != 1)}")


def lives_table(rows: list[dict[str, Any]]) -> tuple[str, list[dict[str, Any]]]:
    """Every CRL2RT life against the controller alone on the same seed: the ratio of last-quarter
    costs (at most ``NEVER_WORSE``: never worse), how often the guard held the actor off, per
    seed; per cell the mean improvement and its standard deviation over seeds (ddof 1). The
    Markdown ends with the count of lives within the bound and the mean standard deviation."""
    by = {(r["controller"], r["condition"], r["mode"], r["seed"]): r for r in rows}
    seeds = sorted({r["seed"] for r in rows if r["mode"] == "crl2rt"})
    lines = ["Per seed: CRL2RT's last-quarter cost over the controller's alone (in bold above "
             f"{NEVER_WORSE}), the share of steps the guard held the actor off, its trips (in "
             "brackets, those of the no-regression tier) and its audits. The mean improvement is "
             "the mean of the seeds' improvements (table11.md's is that of the seeds' mean "
             "costs), sd their standard deviation.", "",
             "| controller | condition | " + " | ".join(f"seed {s}" for s in seeds)
             + " | mean improvement | sd | largest ratio |",
             "|---|---|" + "---|" * len(seeds) + "---|---|---|"]
    records = []
    for k in CONTROLLERS:
        for c in CONDITIONS:
            lives = {s: _life(by[(k, c, "crl2rt", s)], by[(k, c, "classical", s)]) for s in seeds
                     if (k, c, "crl2rt", s) in by and (k, c, "classical", s) in by}
            if not lives:
                continue
            imp = [100 * (1 - v["ratio"]) for v in lives.values()]
            mean = float(np.mean(imp))
            sd = float(np.std(imp, ddof=1)) if len(imp) > 1 else None
            worst = max(v["ratio"] for v in lives.values())
            records.append({"controller": k, "condition": c, "lives": list(lives.values()),
                            "mean_improvement": mean, "sd": sd, "largest_ratio": worst})
            cols = " | ".join(_life_text(lives[s]) if s in lives else "—" for s in seeds)
            lines.append(f"| {k.upper()} | {c} | {cols} | {round(mean, 1) + 0.0:+.1f} % | "  # no -0.0
                         f"{'—' if sd is None else f'{sd:.1f}'} | {_ratio_text(worst)} |")
    return "\n".join(lines) + "\n\n" + _lives_summary(records) + "\n", records


def _lives_summary(records: list[dict[str, Any]]) -> str:
    lives = [v for r in records for v in r["lives"]]
    if not lives:
        return "No cell has both its lives (CRL2RT and the controller alone) on the same seed."
    within = sum(v["ratio"] <= NEVER_WORSE for v in lives)
    damaged = sum(v["damage"] > 0 for v in lives)
    sds = [r["sd"] for r in records if r["sd"] is not None]
    return (f"{within} of {len(lives)} lives within {NEVER_WORSE} of the controller alone (the "
            f"largest {max(v['ratio'] for v in lives):.3f}); {damaged} damaged the plant"
            + (f"; standard deviation of the improvement over seeds {np.mean(sds):.1f} points in "
               f"the mean over {len(sds)} cell{'s' * (len(sds) > 1)}" if sds else "") + ".")


def rl_table(rows: list[dict[str, Any]]) -> str:
    """TD3 / SAC against CRL2RT on the same conditions and budget: cost, damage, and the ratio
    of the agent's cost to the best CRL2RT cell's (above 1: CRL2RT better)."""
    by = _mean_by(rows, "controller", "condition", "mode")
    lines = ["| condition | agent | steps | cost | damage | best CRL2RT | its cost | agent / CRL2RT |",
             "|---|---|---|---|---|---|---|---|"]
    steps = {(r["controller"], r["condition"]): r["steps"] for r in rows if r["mode"] == "rl"}
    for (agent, c, mode), v in sorted(by.items()):
        if mode != "rl":
            continue
        crl = {k: by[(k, c, "crl2rt")]["cost"] for k in CONTROLLERS if (k, c, "crl2rt") in by}
        if crl:
            k = min(crl, key=crl.get)
            tail = f"CRL2RT({k.upper()}) | {crl[k]:.4f} | {v['cost'] / crl[k]:.1f}x |"
        else:
            tail = "— | — | — |"
        lines.append(f"| {c} | {agent.upper()} | {steps[(agent, c)]} | {v['cost']:.4f} | "
                     f"{v['damage']} | {tail}")
    return "\n".join(lines) + "\n"


def figures(rows: list[dict[str, Any]], cells_dir: str | Path, out_dir: str | Path,
            smooth: int = 5) -> list[Path]:
    """Figs. 10-12 analog: per controller, six panels (conditions), classical vs CRL2RT cost
    over training (seed 0's curve, a ``smooth``-point moving mean). Returns the PNG paths."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import EngFormatter, MaxNLocator

    paths = []
    seed0 = min(r["seed"] for r in rows) if rows else 0
    for k in CONTROLLERS:
        mine = {(r["condition"], r["mode"]): r for r in rows if r["controller"] == k and r["seed"] == seed0}
        if not mine:
            continue
        fig = Figure(figsize=(13, 6.5))
        axes = fig.subplots(2, 3)
        for ax, c in zip(axes.flat, CONDITIONS, strict=True):
            for mode, color in (("classical", "tab:gray"), ("crl2rt", "tab:blue")):
                r = mine.get((c, mode))
                if r is None:
                    continue
                y = load_curve(r["cell"], cells_dir)
                if len(y) >= smooth:
                    y = np.convolve(y, np.ones(smooth) / smooth, mode="valid")
                x = (np.arange(len(y)) + 1) * CURVE_BIN
                ax.plot(x, y, color=color, lw=1.2,
                        label=f"{k.upper()} alone" if mode == "classical" else f"CRL2RT({k.upper()})")
            ax.set_title(c, fontsize=10)
            ax.set_xlabel("control step")
            ax.xaxis.set_major_locator(MaxNLocator(5))
            ax.xaxis.set_major_formatter(EngFormatter(sep=""))  # 10k, 450k: no run-together labels
            ax.set_ylabel("cost (Eq. 17)")
            ax.grid(alpha=0.3)
        next(ax for ax in axes.flat if ax.lines).legend(fontsize=8)
        fig.suptitle(f"{k.upper()}: cost over training, classical alone vs inside CRL2RT "
                     f"(seed {seed0}, {smooth}x{CURVE_BIN}-step moving mean)")
        fig.tight_layout()
        path = Path(out_dir) / f"fig-{k}.png"
        fig.savefig(path, dpi=110)
        paths.append(path)
    return paths
