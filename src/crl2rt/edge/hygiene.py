"""Loop hygiene for the real-time loops: everything allocated up front, the collector held off.

``realtime_loop`` runs a full collection, freezes every surviving object into the permanent
generation (``gc.freeze``) and disables the collector for the duration of the loop, so no
collection pause lands in a control step; on exit the collector is restored. The loops
allocate nothing per step (tests/edge/test_node.py), so nothing accumulates meanwhile. It
also silences NumPy floating-point warnings inside the loop: an overflowing actor is handled
by the edge's fallback and counted, and a warning per step would be I/O on the hot path.
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np


@contextmanager
def realtime_loop(freeze_gc: bool = True) -> Iterator[None]:
    """Inside the block: collector frozen and disabled (if ``freeze_gc``), NumPy FP warnings off."""
    with np.errstate(all="ignore"):
        if not freeze_gc:
            yield
            return
        was_enabled = gc.isenabled()
        gc.collect()
        gc.freeze()
        gc.disable()
        try:
            yield
        finally:
            gc.unfreeze()
            if was_enabled:
                gc.enable()
