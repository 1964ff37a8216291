"""The transition row contract: the per-step record the edge emits and the cloud learns from (float64 row).

One row per control step k, written by the edge node after it has chosen the action:

    index  field
    0      step      sensor step index k
    1      source    who acted: 0 classical (in the interleave), 1 actor, 2 classical fallback
                     for a failed actor, 3 the classical controller alone (no weights yet,
                     forced classical-only, a guard audit or probe: no ε_TICP), 4 the
                     classical controller alone while the guard holds the actor off after a
                     trip (the cloud's composer takes the trip as a failed segment)
    2      version   actor weight version in force (0 = none yet)
    3      cost      c_k = lambda sum |E_i| at step k (Eq. 17), before the action
    4      damage    1.0 if some |E_i| exceeded the damage limit at step k
    5..    state     s_k, Eq. 76 (``task.state_dim`` values, layout in control/state.py)
    ..     action    a_k, the four actions applied over step k

The reward of (s_k, a_k) is the cost observed at the next step, r_k = c_{k+1}: the learner
pairs consecutive rows (SARSA: s_k, a_k, r_k, s_{k+1}, a_{k+1}), whichever controller acted.
"""

from __future__ import annotations

from dataclasses import dataclass

STEP, SOURCE, VERSION, COST, DAMAGE = range(5)
HEADER = 5
SOURCE_CLASSICAL, SOURCE_ACTOR, SOURCE_FALLBACK, SOURCE_ALONE, SOURCE_HELD = 0, 1, 2, 3, 4
SOURCE_NAMES = ("classical", "actor", "fallback", "alone", "held")
ALONE_SOURCES = (SOURCE_ALONE, SOURCE_HELD)  # no weights ran
N_ACTIONS = 4


@dataclass(frozen=True)
class TransitionLayout:
    """Slices of a transition row for a given state dimension."""

    state_dim: int

    @property
    def width(self) -> int:
        return HEADER + self.state_dim + N_ACTIONS

    @property
    def state(self) -> slice:
        return slice(HEADER, HEADER + self.state_dim)

    @property
    def action(self) -> slice:
        return slice(HEADER + self.state_dim, HEADER + self.state_dim + N_ACTIONS)
