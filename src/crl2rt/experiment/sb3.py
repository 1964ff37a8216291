"""Off-the-shelf RL on the same task: TD3 and SAC from stable-baselines3 (the ``rl`` extra).

The agent learns on ``TandemWingEnv`` (the same plant, CPG, state of Eq. 76 and cost of
Eq. 17 as CRL2RT) as one single life of ``steps`` control steps: the environment is used
without a time limit, so an episode ends only at a damage event, which is counted and the
life restarts. Hyper-parameters are stable-baselines3's defaults (TD3 with Gaussian action
noise σ = 0.1, its documented usage), CPU, one thread; the update budget is CRL2RT's: one
gradient step every 1 / ``runner.updates_per_step`` environment steps (every step by default).
"""

from __future__ import annotations

import numpy as np

from crl2rt.config import Config
from crl2rt.extras import require_extras


def run_sb3(agent: str, cfg: Config, steps: int, seed: int, progress=None):
    """Train ``agent`` (td3 or sac) for ``steps`` steps; (per-step cost, damage events, updates)."""
    require_extras("a TD3/SAC cell", "cloud", "rl")
    import torch
    from stable_baselines3 import SAC, TD3
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise

    from crl2rt.plant.env import TandemWingEnv

    torch.set_num_threads(1)
    env = TandemWingEnv(config=cfg)
    costs = np.zeros(steps)
    damage = [0]

    class Record(BaseCallback):
        def _on_step(self) -> bool:
            i = self.num_timesteps - 1
            if i < steps:
                info = self.locals["infos"][0]
                costs[i] = info["cost"]
                damage[0] += bool(info["damage"])
            if progress is not None and self.num_timesteps % 1000 == 0:
                progress(1000)
            return True

    every = max(1, round(1.0 / cfg.runner.updates_per_step)) if cfg.runner.updates_per_step else steps
    kwargs = {"seed": seed, "device": "cpu", "verbose": 0, "train_freq": every}
    if agent == "td3":
        model = TD3("MlpPolicy", env, action_noise=NormalActionNoise(np.zeros(4), 0.1 * np.ones(4)),
                    **kwargs)
    elif agent == "sac":
        model = SAC("MlpPolicy", env, **kwargs)
    else:
        raise ValueError(f"agent must be td3 or sac, got {agent!r}")
    model.learn(total_timesteps=steps, callback=Record())
    updates = int(getattr(model, "_n_updates", 0))
    return costs, damage[0], updates
