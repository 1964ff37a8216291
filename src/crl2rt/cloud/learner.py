"""The learner: SARSA critic + deterministic actor on torch with Lion, fed by transition rows.

Per ``update()``: one critic step on a batch of ``critic_batch`` (512) tuples with the SARSA
target (Eq. 41-42: delta = r + gamma Q(s', a') - Q(s, a), a' the action actually taken next,
no bootstrap past a damage), then one actor step on ``actor_batch`` (16) states minimising
Q(s, mu(s)) (Eq. 44: cost minimised). Updates start once ``start_step`` (10) tuples exist.
``observe(row)`` takes every edge transition; every ``segment_steps`` rows the policy composer
(Alg. 2) decides the actor weights the next segment starts from, judging the segment by its
cost divided by the level of its reference (the cost of not tracking at all, lambda sum |r_k|
over the segment) to the power p, 1 or fitted online (``composer.level_rule``,
cloud/difficulty.py), so that the random amplitude schedule does not decide which segment looks
better. Every
``abort_check_fraction`` of a segment it may also end the segment early (the composer's abort).
It also sums, row by row, the weights it last exported (taken as what the edge ran), so that
the composer can keep their mean over the segment (``composer.best_weights: mean``).
``export()`` gives the actor as an edge weight blob with a new version number. The actor's rate
is ``actor_lr`` times ``actor_lr_scale`` of the controller in the loop (``edge.controller``).
Sans-IO: rows in, blobs out; no clock.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch.nn.utils import parameters_to_vector, vector_to_parameters

from crl2rt.cloud.composer import PolicyComposer
from crl2rt.cloud.difficulty import LevelExponent, RowLevel
from crl2rt.cloud.lion import ForeachLion
from crl2rt.cloud.networks import build_actor, build_critic, export_actor
from crl2rt.cloud.replay import ReplayBuffer
from crl2rt.config import Config
from crl2rt.errors import ConfigError
from crl2rt.paper import CONTROLLERS
from crl2rt.protocol import rows as tr


def resolve_device(name: str) -> torch.device:
    """auto -> cuda when available, else cpu; cuda without a GPU is a clear error."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("learner.device", name, "no CUDA device is available; use cpu or auto")
    return torch.device(name)


def actor_lr(cfg: Config) -> float:
    """The actor's learning rate with the controller the edge runs (``edge.controller``)."""
    return cfg.learner.actor_lr * cfg.learner.actor_lr_scale[CONTROLLERS.index(cfg.edge.controller)]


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
        self.actor_opt = ForeachLion(self.actor.parameters(), lr=self.actor_lr,
                                     betas=tuple(lc.lion_betas), weight_decay=lc.weight_decay)
        self.critic_opt = ForeachLion(self.critic.parameters(), lr=lc.critic_lr,
                                      betas=tuple(lc.lion_betas), weight_decay=lc.weight_decay)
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
        self.version = 0
        self.last_losses = (float("nan"), float("nan"))

    # -- data -------------------------------------------------------------------------------
    def observe(self, row: np.ndarray) -> None:
        """One edge transition row (protocol/rows.py); runs the composer at segment ends."""
        c = self.counters
        if self.replay.observe(row):
            c.tuples += 1
        cc = self.cfg.composer
        n = c.segment_rows
        self.segment_costs[n] = cost = row[tr.COST]
        # the cost of not tracking at all, lambda sum |r_k|, from the commands in the state
        self.segment_levels[n] = level = self.row_level(row)
        if self.level_fit is not None:
            self.level_fit.add(cost, level)
        c.rows += 1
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
    def update(self) -> bool:
        """One critic and one actor step; False (nothing done) until enough tuples exist."""
        if not self.ready:
            return False
        lc = self.cfg.learner
        b = self.replay.sample(lc.critic_batch)
        with torch.no_grad():
            q_next = self.critic(torch.cat((b["s2"], b["a2"]), 1)).squeeze(1)
            target = b["r"] + self.gamma * (1.0 - b["done"]) * q_next
        q = self.critic(torch.cat((b["s"], b["a"]), 1)).squeeze(1)
        critic_loss = torch.mean((q - target) ** 2)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()

        if lc.actor_lr_half_life_steps:  # annealed with the edge's ε_TICP, on the same clock
            lr = self.actor_lr * 0.5 ** (self.counters.rows / lc.actor_lr_half_life_steps)
            for group in self.actor_opt.param_groups:
                group["lr"] = lr
        s = b["s"][: lc.actor_batch]
        actor_loss = self.critic(torch.cat((s, self.actor(s)), 1)).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        self.counters.updates += 1
        self._losses = (critic_loss.detach(), actor_loss.detach())
        return True

    def losses(self) -> tuple[float, float]:
        """Critic and actor losses of the last update (syncs the device: not per step)."""
        if self.counters.updates == 0:
            return self.last_losses
        return float(self._losses[0]), float(self._losses[1])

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
        vec = torch.as_tensor(theta, dtype=torch.float32, device=self.device)
        with torch.no_grad():
            vector_to_parameters(vec, self.actor.parameters())

    def act(self, state: np.ndarray) -> np.ndarray:
        """mu(state) in torch (the parity reference for the edge's NumPy actor)."""
        with torch.no_grad():
            x = torch.as_tensor(state, dtype=torch.float32, device=self.device)
            return self.actor(x).cpu().numpy().astype(np.float64)
