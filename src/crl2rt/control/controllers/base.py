"""The classical controller interface and the PID core that PID, APID and MRAC share.

A controller maps (reference now, reference next step, measured flap angles, dt) to four
actions in [-1, 1], written into a caller buffer. ``dt`` is the time since the controller's
previous call (2 dt when it acts every other step). ``observe`` tells it the action that was
actually applied (by it or by another controller), for those that learn a plant model.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import ClassVar

import numpy as np

N_WINGS = 4


def clamp_into(values: np.ndarray, out: np.ndarray, limit: float = 1.0) -> np.ndarray:
    """Clamp to [-limit, limit] into ``out``; a NaN becomes 0 (never passed on)."""
    np.clip(values, -limit, limit, out=out)
    np.nan_to_num(out, copy=False, nan=0.0)
    return out


class Controller(ABC):
    """Base class of the classical controllers (one file each, see ``registry``)."""

    name: ClassVar[str]

    @abstractmethod
    def reset(self) -> None:
        """Forget all state (integrators, adapted gains, models)."""

    @abstractmethod
    def act(self, reference: np.ndarray, reference_next: np.ndarray, phi: np.ndarray,
            dt: float, out: np.ndarray) -> np.ndarray:
        """Write the action for this step into ``out`` and return it."""

    def observe(self, applied: np.ndarray) -> None:  # noqa: B027 - optional hook
        """The action actually applied this step (default: ignored)."""


class PIDCore:
    """Per-wing PID on E = reference - phi with output clamp and anti-windup.

    u = kp E + ki I + kd dE/dt, I = integral of E dt clamped to +-integral_limit. Anti-windup by
    conditional integration: while the unclamped output is saturated in the direction of E,
    the integral is frozen. The derivative is zero on the first call after reset.
    """

    def __init__(self, kp: float, ki: float, kd: float, integral_limit: float) -> None:
        self.kp0, self.ki0, self.kd0 = kp, ki, kd
        self.kp = np.full(N_WINGS, kp)
        self.ki = np.full(N_WINGS, ki)
        self.kd = np.full(N_WINGS, kd)
        self.integral_limit = integral_limit
        self.error = np.zeros(N_WINGS)
        self.integral = np.zeros(N_WINGS)
        self.derivative = np.zeros(N_WINGS)
        self._prev_error = np.zeros(N_WINGS)
        self._trial = np.zeros(N_WINGS)
        self._raw = np.zeros(N_WINGS)
        self._first = True

    def reset(self) -> None:
        self.kp[:], self.ki[:], self.kd[:] = self.kp0, self.ki0, self.kd0
        self.integral[:] = 0.0
        self.derivative[:] = 0.0
        self._prev_error[:] = 0.0
        self._first = True

    def update(self, reference: np.ndarray, phi: np.ndarray, dt: float) -> np.ndarray:
        """Advance the PID state by one call; returns the unclamped output (a buffer)."""
        e = np.subtract(reference, phi, out=self.error)
        if self._first:
            self.derivative[:] = 0.0
            self._first = False
        else:
            np.subtract(e, self._prev_error, out=self.derivative)
            self.derivative /= dt
        self._prev_error[:] = e
        trial = self._trial
        np.multiply(e, dt, out=trial)
        trial += self.integral
        np.clip(trial, -self.integral_limit, self.integral_limit, out=trial)
        raw = self._raw
        self._output(trial, raw)
        for i in range(N_WINGS):  # conditional integration (anti-windup)
            if abs(raw[i]) > 1.0 and raw[i] * e[i] > 0.0:
                trial[i] = self.integral[i]
        self.integral[:] = trial
        return self._output(self.integral, raw)

    def _output(self, integral: np.ndarray, out: np.ndarray) -> np.ndarray:
        np.multiply(self.kp, self.error, out=out)
        out += self.ki * integral
        out += self.kd * self.derivative
        return out
