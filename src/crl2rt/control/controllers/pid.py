"""PID with the paper's Table 2 gains (KP 0.48, KI 2e-5, KD 7e-4; error in rad)."""

from __future__ import annotations

import numpy as np

from crl2rt.config import PIDConfig
from crl2rt.control.controllers import kernels as k
from crl2rt.control.controllers.base import Controller, PIDCore


class PID(Controller):
    """Fixed-gain PID per wing, output clamped to [-1, 1], anti-windup."""

    name = "pid"

    def __init__(self, cfg: PIDConfig) -> None:
        self.core = PIDCore(cfg.kp, cfg.ki, cfg.kd, cfg.integral_limit)

    def reset(self) -> None:
        self.core.reset()

    def act(self, reference: np.ndarray, reference_next: np.ndarray, phi: np.ndarray,
            dt: float, out: np.ndarray) -> np.ndarray:
        k.clamp_action(self.core.update(reference, phi, dt), out)
        return out
