"""Latency budget of the edge's per-reading path, asserted with wide margins (precise figures:
``crl2rt bench edge``).

The paper's slowest cycle is 395 µs; the path (bytes in to bytes out through the edge's role
core) measures 40-300 µs median on this machine, depending on the day. These checks only catch
an order-of-magnitude regression on a noisy shared machine.
"""

from __future__ import annotations

import numpy as np
import pytest

from crl2rt.bench import edge

pytestmark = pytest.mark.latency


@pytest.fixture(scope="module")
def report():
    return edge.run(steps=6000, infer_calls=3000)


def test_edge_path_median_is_under_the_papers_slowest_cycle(report):
    assert report["total_median_us"] < 400.0
    readings = report["stages"]["total"]["count"]
    assert readings == 6000
    c = report["counters"]  # (damage resets restart the schedule: the split is not exact)
    assert c["classical"] + c["actor"] + c["shielded"] + c["fallbacks"] == readings
    assert c["actor"] > 2500


def test_numpy_actor_is_faster_than_eager_torch_on_the_same_weights(report):
    pytest.importorskip("torch")
    assert report["numpy_infer_us"] < report["torch_infer_us"]


def test_numpy_and_torch_actors_agree(cfg):
    torch = pytest.importorskip("torch")  # noqa: F841 - the baseline needs it
    from crl2rt.control.actor import NumpyActor, decode_blob, encode_blob, xavier_weights

    shape = cfg.network.actor_shape(cfg.task.state_dim)
    weights = decode_blob(encode_blob(*xavier_weights(shape, 5)), shape)
    states = np.random.default_rng(1).uniform(-2, 2, (200, cfg.task.state_dim))
    a, b = np.zeros(4), np.zeros(4)
    numpy_actor, torch_actor = NumpyActor(shape), edge.TorchActor(weights)
    for s in states:
        assert np.allclose(numpy_actor.infer(weights, s, a), torch_actor.infer(weights, s, b),
                           atol=1e-6)
