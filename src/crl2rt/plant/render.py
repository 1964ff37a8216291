"""The env's ``rgb_array`` frames: each wing's flapping angle against its CPG reference.

Four panels (fore-left, fore-right, hind-left, hind-right), the last ``window`` steps of φ_i
(solid) and φ_exp,i (dashed) in degrees, the ±90° damage limit in grey. One matplotlib figure
on an Agg canvas, made on the first frame; later frames redraw only the lines and the time over
the saved background (blitting). matplotlib is imported only when a frame is drawn.
"""

from __future__ import annotations

import numpy as np

WINGS = ("fore-left", "fore-right", "hind-left", "hind-right")


class WingTraces:
    """The recent angles and references, and the frame drawn from them."""

    def __init__(self, dt: float, damage_deg: float, window: int = 200) -> None:
        self.dt, self.damage_deg, self.window = dt, damage_deg, window
        self._phi = np.full((window, 4), np.nan)
        self._ref = np.full((window, 4), np.nan)
        self._n = 0
        self._figure = None

    def reset(self) -> None:
        """Forget the recorded steps."""
        self._phi.fill(np.nan)
        self._ref.fill(np.nan)
        self._n = 0

    def record(self, reference: np.ndarray, phi: np.ndarray) -> None:
        """Keep this step's references and angles (rad), the oldest step dropped."""
        i = self._n % self.window
        self._ref[i] = reference
        self._phi[i] = phi
        self._n += 1

    def frame(self) -> np.ndarray:
        """An RGB uint8 image (height, width, 3) of the recorded window."""
        if self._figure is None:
            self._make_figure()
        order = (np.arange(self.window) + self._n) % self.window  # oldest first
        t_ms = (np.arange(self.window) - self.window + 1) * self.dt * 1e3
        self._canvas.restore_region(self._background)
        for i, (ax, (phi, ref)) in enumerate(zip(self._axes, self._lines, strict=True)):
            phi.set_data(t_ms, np.degrees(self._phi[order, i]))
            ref.set_data(t_ms, np.degrees(self._ref[order, i]))
            ax.draw_artist(ref)
            ax.draw_artist(phi)
        self._title.set_text(f"t = {max(self._n - 1, 0) * self.dt:.4f} s")  # reset is step 0
        self._figure.draw_artist(self._title)
        return np.asarray(self._canvas.buffer_rgba())[..., :3].copy()

    def _make_figure(self) -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self._figure = Figure(figsize=(6.4, 4.0), dpi=80)
        self._canvas = FigureCanvasAgg(self._figure)
        self._axes = axes = self._figure.subplots(2, 2, sharex=True, sharey=True).ravel()
        span = (-(self.window - 1) * self.dt * 1e3, 0.0)
        self._lines = []
        for ax, name in zip(axes, WINGS, strict=True):
            for limit in (-self.damage_deg, self.damage_deg):
                ax.axhline(limit, color="0.7", lw=0.8)
            phi, = ax.plot([], [], color="tab:blue", lw=1.2, label="φ", animated=True)
            ref, = ax.plot([], [], color="tab:orange", lw=1.0, ls="--", label="φ_exp", animated=True)
            self._lines.append((phi, ref))
            ax.set_xlim(*span)
            ax.set_ylim(-1.1 * self.damage_deg, 1.1 * self.damage_deg)
            ax.set_title(name, fontsize=9)
            ax.tick_params(labelsize=7)
        self._figure.legend(*axes[0].get_legend_handles_labels(), loc="upper right", ncol=2, fontsize=7)
        for ax in axes[2:]:
            ax.set_xlabel("ms before now", fontsize=8)
        for ax in axes[::2]:
            ax.set_ylabel("flap angle (°)", fontsize=8)
        self._title = self._figure.suptitle("t = 0.000 s", x=0.02, ha="left", fontsize=9, animated=True)
        self._figure.tight_layout(rect=(0, 0, 1, 0.95))
        self._canvas.draw()  # everything but the animated artists
        self._background = self._canvas.copy_from_bbox(self._figure.bbox)
