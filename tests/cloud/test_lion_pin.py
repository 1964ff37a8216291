"""Our Lion subclasses in cloud/lion.py rely on lion-pytorch's internals (its ``Lion`` arguments,
``decoupled_wd``, ``_init_lr``, the ``exp_avg`` state) and on torch's in-place ops: the version
installed is the one pinned in pyproject.toml, and each subclass steps random parameters to the
library's weights and moments to the bit, so an upgrade that changes either fails here first."""

from __future__ import annotations

import inspect
import re
from importlib import metadata
from pathlib import Path

import pytest

torch = pytest.importorskip("torch")
from lion_pytorch import Lion  # noqa: E402

from crl2rt.cloud import lion as ours  # noqa: E402

PYPROJECT = Path(__file__).resolve().parents[2] / "pyproject.toml"
SUBCLASSES = [c for _, c in inspect.getmembers(ours, inspect.isclass)
              if issubclass(c, Lion) and c is not Lion and c.__module__ == ours.__name__]


def test_the_installed_lion_pytorch_is_the_pinned_version():
    if not PYPROJECT.exists():
        pytest.skip("no pyproject.toml beside the tests (an installed copy)")
    pin = re.search(r'"lion-pytorch==([^"]+)"', PYPROJECT.read_text())
    assert pin, "pyproject.toml must pin lion-pytorch exactly (lion-pytorch==X.Y.Z)"
    assert metadata.version("lion-pytorch") == pin.group(1), (
        "cloud/lion.py was checked against the pinned lion-pytorch; run this file against the "
        "new version before moving the pin")


def _params(seed: int) -> list:
    g = torch.Generator().manual_seed(seed)
    shapes = [(32, 80), (32,), (7, 3), (7,), (1, 5)]  # an actor's layers, and sizes that need padding
    return [torch.nn.Parameter(torch.randn(s, generator=g)) for s in shapes]


def _step_both(cls, kwargs: dict, steps: int = 12):
    """The same random-gradient steps through the library's Lion and ``cls``."""
    theirs, mine = _params(0), _params(0)
    opts = Lion(theirs, **kwargs), cls(mine, **kwargs)
    g = torch.Generator().manual_seed(1)
    for _ in range(steps):
        upstream = [torch.randn(p.shape, generator=g) for p in theirs]
        for params, opt in zip((theirs, mine), opts, strict=True):
            opt.zero_grad()
            sum((w * p + 0.5 * p * p).sum() for w, p in zip(upstream, params, strict=True)).backward()
            opt.step()
    return theirs, mine, opts


@pytest.mark.parametrize("cls", SUBCLASSES, ids=lambda c: c.__name__)
@pytest.mark.parametrize("kwargs", [{"lr": 1e-3}, {"lr": 3e-4, "betas": (0.95, 0.98), "weight_decay": 0.1},
                                    {"lr": 1e-3, "weight_decay": 1e-4, "decoupled_weight_decay": True}],
                         ids=["plain", "weight-decay", "decoupled"])
def test_each_subclass_steps_to_the_librarys_weights_and_moments_to_the_bit(cls, kwargs):
    theirs, mine, (opt_theirs, opt_mine) = _step_both(cls, kwargs)
    assert not torch.equal(theirs[0], _params(0)[0])  # the steps moved the weights
    for a, b in zip(theirs, mine, strict=True):
        assert torch.equal(a, b)
        assert torch.equal(opt_theirs.state[a]["exp_avg"], opt_mine.state[b]["exp_avg"])


def test_there_is_a_subclass_to_check():
    assert SUBCLASSES, "cloud/lion.py defines no subclass of lion_pytorch.Lion"
