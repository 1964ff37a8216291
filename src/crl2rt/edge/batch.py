"""The edge's outgoing transition rows: TRANSITIONS batches, the newest row held back a reading.

A row's action is only known to be the one the plant integrated once the next reading says so
(the SENSOR's applied action, ``EdgeNode.take_applied``). So a full batch goes out when the row
after it arrives, not when its own last row is packed, and until then ``amend_last`` can rewrite
that row's action to the applied one, or drop the row when its terms cannot express it.
"""

from __future__ import annotations

import numpy as np

from crl2rt.edge.applied import AMENDED, UNWRITABLE
from crl2rt.protocol import messages
from crl2rt.protocol import rows as tr
from crl2rt.protocol.wire import HEADER_SIZE, MAX_DATAGRAM, TAG_SIZE


class RowBatch:
    """Transition rows for one TRANSITIONS datagram, as many as fit in a tagged datagram.

    The rows are held as the edge's float64 rows (one copy per reading) and packed into wire
    rows for the whole batch at once when it is taken.
    """

    def __init__(self, layout: tr.TransitionLayout) -> None:
        self.layout = layout
        self.capacity = messages.rows_per_datagram(layout.state_dim,
                                                   MAX_DATAGRAM - HEADER_SIZE - TAG_SIZE)
        self.flat = np.zeros((self.capacity, layout.width))
        self._wire = np.zeros(self.capacity, dtype=messages.row_dtype(layout.state_dim))
        self._action = layout.action
        self.count = 0
        self.amended = 0  # rows whose action was rewritten to the one the plant applied
        self.dropped = 0  # rows dropped: the applied action could not be written in their terms
        self.wire()  # the packing kernel compiled (or loaded) now, not at the edge's first flush

    @property
    def full(self) -> bool:
        return self.count == self.capacity

    @property
    def last_step(self) -> int:
        """The step of the newest row held (-1 if none)."""
        return int(self.flat[self.count - 1, tr.STEP]) if self.count else -1

    def add(self, row: np.ndarray) -> None:
        """Hold the edge's float64 row; the caller sends ``take()`` first when ``full``."""
        self.flat[self.count] = row
        self.count += 1

    def amend_last(self, step: int, code: int, action: np.ndarray) -> None:
        """Apply a ``take_applied`` code to the row of ``step``, if it is the newest held."""
        if not self.count or self.last_step != step:
            return
        if code == AMENDED:
            self.flat[self.count - 1, self._action] = action
            self.amended += 1
        elif code == UNWRITABLE:
            self.count -= 1
            self.dropped += 1

    def wire(self) -> np.ndarray:
        """The rows held, as wire rows."""
        n = self.count
        return messages.pack_rows(self.flat[:n], self.layout, self._wire[:n])

    def take(self) -> tuple[bytes, int] | None:
        """The rows held as one TRANSITIONS payload and their number (None if there are none)."""
        if not self.count:
            return None
        rows = self.wire()
        self.count = 0
        return messages.encode_transitions(rows), len(rows)
