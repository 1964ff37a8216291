import numpy as np

from crl2rt.protocol import rows as tr
from crl2rt.roles.steplog import StepLog

WIDTH = tr.HEADER + 6 + tr.N_ACTIONS


def row(step: int, source: int, action) -> np.ndarray:
    r = np.full(WIDTH, 7.0)  # the state and damage fields are not kept
    r[[tr.STEP, tr.SOURCE, tr.VERSION, tr.COST]] = step, source, 3, 0.5 + step
    r[-tr.N_ACTIONS:] = action
    return r


def test_each_row_keeps_its_step_source_version_cost_and_action():
    log = StepLog(4)
    for k in range(3):
        log.add(row(10 + k, k % 2, [k, -k, 0.25, 1.0]))
    a = log.arrays()
    assert a["step"].tolist() == [10, 11, 12] and a["source"].tolist() == [0, 1, 0]
    assert a["version"].tolist() == [3, 3, 3] and a["cost"].tolist() == [10.5, 11.5, 12.5]
    assert a["action"].dtype == np.float32
    assert a["action"].tolist() == [[0, 0, 0.25, 1], [1, -1, 0.25, 1], [2, -2, 0.25, 1]]


def test_rows_past_the_capacity_are_counted_not_stored(tmp_path):
    log = StepLog(2)
    for k in range(5):
        log.add(row(k, 0, [k] * 4))
    assert log.n == 2 and log.overflow == 3
    log.save(tmp_path / "steps.npz")
    saved = np.load(tmp_path / "steps.npz")
    assert saved["action"].tolist() == [[0] * 4, [1] * 4] and saved["step"].tolist() == [0, 1]
