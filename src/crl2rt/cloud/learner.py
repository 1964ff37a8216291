"""The learner: SARSA critic + deterministic actor on torch with Lion, fed by transition rows.

Per ``update()``: one critic step on a batch of ``critic_batch`` (512) tuples with the SARSA
target (Eq. 41-42: delta = r + gamma Q(s', a') - Q(s, a), a' the action actually taken next,
no bootstrap past a damage), then one actor step on ``actor_batch`` (16) states minimising
Q(s, mu(s)) (Eq. 44: cost minimised). Updates start once ``start_step`` (10) tuples exist.
``observe(row)`` takes every edge transition; every ``segment_steps`` rows under the actor
(rows of the classical controller alone, sources 3 and 4, train the critic but are no part of
a segment: no weights ran there; the first row of a guard's hold after a trip, source 4, ends
the segment as failed) the policy composer (Alg. 2) decides the actor weights the
next segment starts from, judging the segment by its cost divided by the level of its
reference (the cost of not tracking at all, lambda sum |r_k| over the segment) to the power p,
1 or fitted online (``composer.level_rule``, cloud/difficulty.py), so that the random
amplitude schedule does not decide which segment looks better. Every
``abort_check_fraction`` of a segment it may also end the segment early (the composer's abort).
It also sums, row by row, the weights it last exported (taken as what the edge ran), so that
the composer can keep their mean over the segment (``composer.best_weights: mean``).
``export()`` gives the actor as an edge weight blob with a new version number.
The gradients are taken by hand, autograd's to the bit (``forward``/``backward`` in
cloud/networks.py), into the flat buffers that ``FlatLion`` (cloud/lion.py) steps.
Sans-IO: rows in, blobs out; no clock.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch.nn.utils import parameters_to_vector

from crl2rt.cloud.composer import PolicyComposer
from crl2rt.cloud.difficulty import LevelExponent, RowLevel
from crl2rt.cloud.lion import FlatLion
from crl2rt.cloud.networks import backward, build_actor, build_critic, export_actor, forward, layers
from crl2rt.cloud.replay import ReplayBuffer
from crl2rt.config import Config
from crl2rt.errors import ConfigError
from crl2rt.protocol import rows as tr


def resolve_device(name: str) -> torch.device:
    """auto -> cuda when available, else cpu; cuda without a GPU is a clear error."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("learner.device", name, "no CUDA device is available; use cpu or auto")
    return torch.device(name)


def actor_lr(cfg: Config) -> float:
    """The actor's learning rate (``learner.actor_lr``)."""
    return cfg.learner.actor_lr


@dataclass
class LearnerCounters:
    rows: int = 0
    tuples: int = 0
    updates: int = 0
    segments: int = 0
    segment_rows: int = 0  # rows into the current segment
    exported: int = 0


class Learner:
    """Actor, critic, optimisers, replay and composer; the cloud's whole learning state."""

    def __init__(self, cfg: Config, device: str | None = None, seed: int | None = None) -> None:
        self.cfg = cfg
        lc = cfg.learner
        self.device = resolve_device(device or lc.device)
        if self.device.type == "cpu":
            torch.set_num_threads(lc.torch_threads)
        self.seed = cfg.seed if seed is None else seed
        torch.manual_seed(self.seed)
        self.actor = build_actor(cfg).to(self.device)
        self.critic = build_critic(cfg).to(self.device)
        self.actor_lr = actor_lr(cfg)
        self.actor_opt = FlatLion(self.actor.parameters(), lr=self.actor_lr,
                                  betas=tuple(lc.lion_betas), weight_decay=lc.weight_decay)
        self.critic_opt = FlatLion(self.critic.parameters(), lr=lc.critic_lr,
                                   betas=tuple(lc.lion_betas), weight_decay=lc.weight_decay)
        self._init_update(lc)
        self.replay = ReplayBuffer(lc.replay_size, cfg.task.state_dim, self.device, self.seed)
        self.gamma = lc.gamma
        self.composer = PolicyComposer(cfg.composer, lc.gamma, self.seed)
        self.composer.begin(self._theta())
        # the weights the edge runs (the last exported), and their row-weighted sum over the
        # segment so far: the composer's ``best_weights: mean``
        self.live_theta = self._theta()
        self.ran_sum = np.zeros_like(self.live_theta)
        self.live_rows = 0
        self.segment_costs = np.zeros(cfg.composer.segment_steps)
        self.segment_levels = np.zeros(cfg.composer.segment_steps)
        self._abort_every = max(1, round(cfg.composer.abort_check_fraction * cfg.composer.segment_steps))
        self.row_level = RowLevel(cfg)
        self.level_fit = LevelExponent.for_config(cfg) if cfg.composer.level_rule == "fit" else None
        self.counters = LearnerCounters()
        self._in_hold = False  # the last row was of a guard's hold after a trip (source 4)
        self.version = 0
        self.last_losses = (float("nan"), float("nan"))

    # -- data -------------------------------------------------------------------------------
    def observe(self, row: np.ndarray) -> None:
        """One edge transition row (protocol/rows.py); runs the composer at segment ends."""
        c = self.counters
        if self.replay.observe(row):
            c.tuples += 1
        c.rows += 1
        source = row[tr.SOURCE]
        held = source == tr.SOURCE_HELD
        if held and not self._in_hold and c.segment_rows >= 2 and self.cfg.composer.enabled:
            # the edge's guard tripped: the weights of this segment failed there
            self._decide(self.composer.trip_segment(*self._segment(c.segment_rows)))
        self._in_hold = held
        if source in tr.ALONE_SOURCES:
            return  # the classical controller alone (the guard's holds and audits): no weights ran
        cc = self.cfg.composer
        n = c.segment_rows
        self.segment_costs[n] = cost = row[tr.COST]
        # the cost of not tracking at all, lambda sum |r_k|, from the commands in the state
        self.segment_levels[n] = level = self.row_level(row)
        if self.level_fit is not None:
            self.level_fit.add(cost, level)
        self.live_rows += 1
        c.segment_rows = n = n + 1
        if not cc.enabled:
            c.segment_rows = n % cc.segment_steps
        elif n == cc.segment_steps:
            self._fold_live()
            costs, level = self._segment(n)
            self._decide(self.composer.end_segment(costs, self._theta(), self.ran_sum / n, level))
        elif n % self._abort_every == 0:
            costs, level = self._segment(n)
            if self.composer.should_abort(costs, level):
                self._decide(self.composer.abort_segment(costs, level))

    def _fold_live(self) -> None:
        """Add the rows run since the last fold, each with the live weights, to the segment's sum."""
        if self.live_rows:
            self.ran_sum += self.live_rows * self.live_theta
            self.live_rows = 0

    def _segment(self, n: int) -> tuple[np.ndarray, float]:
        """The segment's first n costs and their mean level, for the composer (p set first)."""
        if self.level_fit is not None:
            self.composer.level_exponent = self.level_fit.value
        return self.segment_costs[:n], float(self.segment_levels[:n].mean())

    def _decide(self, decision) -> None:
        self._set_theta(decision.theta)
        c = self.counters
        c.segments += 1
        c.segment_rows = 0
        self.ran_sum[:] = 0.0
        self.live_rows = 0

    def branches(self) -> dict[str, int]:
        """How often the composer took each branch (those taken at least once)."""
        return {name: n for name, n in self.composer.counts.items() if n}

    @property
    def ready(self) -> bool:
        return self.replay.size >= self.cfg.learner.start_step

    # -- learning ---------------------------------------------------------------------------
    @torch.inference_mode()
    def update(self) -> bool:
        """One critic and one actor step; False (nothing done) until enough tuples exist."""
        if not self.ready:
            return False
        lc = self.cfg.learner
        b = self.replay.sample(lc.critic_batch)
        self._critic_step(b)
        self._actor_step(b["s"][: lc.actor_batch])
        self.counters.updates += 1
        return True

    def _critic_step(self, b: dict[str, torch.Tensor]) -> None:
        """Lion on mean (Q(s, a) - r - gamma (1 - done) Q(s', a'))^2, the target held fixed."""
        net = self._critic_net
        q_next = forward(net, b["sa2"]).squeeze(1)
        # r + gamma (1 - done) q_next, in the order Python evaluates it (constants 0-dim tensors)
        target = torch.sub(self._one, b["done"]).mul_(self._gamma).mul_(q_next).add_(b["r"])
        inputs: list[torch.Tensor] = []
        q = forward(net, b["sa"], inputs)
        self._td = q.squeeze(1) - target
        backward(net, inputs, q, (self._td * self._dloss_dtd).unsqueeze(1), self._critic_grads)
        self.critic_opt.step()

    def _actor_step(self, s: torch.Tensor) -> None:
        """Lion on mean Q(s, mu(s)) through the critic just stepped (its own gradients unused)."""
        inputs: list[torch.Tensor] = []
        mu = forward(self._actor_net, s, inputs)
        critic_inputs: list[torch.Tensor] = []
        self._q_mu = q = forward(self._critic_net, torch.cat((s, mu), 1), critic_inputs)
        dx = backward(self._critic_net, critic_inputs, q, self._dloss_dq, need_input=True)
        backward(self._actor_net, inputs, mu, dx[:, s.shape[1]:], self._actor_grads)
        self.actor_opt.step()

    def _init_update(self, lc) -> None:
        """The networks as layers, their gradients' views in FlatLion's buffer, and the loss
        gradients autograd would start from: its MeanBackward (1/n) times PowBackward's 2."""
        self._actor_net, self._critic_net = layers(self.actor), layers(self.critic)
        self._actor_grads = [(layer.weight.grad, layer.bias.grad) for layer in self._actor_net]
        self._critic_grads = [(layer.weight.grad, layer.bias.grad) for layer in self._critic_net]
        self._one = one = torch.ones((), device=self.device)
        self._gamma = torch.tensor(lc.gamma, dtype=torch.float32, device=self.device)
        self._dloss_dtd = one.expand(lc.critic_batch) / lc.critic_batch * 2.0
        self._dloss_dq = one.expand(lc.actor_batch, 1) / lc.actor_batch

    def losses(self) -> tuple[float, float]:
        """Critic and actor losses of the last update (syncs the device: not per step)."""
        if self.counters.updates == 0:
            return self.last_losses
        with torch.no_grad():
            return float(torch.mean(self._td ** 2)), float(self._q_mu.mean())

    # -- weights ----------------------------------------------------------------------------
    def export(self) -> tuple[bytes, int]:
        """The actor as an edge blob and its new version number."""
        self.version += 1
        self.counters.exported += 1
        self._fold_live()
        self.live_theta = self._theta()
        return export_actor(self.actor, self.cfg), self.version

    def _theta(self) -> np.ndarray:
        return parameters_to_vector(self.actor.parameters()).detach().cpu().numpy().astype(np.float64)

    def _set_theta(self, theta: np.ndarray) -> None:
        """Copied into the parameters, never rebinding them: they live in FlatLion's buffer."""
        vec = torch.as_tensor(theta, dtype=torch.float32, device=self.device)
        with torch.no_grad():
            n = 0
            for p in self.actor.parameters():
                p.copy_(vec[n:n + p.numel()].view_as(p))
                n += p.numel()

    def act(self, state: np.ndarray) -> np.ndarray:
        """mu(state) in torch (the parity reference for the edge's NumPy actor)."""
        with torch.no_grad():
            x = torch.as_tensor(state, dtype=torch.float32, device=self.device)
            return self.actor(x).cpu().numpy().astype(np.float64)
