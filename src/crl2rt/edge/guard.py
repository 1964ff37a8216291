"""The edge's performance guard: run-time assurance (simplex) over the actor's weights.

Owns one decision: may the actor act? The classical controller is the simplex's safe
controller; the guard measures what the plant does under the actor against what it does under
the classical controller alone, and bars the actor (guard-held classical-only: no actor, no
ε_TICP) when the actor does clearly worse (the fast tier) or, over a longer window, any worse
(the no-regression tier; docs/learning.md states what it promises). Sans-IO: the node calls
``observe`` once per fresh step with that step's cost (Eq. 17, measured before the action),
the reference's own size and the index of the amplitude drawn for the step's hold; no clock,
no torch.

Both tiers use every step of a window, both slots: the plant low-passes the actions (one flap
cycle is 33 steps at 60 Hz), so the cost at step k reflects tens of actions before it, of both
sources, and costs on actor slots and classical slots under the same weights do not differ
(measured: docs/reliability.md).

- **Fast tier**: the relative tracking error R = Σ c_k / Σ ℓ_k of the last ``window`` steps
  under the actor, ℓ_k = λ Σ_i |r_k,i| the cost of not moving at all, against the same ratio R_c
  of the classical controller alone (exponentially weighted over ``BASE_MEMORY`` windows; armed
  once it holds ``window`` steps). Trip when R > R_c (1 + ``margin``) + ``margin_abs``. While
  a stretch has run n < ``window`` steps (from ``1 / EARLY_FROM`` of the window on), R over
  those n is judged with both margins widened by sqrt(window / n): a clearly bad return stops
  after tens of steps, not a full window (the controllers' own costs replayed trip it 0 times).
- **No-regression tier**: the classical controller's cost is kept per amplitude draw (the
  reference's discrete amplitudes, 13 by default; exponentially weighted over ``KEY_MEMORY``
  of its steps at that amplitude, known once it holds ``window`` of them, at most half that
  memory). Each actor step at an amplitude whose cost is known adds its cost and that
  expected cost to the last ``regress_window`` such steps. Trip when their ratio exceeds
  1 + ``regress_margin`` sqrt(regress_window / n), over all n of them while fewer (from
  ``1 / JUDGE_FROM`` of the window on, and once the fast tier's window is full): the margin
  of a mean over n steps, as its noise scales. Over the first ``allowance`` steps under the
  actor in the guard's lifetime (the run: damage resets do not restart it; the learning
  allowance, as early learning can be worse before it is better) the margin is
  ``ALLOW_MARGIN`` instead, if larger. That defers the verdict: from the next step on, the
  window, those steps included, is judged at ``regress_margin``. A trip also gives the
  controller back what it had adapted before the actor's stretch (edge/node.py). Dividing
  by ℓ does not make amplitudes comparable for every controller: MRAC alone costs about 3x
  more per step at 45-47.5° than at 57.5-70° (load2-20hz), so R moves 6x from one hold to
  the next.
- **Audits** hold the actor off (plus ``settle``) to measure the classical controller: for
  ``audit_steps`` after ``audit_every`` steps under the actor without a break, so that an
  adaptive controller's drift over the life moves the baseline with it; and for 2 ``window``
  when the actor has run a quarter of ``regress_window`` steps at amplitudes whose cost is not
  known, once it reaches one again. The first audit comes once the window has filled and
  replaces both baselines (until then they are the start of the life, an adaptive
  controller's transient included); a later one is skipped while the actor costs
  ``AUDIT_BAND`` less than the classical controller at the same amplitudes.
- Either tier's window starts ``settle`` steps after a change between actor and classical, so
  neither charges the other's transient. A trip condemns the versions up to the one in force
  and holds the actor off (``tripped``: the node's rows say so, source 4, and the cloud's
  composer ends its segment) for ``hold`` steps and until a newer version is installed; the hold
  is ``BACKOFF_GROWTH`` times longer on each trip in a row, without a practical bound
  (``MAX_STREAK``: the longest, 4^15 ``hold`` steps, outlasts any life). A failed return
  costs hundreds of steps at 1.6-5x the classical cost; under a bound the returns would come
  at a fixed rate and cost a fixed share of the life (at 64x, 0.7-1.7 % of MRAC's cost per
  return at the paper preset's load2-20hz), unbounded a life of n steps has about
  log4(n / hold) of them and their share goes to zero. The streak ends once the actor has run
  2 ``regress_window`` steps, at least ``hold``, without a trip. Each trip is recorded with
  its tier (for the no-regression tier, ``ratio`` and ``threshold`` are relative to the
  classical controller's expected cost, 1 = the same).
- **Probe**: an actor window full before any baseline (weights from the first steps) holds the
  actor off until the baseline is armed, then judges that window: a trip, or the actor back.
"""

from __future__ import annotations

import math
from array import array

import numpy as np

NONE, PROBE, TRIP, RELEASE, AUDIT = 0, 1, 2, 3, 4  # what ``observe`` did
FAST, REGRESS = 0, 1  # the tier of a trip
BASE_MEMORY = 8  # the baseline forgets with a memory of this many windows of classical steps
KEY_MEMORY = 1000  # the cost per amplitude forgets with a memory of this many of its steps
BACKOFF_GROWTH = 4  # the hold grows by this factor per trip in a row
MAX_STREAK = 16  # trips in a row beyond which it stops growing: a hold of 4^15 x hold outlasts any life
JUDGE_FROM = 20  # the no-regression tier judges from 1 / this of its window on
EARLY_FROM = 8  # the fast tier judges a stretch's first steps from 1 / this of its window on
ALLOW_MARGIN = 0.5  # the no-regression tier's margin over the learning allowance
AUDIT_BAND = 0.25  # no audit while the actor's ratio is this far below the baseline
MAX_RECORDS = 32  # trips recorded (the first ones; all are counted)
RECORD_FIELDS = ("version", "step", "ratio", "baseline", "threshold", "tier")


class _Ring:
    """Running sums of cost and its reference (the level ℓ, or the classical controller's
    expected cost) over the last ``size`` steps (``array('d')``: C doubles, cheaper per item
    than NumPy's, and no Python float is kept, so a step allocates nothing)."""

    def __init__(self, size: int) -> None:
        self.size = size
        self.cost = array("d", bytes(8 * size))
        self.level = array("d", bytes(8 * size))
        self._zeros = array("d", bytes(8 * size))
        self.clear()

    def clear(self) -> None:
        self.cost[:] = self._zeros
        self.level[:] = self._zeros
        self.sum_cost = self.sum_level = 0.0
        self.i = 0

    def push(self, cost: float, level: float) -> None:
        i = self.i
        # running sums: rounding drift only (costs are bounded: angles within ±4π, node.py)
        self.sum_cost += cost - self.cost[i]
        self.sum_level += level - self.level[i]
        self.cost[i] = cost
        self.level[i] = level
        self.i = i + 1 if i + 1 < self.size else 0

    def ratio(self) -> float:
        return self.sum_cost / self.sum_level if self.sum_level > 0.0 else 0.0


class Guard:
    """Per-step bookkeeping of the windows, the baseline and the hold; ``holding`` bars the actor."""

    def __init__(self, window: int, settle: int, margin: float, margin_abs: float, hold: int,
                 regress_window: int = 0, regress_margin: float = 0.0, audit_every: int = 0,
                 audit_steps: int = 0, keys: int = 1, allowance: int = 0) -> None:
        self.window, self.settle, self.hold = window, settle, hold
        self.margin, self.margin_abs = margin, margin_abs
        self.regress_window, self.regress_margin = regress_window, regress_margin
        self.audit_every, self.audit_steps = audit_every, audit_steps
        self.allowance = allowance  # steps under the actor judged with ALLOW_MARGIN
        self._allow_margin = max(regress_margin, ALLOW_MARGIN)
        self.acted = 0  # steps under the actor so far (past settle), over the guard's lifetime
        self.enabled = window > 0
        self._fast = _Ring(window)
        self._slow = _Ring(regress_window) if regress_window > 0 else None
        self._clean_steps = max(hold, 2 * regress_window)  # actor steps without a trip: streak over
        self._decay = 1.0 - 1.0 / (BASE_MEMORY * max(window, 1))
        # the classical controller's cost per amplitude draw: weighted sums of cost and steps
        self._key_cost = array("d", bytes(8 * keys))
        self._key_steps = array("d", bytes(8 * keys))
        self._key_decay = 1.0 - 1.0 / KEY_MEMORY
        self._known_steps = min(window, KEY_MEMORY // 2)  # weighted steps for a cost to count
        self._unmeasured_limit = max(1, regress_window // 4)
        self.records = np.zeros((MAX_RECORDS, len(RECORD_FIELDS)))
        self.trips = 0
        self.regressions = 0  # trips of the no-regression tier
        self.probes = 0
        self.audits = 0
        self.held_steps = 0  # steps the guard kept the actor off
        self.condemned = 0  # versions up to this one may not act
        self.base_cost = self.base_level = 0.0
        self.base_steps = 0
        self.armed = False
        self.threshold = float("nan")  # R_c (1 + margin) + margin_abs, once armed
        self._base_ratio = 0.0
        self.holding = False
        self.probing = False
        self.tripped = False  # holding after a trip (not for an audit, nor a probe's wait)
        self.streak = 0  # trips since an actor regime last ran ``clean`` steps
        self._regime = False  # whether the actor acted on the step before
        self._settle = 0
        self._hold_left = 0
        self._clear_windows()

    # -- what the node asks -----------------------------------------------------------------
    @property
    def baseline(self) -> float:
        """R_c, the classical relative tracking error (nan until measured)."""
        return self.base_cost / self.base_level if self.base_level > 0.0 else float("nan")

    def report(self) -> dict:
        n = min(self.trips, MAX_RECORDS)
        return {"armed": self.armed, "baseline": self.baseline if self.armed else None,
                "holding": self.holding, "condemned_through": self.condemned,
                "trips_total": self.trips, "regressions": self.regressions,
                "audits": self.audits, "held_steps": self.held_steps,
                "allowance_left": max(0, self.allowance - self.acted),
                "trips": [dict(zip(RECORD_FIELDS, (int(r[0]), int(r[1]), *map(float, r[2:5]),
                                                   int(r[5])), strict=True))
                          for r in self.records[:n]]}

    # -- per step ---------------------------------------------------------------------------
    def observe(self, cost: float, level: float, in_force: bool, version: int, step: int,
                key: int = 0) -> int:
        """Step ``step``'s cost and reference size; ``in_force``: the actor would act on the
        steps that led here were it not for the guard (weights installed, not forced classical);
        ``version``: the weights in force; ``key``: the amplitude draw of the step's hold (0 up to
        ``keys``). Returns NONE, PROBE, TRIP, RELEASE or AUDIT."""
        if not self.enabled:
            return NONE
        regime = in_force and not self.holding
        if regime != self._regime:
            self._regime, self._settle = regime, self.settle
            if regime:
                self._clear_windows()
        if self.holding:
            self.held_steps += 1
            self._hold_left -= 1
        if self._settle > 0:
            self._settle -= 1
        elif regime:
            return self._actor_step(cost, level, version, step, key)
        else:
            self._classical_step(cost, level, key)
            if self.probing and self.armed:
                return self._end_probe(version, step)
        if self.holding and self._hold_left <= 0 and not self.probing and version > self.condemned:
            self.holding = self.tripped = False
            return RELEASE
        return NONE

    def _classical_step(self, cost: float, level: float, key: int) -> None:
        d = self._key_decay
        self._key_cost[key] = self._key_cost[key] * d + cost
        self._key_steps[key] = self._key_steps[key] * d + 1.0
        self.base_cost = self.base_cost * self._decay + cost
        self.base_level = self.base_level * self._decay + level
        self.base_steps += 1
        if self.base_steps >= self.window:
            self.armed = True
            self._base_ratio = self.baseline
            self.threshold = self._fast_limit(1.0)

    def _actor_step(self, cost: float, level: float, version: int, step: int, key: int) -> int:
        fast, slow = self._fast, self._slow
        fast.push(cost, level)
        known = self._key_steps[key] >= self._known_steps
        if slow is not None:
            if known:  # this step's cost against the classical controller's at its amplitude
                slow.push(cost, self._key_cost[key] / self._key_steps[key])
                self._judged += 1
            else:
                self._unmeasured += 1
        n = self._n = self._n + 1
        self.acted += 1
        if n == self._clean_steps:
            self.streak = 0  # a clean run: the next trip holds for ``hold`` again
        if n < self.window:
            if self.armed and EARLY_FROM * n >= self.window:  # a stretch's first steps
                limit = self._fast_limit(math.sqrt(self.window / n))
                if fast.sum_cost > limit * fast.sum_level:
                    return self._trip(version, step, FAST, fast.ratio(), limit)
            return NONE
        if not self.armed:
            self.holding = self.probing = True
            self.probes += 1
            return PROBE
        if fast.sum_cost > self.threshold * fast.sum_level:
            return self._trip(version, step, FAST, fast.ratio(), self.threshold)
        judged = self._judged
        if slow is not None and JUDGE_FROM * judged >= slow.size:
            widen = 1.0 if judged >= slow.size else math.sqrt(slow.size / judged)  # full: 1
            margin = self._allow_margin if self.acted <= self.allowance else self.regress_margin
            limit = 1.0 + margin * widen
            if slow.sum_cost > limit * slow.sum_level:
                self.regressions += 1
                return self._trip(version, step, REGRESS, slow.ratio(), limit)
        if self.audit_every and n >= self._audit_due:
            return self._audit(n, self.audit_steps)
        if self.audit_every and not known and self._unmeasured >= self._unmeasured_limit:
            return self._audit(n, 2 * self.window)  # long enough to know this amplitude
        return NONE

    def _audit(self, n: int, steps: int) -> int:
        """Hold the actor off to measure the classical controller again, unless the actor is
        ``AUDIT_BAND`` better than the baseline: a fall of the classical controller's cost that
        large is not expected of an adaptive controller once it has adapted (an assumption)."""
        if self.audits and self._far_better():
            self._audit_due = n + self.audit_every
            self._unmeasured = 0
            return NONE
        if not self.audits:  # the baselines so far are the start of the life: measure afresh
            self.base_cost = self.base_level = 0.0
            for key in range(len(self._key_steps)):
                self._key_cost[key] = self._key_steps[key] = 0.0
            steps = self.audit_steps
        self.holding = True
        self.audits += 1
        self._hold_left = steps + self.settle
        return AUDIT

    def _far_better(self) -> bool:
        """The actor's window costs ``AUDIT_BAND`` less than the classical controller's."""
        slow = self._slow
        if slow is not None:
            return 0.0 < slow.sum_cost <= (1.0 - AUDIT_BAND) * slow.sum_level
        fast = self._fast
        return fast.sum_cost <= self._base_ratio * (1.0 - AUDIT_BAND) * fast.sum_level

    def _fast_limit(self, widen: float) -> float:
        """The fast tier's threshold on R, both margins widened by ``widen`` (1: a full window)."""
        return self._base_ratio * (1.0 + self.margin * widen) + self.margin_abs * widen

    def _end_probe(self, version: int, step: int) -> int:
        self.probing = False
        if self._fast.ratio() > self.threshold:
            return self._trip(version, step, FAST, self._fast.ratio(), self.threshold)
        self.holding = False
        return RELEASE

    def _trip(self, version: int, step: int, tier: int, ratio: float, threshold: float) -> int:
        if self.trips < MAX_RECORDS:
            self.records[self.trips] = (version, step, ratio, self.baseline, threshold, tier)
        self.trips += 1
        self.condemned = max(self.condemned, version)
        self.streak += 1
        self.holding = self.tripped = True
        self._hold_left = self.hold * BACKOFF_GROWTH ** (min(self.streak, MAX_STREAK) - 1)
        return TRIP

    def _clear_windows(self) -> None:
        self._fast.clear()
        if self._slow is not None:
            self._slow.clear()
        self._n = self._judged = self._unmeasured = 0
        # the first audit once the window has filled: until then the baseline is the start of
        # the life, before an adaptive controller has adapted
        self._audit_due = self.audit_every if self.audits else min(
            self.audit_every, max(self.window, self.regress_window))
