"""Which life of the plant a reading belongs to, over a wire that can lose or delay a reset.

The plant's SENSOR carries the time since its current life began: 0.0 on the first reading of
a life (the start, and each reset). So each reading names the step its life began at (step
minus life time / dt), and a new start step is a new life even if its first readings were lost.
After a damage event the edge asks for a reset on every ACTION it sends, and runs no controller
and makes no transition rows, until a reading of a new life arrives; the node's new life starts
at that reading. So a reset request that was lost or came too late is asked again, the plant is
never controlled as if it had restarted when it has not, and one damage is one event. Sans-IO:
readings in, a verdict out.
"""

from __future__ import annotations

import math

START, RUN, AWAIT = "start", "run", "await"


class Lives:
    """Per reading: ``START`` (reset the node here), ``RUN`` or ``AWAIT`` (a reset is owed)."""

    def __init__(self, dt: float) -> None:
        self.dt = dt
        self.awaiting = False
        self._life_step: int | None = None  # the step the plant's current life began at
        self.lives = 0  # lives started (the first included)
        self.awaited = 0  # readings answered with a reset request while one was owed

    def reading(self, step: int, life_time: float) -> str:
        steps_in = life_time / self.dt
        if not (math.isfinite(steps_in) and steps_in >= 0.0):  # corrupt or hostile: no news
            return AWAIT if self.awaiting else RUN
        began = step - round(steps_in)
        if self._life_step is not None and began < self._life_step:
            return RUN  # a late reading of an earlier life: the node drops it as stale
        new_life = began != self._life_step
        if new_life:  # (also the first reading: an edge that joins a running plant starts at once)
            self._life_step = began
            self.awaiting = False
            self.lives += 1
            return START
        if self.awaiting:
            self.awaited += 1
            return AWAIT
        return RUN

    def damaged(self) -> None:
        """The reading just stepped showed damage: a reset is owed until a new life shows."""
        self.awaiting = True
