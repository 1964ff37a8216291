"""Lion over one flat buffer: a network's parameters, gradients and moments each in one tensor.

lion-pytorch's ``Lion`` updates one parameter at a time (seven ops each, from Python); a
foreach version still paid a Python scalar per tensor and op (about 1 ms of a learner update
on this CPU). ``FlatLion`` moves the parameters of its one group into a flat buffer (each
parameter a view, its offset aligned to 64 bytes, the alignment of a tensor of its own), keeps
their gradients and the moving averages as views of two more, and steps all of them with six
ops. These are the library's operations in its order and rounding (elementwise, so the layout
does not change a bit: tests/cloud/test_lion.py checks the weights to the bit). lion-pytorch's
own ``foreach.Lion`` is not used because it computes the moving averages with ``lerp``, which
rounds differently: every measured run in docs/ would then no longer be reproducible by its
command. The state (``exp_avg`` per parameter) is the library's, so checkpoints load either way.

The parameters must not be rebound afterwards (``p.data = ...``, ``vector_to_parameters``):
copy into them instead. ``zero_grad`` zeroes the flat gradient in place (the views stay).
``step`` is called without torch.optim's per-call wrapper (a profiler label and the global
and per-optimiser step hooks, none used here), which cost as much as the six ops themselves.
"""

from __future__ import annotations

import torch
from lion_pytorch import Lion

ALIGN = 16  # floats: 64 bytes, as torch's CPU allocator aligns a tensor


class FlatLion(Lion):
    """lion-pytorch's Lion (its arguments and state) with its parameters in one flat buffer."""

    def __init__(self, params, **kwargs) -> None:
        super().__init__(params, **kwargs)
        if len(self.param_groups) != 1:
            raise ValueError("FlatLion takes one parameter group")
        params = self.param_groups[0]["params"]
        self._slices, end = [], 0
        for p in params:
            self._slices.append((end, p.numel()))
            end += -(-p.numel() // ALIGN) * ALIGN
        like = params[0]
        self.flat = torch.zeros(end, dtype=like.dtype, device=like.device)
        self.flat_grad, self.flat_avg = torch.zeros_like(self.flat), torch.zeros_like(self.flat)
        self._update = torch.empty_like(self.flat)
        with torch.no_grad():
            for p, view in zip(params, self._views(self.flat), strict=True):
                view.copy_(p)
                p.data = view  # the parameter now lives in the flat buffer
        for p, grad in zip(params, self._views(self.flat_grad), strict=True):
            p.grad = grad
        self._bind_state()
        self.step = self._step  # shadows the class's hooked step (see the module docstring)

    def _views(self, flat: torch.Tensor) -> list[torch.Tensor]:
        params = self.param_groups[0]["params"]
        return [flat[o:o + n].view_as(p) for (o, n), p in zip(self._slices, params, strict=True)]

    def _bind_state(self) -> None:
        """Point each parameter's ``exp_avg`` at its view of the flat moments (copied in)."""
        params = self.param_groups[0]["params"]
        for p, avg in zip(params, self._views(self.flat_avg), strict=True):
            state = self.state[p]
            if state.get("exp_avg") is not avg:
                avg.copy_(state["exp_avg"]) if "exp_avg" in state else avg.zero_()
            state["exp_avg"] = avg

    def load_state_dict(self, state_dict: dict) -> None:
        super().load_state_dict(state_dict)
        self._bind_state()

    def zero_grad(self, set_to_none: bool = True) -> None:
        self.flat_grad.zero_()  # in place, whatever set_to_none: the views are the gradients

    def step(self, closure=None):
        return self._step(closure)  # (replaced per instance in __init__)

    @torch.no_grad()
    def _step(self, closure=None):
        loss = None
        if closure is not None:
            with torch.enable_grad():
                loss = closure()
        group = self.param_groups[0]
        lr, wd, (beta1, beta2) = group["lr"], group["weight_decay"], group["betas"]
        if self.decoupled_wd:
            wd /= self._init_lr
        p, g, m, update = self.flat, self.flat_grad, self.flat_avg, self._update
        if wd:  # the library multiplies by 1 - lr wd always; by 1 it changes nothing
            p.mul_(1.0 - lr * wd)
        torch.mul(m, beta1, out=update)  # sign(beta1 m + (1 - beta1) g)
        update.add_(g, alpha=1.0 - beta1).sign_()
        p.add_(update, alpha=-lr)
        m.mul_(beta2).add_(g, alpha=1.0 - beta2)  # m <- beta2 m + (1 - beta2) g
        return loss
