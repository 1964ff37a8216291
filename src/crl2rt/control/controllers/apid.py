"""Adaptive PID: the PID core with gains adapted by the MIT rule (paper Table 3).

MIT rule, continuous-time, per wing: with J = E^2 / 2 and a plant of positive input gain,
dk_j/dt = gamma * E * du/dk_j, i.e. kp += gamma E E dt, ki += gamma E I dt, kd += gamma E dE/dt dt,
gamma = ``learning_rate`` (5e-6). Gains stay in [0, gain_max_factor x initial]. Initial gains
are 20 % above the PID's, as the paper sets them.
"""

from __future__ import annotations

import numpy as np

from crl2rt.config import APIDConfig
from crl2rt.control.controllers import kernels as k
from crl2rt.control.controllers.base import Controller, PIDCore


class AdaptivePID(Controller):
    """PID whose gains follow the MIT rule."""

    name = "apid"

    def __init__(self, cfg: APIDConfig) -> None:
        self.core = PIDCore(cfg.kp, cfg.ki, cfg.kd, cfg.integral_limit)
        self.rate = cfg.learning_rate
        self.max_factor = cfg.gain_max_factor
        self.adapted = (self.core.state[: 3],)  # kp, ki, kd (a view)

    def reset(self) -> None:
        self.core.reset()

    def act(self, reference: np.ndarray, reference_next: np.ndarray, phi: np.ndarray,
            dt: float, out: np.ndarray) -> np.ndarray:
        c = self.core
        k.clamp_action(c.update(reference, phi, dt), out)
        k.mit_rule(c.state, c.gains0, self.rate * dt, self.max_factor)
        return out
