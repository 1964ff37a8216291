"""What the plant applied against what the edge chose: the codes and kernel of ``take_applied``.

Each SENSOR (protocol 3) carries the action the plant integrated over the step before it. After
a missed deadline that is an older action than the one the edge chose; ``EdgeNode.take_applied``
then puts it into the state's history and the controller's model, and these codes say what
becomes of the last transition row (edge/batch.py applies them).
"""

from __future__ import annotations

import math

import numba
import numpy as np

# the plant applied the action chosen; another (the row's action is rewritten to it); another
# that the row's terms cannot express (gain mode on a zero controller action: the row is
# dropped); a report that is no action in [-1, 1] (ignored)
AS_CHOSEN, AMENDED, UNWRITABLE, INVALID = 0, 1, 2, -1
MAX_AMEND_GAP = 100  # the last row is amended across at most this many lost readings (50 ms)


@numba.njit(cache=True)
def amend_applied(applied, held: np.ndarray, mode: int) -> int:
    """``applied``: the four values the plant reports (a tuple or an array). ``held``: rows
    [the action the node chose, the controller's own action (base), the row's action to
    write]. Overwrite the first with ``applied`` and write it in the row's terms (``mode``:
    0 direct, 1 residual, 2 gain) into the third; return a ``take_applied`` code (INVALID, and
    nothing written, for a value not in [-1, 1]). One array argument, not five: numba unboxes
    every array argument on each call, and this runs on every reading."""
    same = True
    for i in range(4):
        v = applied[i]
        if not (math.isfinite(v) and -1.0 <= v <= 1.0):
            return INVALID
        same = same and v == held[0, i]
    if same:
        return AS_CHOSEN
    code = AMENDED
    for i in range(4):
        v, base = applied[i], held[1, i]
        if mode == 0:
            held[2, i] = v
        elif mode == 1:
            held[2, i] = v - base
        elif base != 0.0:
            held[2, i] = v / base - 1.0
        else:
            code = UNWRITABLE
        held[0, i] = v
    return code
