"""The rule-based policy composer (Alg. 2, Eqs. 56-75): pure logic on flat weight vectors.

The single life is cut into gradient-descent segments (GDS) of L = ``segment_steps`` control
steps, grouped into dynamic descent phases (DDP) of up to N + 1 segments (N = ``max_segments``;
see reset). At the end of each segment the composer sees the segment's per-step costs and the
actor weights after the segment's gradient updates (theta_end = theta_j + sum of the segment's
updates) and decides the weights the next segment starts from.

Our reading (docs/learning.md), cost minimised throughout:

- Q_k = c_k / (1 - gamma) per step (Eq. 33's Q-bar ~ r-bar / (1 - gamma) applied per step);
  Q-bar_j is their mean; a_j the slope of a least-squares line through Q_k over the segment
  (more negative = faster descent) and c_j the residual spread (Eq. 75).
- **improved**: Q-bar_j lower than the best so far (Q-bar_{g,0}): keep all updates; these
  weights become the best and a new phase starts (lines 1-3). With ``best_weights: mean``
  (ours, the default) the best becomes the row-weighted mean of the weights the segment ran
  instead, since the weights move during a segment and its Q-bar measured all of them (so does
  "first"); ``end`` is the paper's rule.
- **reset**: back to the best weights, new phase (5-7), at the end of the (N + 1)-th segment in
  a row without improvement since the phase began (the N before it took the branches below).
- otherwise, compared with the previous segment (lines 10-21; the branch labels decide,
  since the paper's inequalities are written for a maximised quantity):
  faster descent and no larger spread -> **accept** all updates;
  faster descent but larger spread -> **partial**: theta_j + beta * updates + noise(0.064);
  no faster descent, no larger spread -> **slow**: drop the updates, theta_j + noise(0.04);
  no faster descent and larger spread -> **explore** around the best: best + noise(0.2).
- noise(sigma, theta): zero-mean Gaussian, standard deviation sigma * |theta| elementwise,
  sigma the branch's scale times ``noise_scale`` (1 = the paper's scales).
- **abort** (ours, not the paper's; ``abort_margin`` 0 turns it off): part-way through a
  segment, if the running Q-bar already exceeds the best by more than ``abort_margin`` (as a
  fraction), the segment ends there: back to the best weights, new phase. A trial of worse
  weights then costs a fraction of a segment instead of the whole of it. With
  ``abort_margin_fraction`` f the margin is that of a mean over f L steps and, for a mean over
  n, scales as sqrt(f L / n): the same number of noise deviations at every check.
- **tripped** (ours): the edge's guard stopped the segment's weights (its rows turn to source 4,
  protocol/rows.py): the segment ends there as an abort does, back to the best weights (before
  the first segment's end, the weights it started from), new phase. The edge returns only with
  a newer version, so its next trial is of the best weights and the learner's updates during
  the hold (its critic learns the controller's rows there), not of the weights that failed.
  The actor kept still through the hold did worse (docs/journal/2026-12-18.md).
- **level** (ours): every statistic is judged divided by level^p, level the mean over the
  segment of the reference's own cost lambda sum |r_k| and p = ``level_exponent`` (set by the
  learner: 1, or fitted online, cloud/difficulty.py), so that a segment that drew small
  amplitudes does not look better for it. Raw statistics and their levels are kept, so a change
  of p re-judges the best and the previous segment on the same footing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from crl2rt.config import ComposerConfig

BRANCHES = ("first", "improved", "reset", "accept", "partial", "slow", "explore", "abort",
            "tripped")


@dataclass(frozen=True)
class SegmentStats:
    q_mean: float
    slope: float
    spread: float


def segment_stats(costs: np.ndarray, gamma: float) -> SegmentStats:
    """Q-bar, the fitted slope a_j (per step) and residual spread c_j (Eq. 75) of one segment."""
    q = np.asarray(costs, dtype=np.float64) / (1.0 - gamma)
    k = np.arange(len(q), dtype=np.float64)
    slope, intercept = np.polyfit(k, q, 1)
    spread = float(np.sqrt(np.mean((q - (slope * k + intercept)) ** 2)))
    return SegmentStats(float(q.mean()), float(slope), spread)


@dataclass(frozen=True)
class Decision:
    branch: str
    theta: np.ndarray
    stats: SegmentStats


class PolicyComposer:
    """Keeps the best weights and the previous segment's statistics; decides each boundary."""

    def __init__(self, cfg: ComposerConfig, gamma: float, seed: int = 0) -> None:
        self.cfg = cfg
        self.gamma = gamma
        self.rng = np.random.default_rng(seed)
        self.best_theta: np.ndarray | None = None
        self.level_exponent = 1.0  # p
        self._best = (np.inf, 1.0)  # raw Q-bar of the best segment and its level
        self._prev: tuple[SegmentStats, float] | None = None  # raw statistics and level
        self.theta_start: np.ndarray | None = None
        self.j = 0  # segments into the current phase
        self.phase = 0  # g
        self.counts = dict.fromkeys(BRANCHES, 0)

    def _per_level(self, level: float) -> float:
        """1 / level^p: the factor that judges a statistic made at this level."""
        return max(level, 1e-12) ** -self.level_exponent

    def _judged(self, stats: SegmentStats, level: float) -> SegmentStats:
        f = self._per_level(level)
        return SegmentStats(stats.q_mean * f, stats.slope * f, stats.spread * f)

    @property
    def best_q(self) -> float:
        """The best segment's Q-bar as judged now (divided by its level^p)."""
        q, level = self._best
        return q * self._per_level(level)

    @property
    def prev(self) -> SegmentStats | None:
        """The previous segment's statistics as judged now."""
        return None if self._prev is None else self._judged(*self._prev)

    def begin(self, theta: np.ndarray) -> None:
        """The weights the first segment starts from."""
        self.theta_start = theta.copy()

    def noise(self, sigma: float, theta: np.ndarray) -> np.ndarray:
        sigma *= self.cfg.noise_scale
        return sigma * np.abs(theta) * self.rng.standard_normal(theta.shape)

    def abort_margin(self, n: int) -> float:
        """The abort margin for the mean of a segment's first n costs."""
        margin, steps = self.cfg.abort_margin, self.cfg.abort_margin_fraction * self.cfg.segment_steps
        return margin * math.sqrt(steps / n) if steps else margin

    def should_abort(self, costs: np.ndarray, level: float = 1.0) -> bool:
        """Whether the segment so far (its first costs, their mean level) is already worse than
        the best by the margin."""
        if self.cfg.abort_margin <= 0.0 or self._prev is None or len(costs) == 0:
            return False
        margin = self.abort_margin(len(costs))
        q = float(np.mean(costs)) / (1.0 - self.gamma) * self._per_level(level)
        return q > self.best_q * (1.0 + margin)

    def abort_segment(self, costs: np.ndarray, level: float = 1.0) -> Decision:
        """End the segment early (its first costs, their mean level): back to the best weights,
        new phase."""
        return self._back(costs, level, "abort")

    def trip_segment(self, costs: np.ndarray, level: float = 1.0) -> Decision:
        """The edge's guard stopped the weights of this segment (its first costs, their mean
        level): as an abort, back to the best weights (before any, the segment's start), new
        phase."""
        return self._back(costs, level, "tripped")

    def _back(self, costs: np.ndarray, level: float, branch: str) -> Decision:
        raw = segment_stats(costs, self.gamma)
        back = self.best_theta if self.best_theta is not None else self.theta_start
        self.j, self.phase = 0, self.phase + 1
        self._prev, self.theta_start = (raw, level), back.copy()
        self.counts[branch] += 1
        return Decision(branch, back.copy(), self._judged(raw, level))

    def end_segment(self, costs: np.ndarray, theta_end: np.ndarray,
                    theta_ran: np.ndarray | None = None, level: float = 1.0) -> Decision:
        """Decide the weights of the next segment from this one's costs and end weights.

        ``theta_ran``: the mean of the weights the segment's costs were made with; with
        ``best_weights: mean`` an improving segment leaves these as the best (without them, its end).
        ``level``: the mean reference level over the segment (1: the costs as they are)."""
        if self.theta_start is None:
            raise RuntimeError("PolicyComposer.begin() must be called before end_segment()")
        cfg = self.cfg
        raw = segment_stats(costs, self.gamma)
        stats = self._judged(raw, level)
        start, end = self.theta_start, theta_end
        measured = theta_ran if cfg.best_weights == "mean" and theta_ran is not None else end
        if self._prev is None:
            branch, nxt = "first", end.copy()
            self.best_theta, self._best = measured.copy(), (raw.q_mean, level)
        elif stats.q_mean < self.best_q:
            branch, nxt = "improved", end.copy()
            self.best_theta, self._best = measured.copy(), (raw.q_mean, level)
            self.j, self.phase = 0, self.phase + 1
        elif self.j >= cfg.max_segments:
            branch, nxt = "reset", self.best_theta.copy()
            self.j, self.phase = 0, self.phase + 1
        else:
            self.j += 1
            prev = self.prev
            faster = stats.slope < prev.slope
            calmer = stats.spread <= prev.spread
            if faster and calmer:
                branch, nxt = "accept", end.copy()
            elif faster:
                branch = "partial"
                nxt = start + cfg.beta * (end - start) + self.noise(cfg.noise_partial, end)
            elif calmer:
                branch, nxt = "slow", start + self.noise(cfg.noise_slow, end)
            else:
                branch = "explore"
                nxt = self.best_theta + self.noise(cfg.noise_explore, self.best_theta)
        self._prev = (raw, level)
        self.theta_start = nxt
        self.counts[branch] += 1
        return Decision(branch, nxt, stats)

    def state_dict(self) -> dict:
        p = self._prev
        return {"best_theta": self.best_theta, "best_q": float(self._best[0]),
                "best_level": float(self._best[1]), "level_exponent": float(self.level_exponent),
                "prev": None if p is None else [p[0].q_mean, p[0].slope, p[0].spread, float(p[1])],
                "theta_start": self.theta_start, "j": self.j, "phase": self.phase,
                "counts": dict(self.counts), "rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict) -> None:
        self.best_theta = state["best_theta"]
        self._best = (float(state["best_q"]), float(state["best_level"]))
        self.level_exponent = float(state["level_exponent"])
        p = state["prev"]
        self._prev = None if p is None else (SegmentStats(*p[:3]), float(p[3]))
        self.theta_start = state["theta_start"]
        self.j, self.phase = int(state["j"]), int(state["phase"])
        self.counts = dict.fromkeys(BRANCHES, 0) | dict(state["counts"])
        self.rng.bit_generator.state = state["rng"]
