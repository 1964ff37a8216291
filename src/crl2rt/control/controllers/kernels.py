"""Compiled per-step kernels of the classical controllers (numba, allocation-free).

The controllers keep their state in small float64 arrays and call these kernels once per
step; the Python wrappers in pid.py / apid.py / mrac.py own the interface. One kernel call
costs well under a microsecond, where the same arithmetic as NumPy ufuncs on 4-vectors cost
15-50 µs (measured in the edge benchmark's history: ``crl2rt bench edge``).

PID state rows (``PIDState``): gains KP, KI, KD, then INTEGRAL, PREV_ERROR, ERROR, DERIVATIVE.
"""

from __future__ import annotations

import math

import numba
import numpy as np

KP, KI, KD, INTEGRAL, PREV_ERROR, ERROR, DERIVATIVE = range(7)
PID_ROWS = 7
N_WINGS = 4


@numba.njit(cache=True, fastmath=False)
def pid_update(s: np.ndarray, limit: float, first: bool, reference: np.ndarray, phi: np.ndarray,
               dt: float, raw: np.ndarray) -> None:
    """One PID call per wing with conditional-integration anti-windup; unclamped output in raw."""
    for i in range(N_WINGS):
        e = reference[i] - phi[i]
        d = 0.0 if first else (e - s[PREV_ERROR, i]) / dt
        s[PREV_ERROR, i] = e
        s[ERROR, i] = e
        s[DERIVATIVE, i] = d
        trial = min(limit, max(-limit, s[INTEGRAL, i] + e * dt))
        r = s[KP, i] * e + s[KI, i] * trial + s[KD, i] * d
        if abs(r) > 1.0 and r * e > 0.0:  # saturated in the direction of E: freeze
            trial = s[INTEGRAL, i]
        s[INTEGRAL, i] = trial
        raw[i] = s[KP, i] * e + s[KI, i] * trial + s[KD, i] * d


@numba.njit(cache=True)
def clamp_action(raw: np.ndarray, out: np.ndarray) -> None:
    """out = clip(raw, -1, 1); a NaN becomes 0."""
    for i in range(raw.shape[0]):
        v = raw[i]
        out[i] = 0.0 if math.isnan(v) else min(1.0, max(-1.0, v))


@numba.njit(cache=True)
def add_scaled_clamp(raw: np.ndarray, scale: float, extra: np.ndarray, out: np.ndarray) -> None:
    """out = clip(raw + scale * extra, -1, 1); a NaN becomes 0."""
    for i in range(raw.shape[0]):
        v = raw[i] + scale * extra[i]
        out[i] = 0.0 if math.isnan(v) else min(1.0, max(-1.0, v))


@numba.njit(cache=True)
def mit_rule(s: np.ndarray, gains0: np.ndarray, step: float, max_factor: float) -> None:
    """dk/dt = gamma E dE/dk for kp (sensitivity E), ki (I) and kd (dE/dt); k in [0, f k0]."""
    for i in range(N_WINGS):
        e = s[ERROR, i]
        s[KP, i] = min(max_factor * gains0[KP], max(0.0, s[KP, i] + step * e * e))
        s[KI, i] = min(max_factor * gains0[KI], max(0.0, s[KI, i] + step * e * s[INTEGRAL, i]))
        s[KD, i] = min(max_factor * gains0[KD], max(0.0, s[KD, i] + step * e * s[DERIVATIVE, i]))


@numba.njit(cache=True)
def rls_measure(theta: np.ndarray, cov: np.ndarray, reg: np.ndarray, order: int, lam: float,
                init_cov: float, phi: np.ndarray, has_regressor: bool, gain: np.ndarray,
                p_psi: np.ndarray) -> None:
    """RLS step on phi_k = theta . [phi_{k-1}.., u_{k-1}, 1], then shift phi_k into the regressor."""
    dim = theta.shape[1]
    cap = init_cov * dim
    for i in range(N_WINGS):
        if has_regressor:
            p = cov[i]
            denom = lam
            pred = 0.0
            for r in range(dim):
                acc = 0.0
                for c in range(dim):
                    acc += p[r, c] * reg[i, c]
                p_psi[r] = acc
                denom += reg[i, r] * acc
                pred += reg[i, r] * theta[i, r]
            innovation = phi[i] - pred
            for r in range(dim):
                gain[r] = p_psi[r] / denom
                theta[i, r] += gain[r] * innovation
            # P <- (P - P psi psi' P / denom) / lam on the upper triangle, mirrored: P stays
            # symmetric in floating point, else its asymmetry grows under forgetting until P is
            # indefinite and the estimates burst (b changed sign; docs/plant-model.md)
            ok = denom > 0.0
            trace = 0.0
            for r in range(dim):
                for c in range(r, dim):
                    v = (p[r, c] - p_psi[r] * p_psi[c] / denom) / lam
                    p[r, c] = v
                    p[c, r] = v
                    if not math.isfinite(v):
                        ok = False
                if p[r, r] <= 0.0:
                    ok = False
                trace += p[r, r]
            if not ok or trace > cap:
                for r in range(dim):
                    for c in range(dim):
                        p[r, c] = init_cov if r == c else 0.0
        for j in range(order - 1, 0, -1):
            reg[i, j] = reg[i, j - 1]
        reg[i, 0] = phi[i]


@numba.njit(cache=True)
def mrac_feedforward(theta: np.ndarray, reg: np.ndarray, order: int, y_model: np.ndarray,
                     pole: float, reference_next: np.ndarray, b_min: float, ff: np.ndarray) -> None:
    """Reference model one step ahead, then the inverted AR model: u_ff in [-1, 1]."""
    for i in range(N_WINGS):
        y_model[i] = pole * y_model[i] + (1.0 - pole) * reference_next[i]
        b = theta[i, order]
        if abs(b) > b_min:
            free = theta[i, theta.shape[1] - 1]
            for j in range(order):
                free += theta[i, j] * reg[i, j]
            ff[i] = min(1.0, max(-1.0, (y_model[i] - free) / b))
        else:
            ff[i] = 0.0
