"""Three hosts for real: the roles in three network namespaces joined by veth pairs, with loss
and delay on the links (netem where the kernel has it, else the roles' fault injection)."""

from __future__ import annotations

import os
import shutil

import pytest

pytest.importorskip("torch")

from crl2rt.ops.netns import NetnsUnavailable, run_netns_demo


@pytest.mark.slow
@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("ip") is None,
                    reason="network namespaces need root and iproute2")
def test_three_namespaces_with_loss_and_delay_keep_control(tmp_path):
    try:
        report = run_netns_demo(3000, tmp_path, loss=0.05, delay_ms=0.5)
    except NetnsUnavailable as exc:
        pytest.skip(f"the kernel refuses network namespaces here: {exc}")
    assert report["steps"] == 3000 and report["damage_events"] == 0
    assert report["weights_installed"] >= 1
    assert report["transitions"]["reconciled"]
    assert report["netns"]["impairment"] != "none"
    for name, c in report["links"].items():
        assert c["sent"] + c["duplicated"] == c["received"] + c["rejected"] + c["lost"], name
        assert c["lost"] > 0, name  # the 5 % loss is real on every link
        assert c["rejected"] == 0, name  # HMAC on, nothing forged, nothing corrupted
