"""The edge's outgoing rows: a full batch waits for the next row, the newest can be amended."""

from __future__ import annotations

import numpy as np

from crl2rt.edge.applied import AMENDED, AS_CHOSEN, UNWRITABLE
from crl2rt.edge.batch import RowBatch
from crl2rt.protocol import messages
from crl2rt.protocol import rows as tr

LAYOUT = tr.TransitionLayout(80)


def _row(step: int) -> np.ndarray:
    row = np.zeros(LAYOUT.width)
    row[tr.STEP], row[tr.COST] = step, 0.01 * step
    row[LAYOUT.action] = 0.1
    return row


def test_rows_go_out_in_batches_that_fit_one_datagram():
    batch = RowBatch(LAYOUT)
    assert batch.capacity == 4  # the default state: four rows a datagram (docs/protocol.md)
    sent = []
    for k in range(10):
        if batch.full:
            sent.append(batch.take())
        batch.add(_row(k))
    assert [n for _, n in sent] == [4, 4] and batch.count == 2  # the newest batch is held
    got = messages.decode_transitions(sent[1][0], 80)
    assert list(got["step"]) == [4, 5, 6, 7]
    assert batch.take()[1] == 2 and batch.take() is None


def test_only_the_newest_row_of_its_step_is_amended_or_dropped():
    batch = RowBatch(LAYOUT)
    for k in range(3):
        batch.add(_row(k))
    batch.amend_last(1, AMENDED, np.full(4, -0.5))  # not the newest: left alone
    batch.amend_last(2, AS_CHOSEN, np.full(4, -0.5))
    assert batch.amended == 0 and np.allclose(batch.wire()["action"][2], 0.1)
    batch.amend_last(2, AMENDED, np.full(4, -0.5))
    assert batch.amended == 1 and np.allclose(batch.wire()["action"][2], -0.5)
    batch.amend_last(2, UNWRITABLE, np.zeros(4))
    assert batch.dropped == 1 and batch.count == 2
    batch.amend_last(5, UNWRITABLE, np.zeros(4))  # the row is not held (a gap): nothing to do
    assert batch.count == 2
