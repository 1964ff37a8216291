"""Tracking cost (Eq. 17) and damage detection, for four wings, allocation-free.

    R = lambda * sum_i |phi_exp,i - phi_i|,   lambda = task.cost_scale (1/(2 pi))

A tracking error beyond ``task.damage_deg`` (90 deg) means the wing hit the support. The
loops are numba-compiled: the edge calls them every step.
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True)
def tracking_cost(reference: np.ndarray, phi: np.ndarray, scale: float) -> float:
    """lambda * sum |E_i| for the four wings."""
    total = 0.0
    for i in range(4):
        total += abs(reference[i] - phi[i])
    return scale * total


def errors_into(reference: np.ndarray, phi: np.ndarray, out: np.ndarray) -> np.ndarray:
    """E_i = phi_exp,i - phi_i written into ``out``."""
    return np.subtract(reference, phi, out=out)


@numba.njit(cache=True)
def is_damage(reference: np.ndarray, phi: np.ndarray, limit_rad: float) -> bool:
    """True if any wing's |E_i| exceeds the limit (or is not finite)."""
    for i in range(4):
        e = abs(reference[i] - phi[i])
        if not e <= limit_rad:  # also catches NaN
            return True
    return False


def damage_limit_rad(damage_deg: float) -> float:
    return math.radians(damage_deg)
