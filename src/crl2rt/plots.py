"""Figures, written to PNG files with matplotlib's object API (no pyplot, no display)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure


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
