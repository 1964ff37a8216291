"""Lion with every parameter of a group updated by one foreach call per operation.

lion-pytorch's ``Lion`` updates one parameter at a time (seven ops each, from Python), which
took 0.44 ms of a 6.2 ms learner update on this CPU; these are the same operations, in the
same order and rounding, over the whole list at once (0.25 ms), so the weights come out equal
to the bit (tests/cloud/test_lion.py). lion-pytorch's own ``foreach.Lion`` is not used because
it computes the two moving averages with ``lerp``, which rounds differently: every measured
run in docs/ would then no longer be reproducible by its command. The state (``exp_avg`` per
parameter) is the library's, so checkpoints load either way.
"""

from __future__ import annotations

import torch
from lion_pytorch import Lion


class ForeachLion(Lion):
    """lion-pytorch's Lion (its arguments and state), stepped with foreach ops."""

    @torch.no_grad()
    def step(self, closure=None):
        loss = None
        if closure is not None:
            with torch.enable_grad():
                loss = closure()
        for group in self.param_groups:
            params = [p for p in group["params"] if p.grad is not None]
            if not params:
                continue
            lr, wd, (beta1, beta2) = group["lr"], group["weight_decay"], group["betas"]
            if self.decoupled_wd:
                wd /= self._init_lr
            grads, exp_avgs = [p.grad for p in params], []
            for p in params:
                state = self.state[p]
                if len(state) == 0:
                    state["exp_avg"] = torch.zeros_like(p)
                exp_avgs.append(state["exp_avg"])
            torch._foreach_mul_(params, 1.0 - lr * wd)  # weight decay
            update = torch._foreach_mul(exp_avgs, beta1)  # sign(beta1 m + (1 - beta1) g)
            torch._foreach_add_(update, grads, alpha=1.0 - beta1)
            torch._foreach_sign_(update)
            torch._foreach_add_(params, update, alpha=-lr)
            torch._foreach_mul_(exp_avgs, beta2)  # m <- beta2 m + (1 - beta2) g
            torch._foreach_add_(exp_avgs, grads, alpha=1.0 - beta2)
        return loss
