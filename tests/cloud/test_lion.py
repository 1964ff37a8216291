"""ForeachLion steps a network to exactly the weights lion-pytorch's Lion gives, and its state
is the library's (a state dict from one loads into the other)."""

from __future__ import annotations

import copy

import pytest

torch = pytest.importorskip("torch")
from lion_pytorch import Lion  # noqa: E402

from crl2rt.cloud.lion import ForeachLion  # noqa: E402


def _net():
    torch.manual_seed(0)
    return torch.nn.Sequential(torch.nn.Linear(12, 32), torch.nn.Tanh(), torch.nn.Linear(32, 16),
                               torch.nn.Tanh(), torch.nn.Linear(16, 1))


@pytest.mark.parametrize("weight_decay", [0.0, 0.01])
def test_foreach_lion_gives_the_same_weights_to_the_bit(weight_decay):
    a = _net()
    b = copy.deepcopy(a)
    opt_a = Lion(a.parameters(), lr=1e-3, betas=(0.9, 0.99), weight_decay=weight_decay)
    opt_b = ForeachLion(b.parameters(), lr=1e-3, betas=(0.9, 0.99), weight_decay=weight_decay)
    x = torch.randn(64, 12, generator=torch.Generator().manual_seed(1))
    for step in range(100):
        for net, opt in ((a, opt_a), (b, opt_b)):
            opt.zero_grad()
            (net(x) - step * 0.01).pow(2).mean().backward()
            opt.step()
    for pa, pb in zip(a.parameters(), b.parameters(), strict=True):
        assert torch.equal(pa, pb)
    assert any(not torch.equal(pa, pb) for pa, pb in zip(a.parameters(), _net().parameters(),
                                                          strict=True))  # it did move
    # the same state: the library's optimiser resumes from ForeachLion's and stays equal
    opt_c = Lion(b.parameters(), lr=1e-3, betas=(0.9, 0.99), weight_decay=weight_decay)
    opt_c.load_state_dict(opt_b.state_dict())
    for opt, net in ((opt_a, a), (opt_c, b)):
        opt.zero_grad()
        net(x).pow(2).mean().backward()
        opt.step()
    for pa, pb in zip(a.parameters(), b.parameters(), strict=True):
        assert torch.equal(pa, pb)
