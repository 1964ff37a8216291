"""Figures, written to PNG files with matplotlib's object API (no pyplot, no display)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from crl2rt.protocol import rows as tr


def plot_baselines(results, path: str | Path) -> Path:
    """Grouped bars: our last-quarter cost beside the paper's, per condition and controller."""
    conditions = list(dict.fromkeys(r.condition for r in results))
    controllers = list(dict.fromkeys(r.controller for r in results))
    cell = {(r.condition, r.controller): r for r in results}
    fig = Figure(figsize=(4.2 * len(controllers), 3.8))
    axes = fig.subplots(1, len(controllers), sharey=True, squeeze=False)
    x = np.arange(len(conditions))
    for ax, ctrl in zip(axes[0], controllers, strict=True):
        ours = [cell[c, ctrl].cost for c in conditions]
        paper = [cell[c, ctrl].paper_cost for c in conditions]
        ax.bar(x - 0.2, ours, 0.4, label="crl2rt plant")
        ax.bar(x + 0.2, paper, 0.4, label="paper, Table 11")
        ax.set_xticks(x, conditions, rotation=45, ha="right")
        ax.set_yscale("log")
        ax.set_title(ctrl.upper())
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel("mean cost, last quarter")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="upper right", ncol=2, fontsize=8)
    fig.suptitle("Classical controllers alone", x=0.02, ha="left")
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    return path


def plot_cost_over_time(cost, source, version, path: str | Path, title: str = "",
                        baseline=None) -> Path:
    """Rolling mean of the per-step cost, separately for classical and actor steps.

    ``baseline``: per-step costs of the classical controller alone on the same seed and
    reference, drawn grey as "classical alone". Light vertical lines mark weight installs (at
    most 50 of them drawn); the title says what was drawn.
    """
    fig = cost_figure(cost, source, version, title, baseline)
    fig.savefig(path, dpi=110)
    return Path(path)


def cost_figure(cost, source, version, title: str = "", baseline=None) -> Figure:
    """The figure of :func:`plot_cost_over_time`, unsaved."""
    fig = Figure(figsize=(9, 4.5))
    ax = fig.subplots()
    window = max(1, min(2000, len(cost) // 20))
    k = np.arange(len(cost))
    drawn = []
    if baseline is not None and len(baseline) >= window:
        ax.plot(np.arange(window - 1, len(baseline)), _rolling(baseline, window), color="0.5",
                label=f"classical alone (rolling mean of {window})")
        drawn.append("classical alone")
    for i, name, color in ((tr.SOURCE_CLASSICAL, "classical", "tab:blue"),
                           (tr.SOURCE_ACTOR, "actor", "tab:orange"),
                           (tr.SOURCE_ALONE, "controller alone", "tab:green"),
                           (tr.SOURCE_HELD, "held after a trip", "tab:red")):
        sel = source == i
        if sel.sum() >= window:
            ax.plot(k[sel][window - 1 :], _rolling(cost[sel], window), color=color,
                    label=f"{name} steps (rolling mean of {window})")
            drawn.append(f"{name} steps")
    installs = np.flatnonzero(np.diff(version) != 0) + 1
    every = max(1, len(installs) // 50)
    for x in installs[::every]:
        ax.axvline(x, color="0.85", lw=0.5, zorder=0)
    ax.set_xlabel("control step")
    ax.set_ylabel("tracking cost (Eq. 17)")
    ax.set_title(title or _cost_title(drawn, len(installs), every), fontsize=10)
    if drawn:
        ax.legend()
    fig.tight_layout()
    return fig


def _rolling(values, window: int) -> np.ndarray:
    return np.convolve(values, np.ones(window) / window, "valid")


def _cost_title(drawn: list[str], installs: int, every: int) -> str:
    what = ", ".join(drawn) if drawn else "too few steps for a rolling mean"
    lines = "no weights installed"
    if installs:
        lines = f"light grey lines: {installs} weight installs" + (f", every {every}th drawn"
                                                                   if every > 1 else "")
    return f"Cost over time: {what}; {lines}"


def plot_latency(edges_us, counts, stats: dict, path: str | Path) -> Path:
    """The edge step's latency as a CCDF on log-log axes: the fraction of steps slower than x,
    from the histogram's bins, so that the tail out to the slowest step stays visible; the
    median, p99, p99.9 and max of ``stats`` (``median_us`` ...) marked."""
    fig = latency_figure(edges_us, counts, stats)
    fig.savefig(path, dpi=110)
    return Path(path)


def latency_figure(edges_us, counts, stats: dict) -> Figure:
    """The figure of :func:`plot_latency`, unsaved."""
    edges, counts = np.asarray(edges_us, dtype=float), np.asarray(counts, dtype=float)
    fig = Figure(figsize=(7, 4))
    ax = fig.subplots()
    keep = np.flatnonzero(counts > 0)
    if keep.size:
        lo, hi = keep[0], keep[-1]
        slower = counts[lo : hi + 1][::-1].cumsum()[::-1] / counts.sum()  # P(step >= left edge)
        ax.step(edges[lo : hi + 2], np.append(slower, slower[-1]), where="post", color="tab:blue")
        ax.set_ylim(0.5 / counts.sum(), 1.5)
    for key, label, style in (("median_us", "median", ":"), ("p99_us", "p99", "--"),
                              ("p999_us", "p99.9", "-."), ("max_us", "max", "-")):
        if stats.get(key):
            ax.axvline(stats[key], color="0.4", ls=style, lw=0.8, label=f"{label} {stats[key]:,.1f} µs")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("edge step, SENSOR in to ACTION out (µs)")
    ax.set_ylabel("fraction of steps at least this slow")
    ax.set_title(f"Edge step latency, {int(counts.sum()):,} steps (CCDF, log-log)", fontsize=10)
    ax.grid(which="both", alpha=0.2)
    ax.legend(fontsize=8, loc="lower left")
    fig.tight_layout()
    return fig


def plot_demo(run_dir: str | Path, baseline=None) -> Path:
    """cost.png (per-step cost over time, rolling mean, by controller; ``baseline``: the classical
    controller alone, per step) and latency.png (the edge step's CCDF), from the run directory."""
    run_dir = Path(run_dir)
    log = np.load(run_dir / "edge_steps.npz")
    plot_cost_over_time(log["cost"], log["source"], log["version"], run_dir / "cost.png",
                        baseline=baseline)
    edge = json.loads((run_dir / "edge.json").read_text())
    hist = edge["total_histogram"]
    plot_latency(hist["edges_us"], hist["counts"], edge["edge"]["latency"]["total"],
                 run_dir / "latency.png")
    return run_dir


def plot_soak(rows: list[dict], path: str | Path, title: str = "") -> Path:
    """Per soak interval: the edge's slowest step, missed deadlines, each role's memory."""
    t = np.array([r["t_s"] for r in rows]) / 60
    fig = Figure(figsize=(10, 7.5))
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    ax1.plot(t, [r["edge_max_us"] for r in rows], marker=".", lw=1)
    ax1.set_ylabel("edge slowest step (µs)")
    ax2.bar(t, [r["missed"] for r in rows], width=(t[1] - t[0]) * 0.8 if len(t) > 1 else 0.1)
    ax2.set_ylabel("missed deadlines")
    for role in ("plant", "edge", "cloud"):
        ax3.plot(t, [(r[f"rss_kb_{role}"] or np.nan) / 1024 for r in rows], label=role)
    ax3.set_ylabel("resident memory (MiB)")
    ax3.set_xlabel("minutes")
    ax3.legend(fontsize=8)
    for ax in (ax1, ax2, ax3):
        ax.grid(alpha=0.3)
    fig.suptitle(title or "soak")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return Path(path)
