"""The exception hierarchy: every error survives pickling (cells run in a process pool)."""

from __future__ import annotations

import pickle

import pytest

from crl2rt import errors


@pytest.mark.parametrize("error", [
    errors.ConfigError("edge.ticp", 2.0, "must be in [0, 1]"),
    errors.ProtocolError("bad_crc", "got 0x12"),
    errors.ProtocolError("short"),
    errors.WeightBlobError("truncated blob"),
])
def test_errors_pickle_with_their_message_and_fields(error):
    copy = pickle.loads(pickle.dumps(error))
    assert type(copy) is type(error) and str(copy) == str(error)
    assert vars(copy) == vars(error)
