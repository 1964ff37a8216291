"""FlatLion steps a network to exactly the weights lion-pytorch's Lion gives, and its state is
the library's (a state dict from one loads into the other, both ways)."""

from __future__ import annotations

import copy

import pytest

torch = pytest.importorskip("torch")
from lion_pytorch import Lion  # noqa: E402

from crl2rt.cloud.lion import ALIGN, FlatLion  # noqa: E402


def _net():
    torch.manual_seed(0)
    return torch.nn.Sequential(torch.nn.Linear(12, 32), torch.nn.Tanh(), torch.nn.Linear(32, 16),
                               torch.nn.Tanh(), torch.nn.Linear(16, 1))


@pytest.mark.parametrize("weight_decay", [0.0, 0.01])
def test_flat_lion_gives_the_same_weights_to_the_bit(weight_decay):
    a = _net()
    b = copy.deepcopy(a)
    opt_a = Lion(a.parameters(), lr=1e-3, betas=(0.9, 0.99), weight_decay=weight_decay)
    opt_b = FlatLion(b.parameters(), lr=1e-3, betas=(0.9, 0.99), weight_decay=weight_decay)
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
    # the same state: the library's optimiser resumes from FlatLion's and stays equal
    opt_c = Lion(b.parameters(), lr=1e-3, betas=(0.9, 0.99), weight_decay=weight_decay)
    opt_c.load_state_dict(opt_b.state_dict())
    for opt, net in ((opt_a, a), (opt_c, b)):
        opt.zero_grad()
        net(x).pow(2).mean().backward()
        opt.step()
    for pa, pb in zip(a.parameters(), b.parameters(), strict=True):
        assert torch.equal(pa, pb)


def test_parameters_live_in_the_flat_buffer_and_state_loads_into_it():
    net = _net()
    opt = FlatLion(net.parameters(), lr=1e-3)
    for p in net.parameters():  # views, each 64-byte aligned, its gradient a view too
        assert p.untyped_storage().data_ptr() == opt.flat.untyped_storage().data_ptr()
        assert (p.data_ptr() - opt.flat.data_ptr()) % (4 * ALIGN) == 0
        assert p.grad.untyped_storage().data_ptr() == opt.flat_grad.untyped_storage().data_ptr()
    # a library state dict (as in checkpoints from before FlatLion) loads into the flat moments
    lib_net = copy.deepcopy(_net())
    lib = Lion(lib_net.parameters(), lr=1e-3)
    lib_net(torch.ones(3, 12)).sum().backward()
    lib.step()
    opt.load_state_dict(lib.state_dict())
    expected = torch.cat([lib.state[p]["exp_avg"].flatten() for p in lib_net.parameters()])
    got = torch.cat([opt.state[p]["exp_avg"].flatten() for p in net.parameters()])
    assert torch.equal(got, expected) and torch.count_nonzero(expected) > 0
    assert torch.equal(torch.cat([v.flatten() for v in opt._views(opt.flat_avg)]), expected)
    opt.zero_grad()
    assert all(p.grad is not None and not p.grad.any() for p in net.parameters())
