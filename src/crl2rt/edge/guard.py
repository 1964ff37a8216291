"""The edge's performance guard: run-time assurance (simplex) over the actor's weights.

Owns one decision: may the actor act? The classical controller is the simplex's safe
controller; the guard measures what the plant does under the actor against what it does under
the classical controller alone, and bars the actor (guard-held classical-only) when the actor
does clearly worse. Sans-IO: the node calls ``observe`` once per fresh step with that step's
cost (Eq. 17, measured before the action) and the reference's own size; no clock, no torch.

The statistic is the relative tracking error of a window, R = Σ c_k / Σ ℓ_k over its steps,
with ℓ_k = λ Σ_i |r_k,i| the cost of not moving at all. It uses every step of the window,
both slots: the plant low-passes the actions (one flap cycle is 33 steps at 60 Hz), so the
cost at step k reflects tens of actions before it, of both sources, and costs on actor slots
and classical slots under the same weights do not differ (measured: docs/reliability.md).
Dividing by ℓ removes the reference's amplitude draws: PID's 200-step R stays within
0.33-0.38 at load1-60hz while its mean cost moves 0.11-0.19.

- **Baseline** R_c: the same ratio over steps with the actor not acting (before the first
  weights, while classical-only), exponentially weighted over ``BASE_MEMORY`` windows. Armed
  once it holds ``window`` steps.
- **Actor window** R_a: the last ``window`` steps with the actor acting. Either window starts
  ``settle`` steps after a change between the two, so neither charges the other's transient.
- **Trip** when R_a > R_c (1 + ``margin``) + ``margin_abs``: the versions up to the one in force
  are condemned and the actor is held off for ``hold`` steps (doubled on each trip in a row, at
  most ``MAX_BACKOFF`` times) and until a newer version is installed. Each trip is recorded.
- **Probe**: an actor window full before any baseline (weights from the first steps) holds the
  actor off until the baseline is armed, then judges that window: a trip, or the actor back.
"""

from __future__ import annotations

import numpy as np

NONE, PROBE, TRIP, RELEASE = 0, 1, 2, 3  # what ``observe`` did
BASE_MEMORY = 8  # the baseline forgets with a memory of this many windows of classical steps
MAX_BACKOFF = 64  # the hold doubles with each trip in a row up to this factor
MAX_RECORDS = 32  # trips recorded (the first ones; all are counted)
RECORD_FIELDS = ("version", "step", "ratio", "baseline", "threshold")


class Guard:
    """Per-step bookkeeping of the two windows and the hold; ``holding`` bars the actor."""

    def __init__(self, window: int, settle: int, margin: float, margin_abs: float,
                 hold: int) -> None:
        self.window, self.settle, self.hold = window, settle, hold
        self.margin, self.margin_abs = margin, margin_abs
        self.enabled = window > 0
        self._cost = [0.0] * window  # the actor window's ring (lists: cheaper per item than arrays)
        self._level = [0.0] * window
        self._decay = 1.0 - 1.0 / (BASE_MEMORY * max(window, 1))
        self.records = np.zeros((MAX_RECORDS, len(RECORD_FIELDS)))
        self.trips = 0
        self.probes = 0
        self.held_steps = 0  # steps the guard kept the actor off
        self.condemned = 0  # versions up to this one may not act
        self.base_cost = self.base_level = 0.0
        self.base_steps = 0
        self.armed = False
        self.threshold = float("nan")  # R_c (1 + margin) + margin_abs, once armed
        self.holding = False
        self.probing = False
        self.streak = 0  # trips since an actor regime last ran ``hold`` steps clean
        self._regime = False  # whether the actor acted on the step before
        self._settle = 0
        self._hold_left = 0
        self._clear_window()

    # -- what the node asks -----------------------------------------------------------------
    @property
    def baseline(self) -> float:
        """R_c, the classical relative tracking error (nan until measured)."""
        return self.base_cost / self.base_level if self.base_level > 0.0 else float("nan")

    def report(self) -> dict:
        n = min(self.trips, MAX_RECORDS)
        return {"armed": self.armed, "baseline": self.baseline if self.armed else None,
                "holding": self.holding, "condemned_through": self.condemned,
                "trips": [dict(zip(RECORD_FIELDS, (int(r[0]), int(r[1]), *map(float, r[2:])),
                                   strict=True)) for r in self.records[:n]]}

    # -- per step ---------------------------------------------------------------------------
    def observe(self, cost: float, level: float, in_force: bool, version: int, step: int) -> int:
        """Step ``step``'s cost and reference size; ``in_force``: the actor would act on the
        steps that led here were it not for the guard (weights installed, not forced classical);
        ``version``: the weights in force. Returns NONE, PROBE, TRIP or RELEASE."""
        if not self.enabled:
            return NONE
        regime = in_force and not self.holding
        if regime != self._regime:
            self._regime, self._settle = regime, self.settle
            if regime:
                self._clear_window()
        if self.holding:
            self.held_steps += 1
            self._hold_left -= 1
        if self._settle > 0:
            self._settle -= 1
        elif regime:
            return self._actor_step(cost, level, version, step)
        else:
            self._classical_step(cost, level)
            if self.probing and self.armed:
                return self._end_probe(version, step)
        if self.holding and self._hold_left <= 0 and version > self.condemned and not self.probing:
            self.holding = False
            return RELEASE
        return NONE

    def _classical_step(self, cost: float, level: float) -> None:
        self.base_cost = self.base_cost * self._decay + cost
        self.base_level = self.base_level * self._decay + level
        self.base_steps += 1
        if self.base_steps >= self.window:
            self.armed = True
            self.threshold = self.baseline * (1.0 + self.margin) + self.margin_abs

    def _actor_step(self, cost: float, level: float, version: int, step: int) -> int:
        i = self._i
        self._sum_cost += cost - self._cost[i]
        self._sum_level += level - self._level[i]
        self._cost[i] = cost
        self._level[i] = level
        # running sums: rounding drift only (costs are bounded: angles within ±4π, node.py)
        self._i = i + 1 if i + 1 < self.window else 0
        n = self._n = self._n + 1
        if n == self.hold:
            self.streak = 0  # a clean run: the next trip holds for ``hold`` again
        if n < self.window:
            return NONE
        if not self.armed:
            self.holding = self.probing = True
            self.probes += 1
            return PROBE
        if self._sum_cost > self.threshold * self._sum_level:
            return self._trip(version, step)
        return NONE

    def _end_probe(self, version: int, step: int) -> int:
        self.probing = False
        if self._ratio() > self.threshold:
            return self._trip(version, step)
        self.holding = False
        return RELEASE

    def _trip(self, version: int, step: int) -> int:
        if self.trips < MAX_RECORDS:
            self.records[self.trips] = (version, step, self._ratio(), self.baseline, self.threshold)
        self.trips += 1
        self.condemned = max(self.condemned, version)
        self.streak += 1
        self.holding = True
        self._hold_left = self.hold * min(MAX_BACKOFF, 2 ** min(self.streak - 1, 30))
        return TRIP

    def _ratio(self) -> float:
        return self._sum_cost / self._sum_level if self._sum_level > 0.0 else 0.0

    def _clear_window(self) -> None:
        self._cost[:] = [0.0] * self.window
        self._level[:] = [0.0] * self.window
        self._sum_cost = self._sum_level = 0.0
        self._i = self._n = 0
