"""Hostile datagrams at each live role: it keeps running, answers, exits cleanly, counts them."""

from __future__ import annotations

import pytest

from crl2rt.runtime import fuzz


@pytest.mark.slow
@pytest.mark.parametrize("role", ["edge", "plant", "cloud"])
def test_role_survives_mutated_datagrams(role):
    if role == "cloud":
        pytest.importorskip("torch")
    r = fuzz.run(role, 3000, seed=1)
    assert r["exit_code"] == 0, r["stderr_tail"]
    assert r["rejected"] > 1000  # most mutations are refused ...
    assert r["received"] > 0 and r["answers"] > 0  # ... and the valid ones still served
    if role != "cloud":  # (the cloud trains between polls: the kernel may drop some)
        assert r["accounted"] >= r["sent"]  # every datagram counted, plus the handshake
