"""The learner's update against a reference: the update as it was written with autograd and
lion-pytorch's Lion (per parameter), kept here verbatim. After 100 updates on the same rows every
weight, and every Lion moment, must agree to 1e-6 (they agree to the bit: Lion steps by a sign,
so one flipped rounding would already move a weight by the learning rate)."""

from __future__ import annotations

import numpy as np
import pytest

torch = pytest.importorskip("torch")
from lion_pytorch import Lion  # noqa: E402

from crl2rt.cloud.learner import Learner, actor_lr  # noqa: E402
from crl2rt.cloud.networks import build_actor, build_critic  # noqa: E402
from crl2rt.protocol import rows as tr  # noqa: E402


class ReferenceUpdate:
    """The SARSA critic and actor update (Eq. 41-44) with autograd, and its replay ring."""

    def __init__(self, cfg, seed: int) -> None:
        lc = cfg.learner
        torch.manual_seed(seed)  # as the learner: actor first, then critic
        self.actor, self.critic = build_actor(cfg), build_critic(cfg)
        kw = {"betas": tuple(lc.lion_betas), "weight_decay": lc.weight_decay}
        self.actor_opt = Lion(self.actor.parameters(), lr=actor_lr(cfg), **kw)
        self.critic_opt = Lion(self.critic.parameters(), lr=lc.critic_lr, **kw)
        self.lc, self.lr, self.layout = lc, actor_lr(cfg), tr.TransitionLayout(cfg.task.state_dim)
        self.ring = torch.zeros((lc.replay_size, 2, self.layout.width))
        self.size = self.head = self.rows = 0
        self.prev = None
        self.generator = torch.Generator().manual_seed(seed)

    def observe(self, row: np.ndarray) -> None:
        self.rows += 1
        prev, self.prev = self.prev, row.copy()
        if prev is None or row[tr.STEP] != prev[tr.STEP] + 1 or prev[tr.DAMAGE]:
            return
        self.ring[self.head] = torch.from_numpy(np.stack((prev, row)).astype(np.float32))
        self.head = (self.head + 1) % self.lc.replay_size
        self.size = min(self.size + 1, self.lc.replay_size)

    def sample(self, batch: int) -> dict[str, torch.Tensor]:
        idx = torch.randint(0, self.size, (batch,), generator=self.generator)
        rows = torch.index_select(self.ring, 0, idx)
        now, nxt, s, a = rows[:, 0], rows[:, 1], self.layout.state, self.layout.action
        return {"s": now[:, s], "a": now[:, a], "r": nxt[:, tr.COST], "s2": nxt[:, s],
                "a2": nxt[:, a], "done": nxt[:, tr.DAMAGE]}

    def update(self) -> None:
        lc = self.lc
        b = self.sample(lc.critic_batch)
        with torch.no_grad():
            q_next = self.critic(torch.cat((b["s2"], b["a2"]), 1)).squeeze(1)
            target = b["r"] + lc.gamma * (1.0 - b["done"]) * q_next
        q = self.critic(torch.cat((b["s"], b["a"]), 1)).squeeze(1)
        critic_loss = torch.mean((q - target) ** 2)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        s = b["s"][: lc.actor_batch]
        actor_loss = self.critic(torch.cat((s, self.actor(s)), 1)).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        self.losses = (critic_loss.item(), actor_loss.item())


def _rows(layout, n: int, seed: int = 0) -> np.ndarray:
    """n rows of one life with damage now and then (a chain break) and plausible values."""
    rng = np.random.default_rng(seed)
    rows = np.zeros((n, layout.width))
    rows[:, tr.STEP] = np.arange(n)
    rows[:, tr.COST] = rng.exponential(0.2, n)
    rows[:, tr.DAMAGE] = rng.random(n) < 0.01
    rows[:, layout.state] = rng.normal(0.0, 1.0, (n, layout.state.stop - layout.state.start))
    rows[:, layout.action] = rng.uniform(-1.0, 1.0, (n, 4))
    return rows


def _flat(tensors) -> torch.Tensor:
    return torch.cat([t.detach().flatten() for t in tensors])


def _moments(*opts) -> torch.Tensor:
    return _flat(opt.state[p]["exp_avg"] for opt in opts for p in opt.param_groups[0]["params"])


CASES = {
    "default": {},
    # relu critic, linear actor output, batches not powers of two, the ring wrapping, weight
    # decay: every branch of the update
    "variants": {"network.critic_activation": "relu", "network.actor_output": "linear",
                 "learner.critic_batch": 300, "learner.actor_batch": 10, "learner.replay_size": 150,
                 "learner.weight_decay": 0.01,
                 "learner.critic_lr": 1e-3, "learner.actor_lr": 1e-4},
}


@pytest.mark.parametrize("case", CASES)
def test_100_updates_equal_the_autograd_reference(cfg, case):
    c = cfg.replace(**{"composer.enabled": False, **CASES[case]})
    learner, ref = Learner(c, "cpu", seed=3), ReferenceUpdate(c, seed=3)
    before = _flat([*ref.actor.parameters(), *ref.critic.parameters()])
    rows = _rows(learner.replay.layout, c.learner.replay_size + 200)
    for row in rows:
        learner.observe(row)
        ref.observe(row)
    for _ in range(100):
        assert learner.update()
        ref.update()
    theta = _flat([*learner.actor.parameters(), *learner.critic.parameters()])
    theta_ref = _flat([*ref.actor.parameters(), *ref.critic.parameters()])
    assert (theta_ref - before).abs().max() > 1e-3  # the reference did learn
    assert (theta - theta_ref).abs().max() <= 1e-6
    moments = _moments(learner.actor_opt, learner.critic_opt)
    assert (moments - _moments(ref.actor_opt, ref.critic_opt)).abs().max() <= 1e-6
    assert learner.actor_opt.param_groups[0]["lr"] == ref.actor_opt.param_groups[0]["lr"]
    np.testing.assert_allclose(learner.losses(), ref.losses, rtol=1e-6)
