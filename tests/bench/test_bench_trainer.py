"""``crl2rt bench trainer``'s matrix floor: the update's products, counted from the networks."""

from __future__ import annotations

import pytest

torch = pytest.importorskip("torch")

from crl2rt.bench.trainer import matmul_floor  # noqa: E402
from crl2rt.cloud.learner import Learner  # noqa: E402


def test_the_floor_has_every_product_of_the_update(cfg):
    # critic (7 layers) at 512: 2 x 7 forward, 7 dW, 6 dx; at 16: 3 actor + 7 critic forward,
    # 7 critic dx (down to the action), 3 actor dW, 2 actor dx
    run, products = matmul_floor(Learner(cfg, "cpu"))
    assert products == 14 + 7 + 6 + 3 + 7 + 7 + 3 + 2
    run()
    small = cfg.replace(**{"network.critic_hidden": [32], "network.actor_hidden": [8]})
    assert matmul_floor(Learner(small, "cpu"))[1] == 4 + 2 + 1 + 2 + 2 + 2 + 2 + 1
