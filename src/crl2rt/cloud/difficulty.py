"""How hard the reference made a stretch of the life: the exponent p of cost ~ level^p.

The composer compares segments that tracked different references (the amplitude is redrawn
every hold, Section V). Their costs are made comparable by dividing by the level of the
reference, lambda sum |r_k| (the cost of not tracking at all), raised to a power p. The cost of
a fixed controller follows a power law in that level closely, with p from 1.2 to 1.55 on our
plant by condition and controller (docs/learning.md, "Judging segments by a fitted level
exponent"), so dividing by the level itself (p = 1) leaves segments 0.6-1.6 % apart by luck,
as much as a good segment's gain early in a life. The fit is an option
(``composer.level_rule: fit``); the default stays p = 1, because on the paper matrix the fit
changed the outcome by less than a life's own spread (same page).

``LevelExponent`` fits p online from the rows, with the weights changing under it: the life
is cut into blocks of one amplitude hold and the blocks into groups of ``group_blocks``; within a
group, log block cost is regressed on log block level with the group's means removed (a
fixed-effects fit), so that what changes slowly from group to group (learning, an adaptive
controller's drift) does not enter p. Until ``MIN_GROUPS`` groups are in, p is 1; the fit is
clipped to [0, ``P_MAX``] (an MRAC whose cost falls as the level rises gets p = 0: raw costs).
Pure arithmetic on numbers in, one float out. ``RowLevel`` reads the level off a transition row.
"""

from __future__ import annotations

import math

import numpy as np

from crl2rt.config import Config
from crl2rt.control.state import PAIR
from crl2rt.protocol import rows as tr

MIN_GROUPS = 2
P_MAX = 3.0
_TINY = 1e-12


class RowLevel:
    """The level of a transition row's reference, lambda sum |r_k| over its current commands."""

    def __init__(self, cfg: Config) -> None:
        start = tr.HEADER + PAIR * (cfg.task.history + 1)  # the commands follow the (o, a) pairs
        self.commands = slice(start, start + tr.N_ACTIONS)
        self.scale = cfg.task.cost_scale * cfg.task.angle_scale_rad  # the state holds r / scale

    def __call__(self, row: np.ndarray) -> float:
        return self.scale * np.abs(row[self.commands]).sum()


class LevelExponent:
    """Online fixed-effects fit of p in block cost ~ block level^p."""

    @classmethod
    def for_config(cls, cfg: Config) -> LevelExponent:
        """Blocks of one amplitude hold, groups of ``composer.level_fit_blocks``."""
        hold_steps = max(1, round(cfg.reference.amplitude_hold_s / cfg.sim.dt))
        return cls(hold_steps, cfg.composer.level_fit_blocks)

    def __init__(self, block_steps: int, group_blocks: int) -> None:
        if block_steps < 1 or group_blocks < 2:
            raise ValueError(f"need block_steps >= 1 and group_blocks >= 2, got {block_steps}, "
                             f"{group_blocks}")
        self.block_steps, self.group_blocks = block_steps, group_blocks
        self.sxx = self.sxy = 0.0
        self.groups = 0
        self._cost = self._level = 0.0
        self._n = 0
        self._blocks: list[tuple[float, float]] = []  # (log level, log cost) of the group so far

    def add(self, cost: float, level: float) -> None:
        """One step's cost and reference level."""
        self._cost += cost
        self._level += level
        self._n += 1
        if self._n == self.block_steps:
            n = self._n
            self._blocks.append((math.log(max(self._level / n, _TINY)),
                                 math.log(max(self._cost / n, _TINY))))
            self._cost = self._level = 0.0
            self._n = 0
            if len(self._blocks) == self.group_blocks:
                self._fold_group()

    def _fold_group(self) -> None:
        xs, ys = zip(*self._blocks, strict=True)
        mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
        self.sxx += sum((x - mx) ** 2 for x in xs)
        self.sxy += sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True))
        self.groups += 1
        self._blocks.clear()

    @property
    def value(self) -> float:
        """p: 1 until MIN_GROUPS groups are in, then the fit, clipped to [0, P_MAX]."""
        if self.groups < MIN_GROUPS or self.sxx <= 0.0:
            return 1.0
        return min(max(self.sxy / self.sxx, 0.0), P_MAX)

    def state_dict(self) -> dict:
        return {"sxx": float(self.sxx), "sxy": float(self.sxy), "groups": self.groups,
                "cost": float(self._cost), "level": float(self._level), "n": self._n,
                "blocks": [[float(x), float(y)] for x, y in self._blocks]}

    def load_state_dict(self, state: dict) -> None:
        self.sxx, self.sxy = float(state["sxx"]), float(state["sxy"])
        self.groups, self._n = int(state["groups"]), int(state["n"])
        self._cost, self._level = float(state["cost"]), float(state["level"])
        self._blocks = [(float(x), float(y)) for x, y in state["blocks"]]
