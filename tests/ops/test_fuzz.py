"""Hostile datagrams on every link of every live role: each survives, keeps serving, counts them all."""

from __future__ import annotations

import importlib.util

import pytest

from crl2rt.ops import fuzz, hostile
from crl2rt.protocol import wire

COUNT = 3000  # hostile datagrams per link: a few seconds each, after the roles' start-up
MAX_VERSION = 2**31 - 1


@pytest.fixture(scope="module")
def results() -> dict[str, dict]:
    links = fuzz.LINKS if importlib.util.find_spec("torch") else fuzz.LINKS[:3]  # the cloud trains
    return {r["link"]: r for r in fuzz.run(links, COUNT, seed=1)}


def test_a_forged_header_keeps_a_good_crc():
    data = wire.encode(wire.MsgType.HEARTBEAT, 5, 1.0, b"\x80")
    assert hostile.forge(data) == data
    assert wire.decode(hostile.forge(data, seq=9))[0].seq == 9


@pytest.mark.slow
def test_every_role_ends_on_the_bye_with_exit_0_and_no_traceback(results):
    for name, r in results.items():
        assert (r["exit_code"], r["ended_on_bye"], r["traceback"]) == (0, True, False), (
            name, r["stderr_tail"])


@pytest.mark.slow
def test_every_datagram_sent_to_a_role_is_counted_on_its_link(results):
    for name, r in results.items():
        assert r["sent"] > COUNT
        assert r["received"] + r["rejected"] + r["oversize"] == r["sent"], name
        for peer, beside in r.get("beside", {}).items():
            assert beside["accounted_ok"], (name, peer, beside)


@pytest.mark.slow
def test_most_are_refused_and_the_role_answers_during_and_after(results):
    for name, r in results.items():
        assert r["rejected"] > COUNT // 2, name
        assert r["answers"]["during"] > 0 and r["answers"]["after"] > 0, (name, r["answers"])


@pytest.mark.slow
def test_the_edge_serves_its_plant_before_during_and_after_a_hostile_cloud(results):
    r = results["edge<-cloud"]
    assert min(r["answers"][k] for k in ("before", "during", "after")) > 0, r["answers"]
    assert r["answers"]["after"] >= fuzz.STEPS_UNDER
    assert r["plant"]["failure"] is None


@pytest.mark.slow
def test_extreme_weights_run_and_bad_blobs_and_versions_are_refused(results):
    r = results["edge<-cloud"]
    for i in r["installs"]:
        if i["version"] == 0:  # rows carry 0 before any install: nothing to tell from them
            continue
        assert (i["ran_rows"] > 0) == i["must_take"], i
    assert r["edge_counters"]["rejected_blobs"] >= 2  # the NaN and the other network size
    assert r["edge_weight_version"] == MAX_VERSION
    assert max(int(v) for v in r["versions_run"]) == MAX_VERSION


@pytest.mark.slow
def test_the_edge_takes_hostile_readings_without_sending_a_bad_action(results):
    r = results["edge<-plant"]
    assert set(r["answered"]) == {"ACTION"}  # none the plant would refuse ("ACTION_invalid")
    assert r["last_step_answered"] == 2**53 - 1  # the last step a SENSOR may carry
    assert r["edge_counters"]["resyncs"] > 0 and r["edge_counters"]["bad_sensor"] > 0
