"""The classical controller interface and the PID core that PID, APID and MRAC share.

A controller maps (reference now, reference next step, measured flap angles, dt) to four
actions in [-1, 1], written into a caller buffer. ``dt`` is the time since the controller's
previous call (2 dt when it acts every other step). Every step, whichever controller acts,
the loop calls ``measure(phi)`` before choosing the action and ``observe(applied)`` after, so
model-learning controllers (MRAC) keep identifying the plant on the steps they do not act.
The per-step arithmetic lives in numba kernels (``kernels.py``); nothing here allocates.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

from crl2rt.control.controllers import kernels as k

N_WINGS = k.N_WINGS


def clamp_into(values: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Clamp to [-1, 1] into ``out``; a NaN becomes 0 (never passed on)."""
    k.clamp_action(values, out)
    return out


class Controller(ABC):
    """Base class of the classical controllers (one file each, see ``registry``)."""

    name: ClassVar[str]
    # the arrays of what the controller has adapted over the life (a model, gains), which the
    # edge restores when it returns to the controller alone after condemned weights (node.py)
    adapted: tuple[np.ndarray, ...] = ()

    @abstractmethod
    def reset(self) -> None:
        """Forget all state (integrators, adapted gains, models)."""

    @abstractmethod
    def act(self, reference: np.ndarray, reference_next: np.ndarray, phi: np.ndarray,
            dt: float, out: np.ndarray) -> np.ndarray:
        """Write the action for this step into ``out`` and return it."""

    def measure(self, phi: np.ndarray) -> None:  # noqa: B027 - optional hook
        """This step's flap angles, every step, before any controller acts (default: ignored)."""

    def observe(self, applied: np.ndarray) -> None:  # noqa: B027 - optional hook
        """The action actually applied this step, by any controller (default: ignored)."""


class PIDCore:
    """Per-wing PID on E = reference - phi with anti-windup, state in one (7, 4) array.

    u = kp E + ki I + kd dE/dt, I = integral of E dt clamped to +-integral_limit. Anti-windup by
    conditional integration: while the unclamped output is saturated in the direction of E,
    the integral is frozen. The derivative is zero on the first call after reset.
    """

    def __init__(self, kp: float, ki: float, kd: float, integral_limit: float) -> None:
        self.gains0 = np.array([kp, ki, kd], dtype=np.float64)
        self.state = np.zeros((k.PID_ROWS, N_WINGS))
        self.integral_limit = float(integral_limit)
        self.raw = np.zeros(N_WINGS)
        self._first = True
        self.reset()

    @property
    def kp(self) -> np.ndarray:
        return self.state[k.KP]

    @property
    def ki(self) -> np.ndarray:
        return self.state[k.KI]

    @property
    def kd(self) -> np.ndarray:
        return self.state[k.KD]

    @property
    def integral(self) -> np.ndarray:
        return self.state[k.INTEGRAL]

    @property
    def error(self) -> np.ndarray:
        return self.state[k.ERROR]

    def reset(self) -> None:
        self.state[:] = 0.0
        self.state[: 3] = self.gains0[:, None]
        self._first = True

    def update(self, reference: np.ndarray, phi: np.ndarray, dt: float) -> np.ndarray:
        """Advance the PID state by one call; returns the unclamped output (a buffer)."""
        k.pid_update(self.state, self.integral_limit, self._first, reference, phi, dt, self.raw)
        self._first = False
        return self.raw
