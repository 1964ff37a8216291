"""One link's fuzz peer: the accounting rule, the wait's error, a BATCH_ACK over real sockets."""

from __future__ import annotations

import numpy as np
import pytest

from crl2rt.config import load_config
from crl2rt.errors import Crl2rtError
from crl2rt.ops.fuzzlink import LOCAL, Peer, accounting, answer_rows, wait_for
from crl2rt.protocol import messages, wire
from crl2rt.protocol.udp import UdpEndpoint
from crl2rt.protocol.wire import MsgType


def test_accounting_holds_only_when_received_rejected_and_oversize_add_up_to_sent():
    report = {"links": {"cloud": {"received": 70, "rejected": 25, "rejected_by_reason": {"crc": 25}}}}
    assert accounting(report, "cloud", 100, oversize=5)["accounted_ok"]
    short = accounting(report, "cloud", 101, oversize=5)
    assert not short["accounted_ok"] and short["accounted"] == 100
    assert not accounting({}, "cloud", 1)["accounted_ok"]  # a report without the link counts none


def test_wait_for_names_what_it_waited_for_when_it_times_out():
    pumped = []
    with pytest.raises(Crl2rtError, match="waiting for the plant's handshake"):
        wait_for(lambda: False, 0.02, "the plant's handshake", lambda: pumped.append(1))
    assert pumped  # the pump ran while it waited
    wait_for(lambda: True, 0.0, "nothing")  # met at once: no error


def test_answer_rows_acks_a_transitions_batch_with_its_last_step():
    cfg = load_config(condition="load1-60hz")
    edge = UdpEndpoint((LOCAL, 0))
    peer = Peer("cloud", "edge", cfg, edge.address, None)
    try:
        rows = np.zeros(3, messages.row_dtype(cfg.task.state_dim))
        rows["step"] = [7, 8, 9]
        got = answer_rows(peer, MsgType.TRANSITIONS, messages.encode_transitions(rows), cfg, 4)
        assert got is not None and list(got["step"]) == [7, 8, 9]
        assert answer_rows(peer, MsgType.HEARTBEAT, b"", cfg, 4) is None
        assert peer.sent == 1 and edge.wait(2.0)
        header, payload = wire.decode(edge.recv()[0])
        assert header.msg_type == MsgType.BATCH_ACK
        assert messages.decode_batch_ack(payload) == (9, 4)
    finally:
        peer.endpoint.close()
        edge.close()
