"""MRAC: an online autoregressive plant model (RLS with forgetting) plus PID feedback (Table 4).

Per wing, the plant is identified as phi[k+1] = sum_j a_j phi[k-j] + b u[k] + c by recursive
least squares with forgetting factor lambda (covariance reset if its trace exceeds
``rls_init_cov`` x dimension). A first-order reference model y_m[k+1] = p y_m[k] +
(1 - p) r[k+1] sets the target for the next step; the model is inverted for the feedforward
u_ff = (y_m[k+1] - sum_j a_j phi[k-j] - c) / b (only once |b| > b_min), and the action is
clamp(feedforward_gain * u_ff + PID(E)). RLS regresses on the action actually applied
(``observe``), so it keeps learning while another controller acts.
"""

from __future__ import annotations

import numpy as np

from crl2rt.config import MRACConfig
from crl2rt.control.controllers.base import N_WINGS, Controller, PIDCore, clamp_into


class MRAC(Controller):
    """Model reference adaptive control with an RLS-identified AR model and PID feedback."""

    name = "mrac"

    def __init__(self, cfg: MRACConfig) -> None:
        self.cfg = cfg
        self.core = PIDCore(cfg.kp, cfg.ki, cfg.kd, cfg.integral_limit)
        self.order = cfg.ar_order
        self.dim = cfg.ar_order + 2  # a_0..a_{n-1}, b, c
        self.theta = np.zeros((N_WINGS, self.dim))
        self.cov = np.zeros((N_WINGS, self.dim, self.dim))
        self.regressor = np.zeros((N_WINGS, self.dim))  # [phi_k .. phi_{k-n+1}, u_k, 1]
        self.y_model = np.zeros(N_WINGS)
        self._has_regressor = False
        self._ff = np.zeros(N_WINGS)
        self._gain = np.zeros(self.dim)
        self.reset()

    def reset(self) -> None:
        self.core.reset()
        self.theta[:] = 0.0
        self.theta[:, 0] = 1.0  # phi[k+1] = phi[k] until identified
        self.cov[:] = np.eye(self.dim) * self.cfg.rls_init_cov
        self.regressor[:] = 0.0
        self.regressor[:, -1] = 1.0
        self.y_model[:] = 0.0
        self._has_regressor = False

    def observe(self, applied: np.ndarray) -> None:
        self.regressor[:, self.order] = applied

    def _rls_update(self, phi: np.ndarray) -> None:
        lam = self.cfg.forgetting
        cap = self.cfg.rls_init_cov * self.dim
        for i in range(N_WINGS):
            psi, p, th = self.regressor[i], self.cov[i], self.theta[i]
            p_psi = p @ psi
            denom = lam + psi @ p_psi
            np.divide(p_psi, denom, out=self._gain)
            th += self._gain * (phi[i] - psi @ th)
            p -= np.outer(self._gain, p_psi)
            p /= lam
            if not np.isfinite(p).all() or np.trace(p) > cap:
                p[:] = np.eye(self.dim) * self.cfg.rls_init_cov

    def act(self, reference: np.ndarray, reference_next: np.ndarray, phi: np.ndarray,
            dt: float, out: np.ndarray) -> np.ndarray:
        cfg = self.cfg
        if self._has_regressor:
            self._rls_update(phi)
        else:
            self.y_model[:] = phi
        # shift the angle history into the regressor: [phi_k, phi_{k-1}, ...]
        reg = self.regressor
        reg[:, 1 : self.order] = reg[:, 0 : self.order - 1].copy()
        reg[:, 0] = phi
        self.y_model *= cfg.model_pole
        self.y_model += (1.0 - cfg.model_pole) * reference_next
        ff = self._ff
        for i in range(N_WINGS):
            th = self.theta[i]
            b = th[self.order]
            if abs(b) > cfg.b_min:
                free = th[: self.order] @ reg[i, : self.order] + th[-1]
                ff[i] = min(1.0, max(-1.0, (self.y_model[i] - free) / b))
            else:
                ff[i] = 0.0
        raw = self.core.update(reference, phi, dt)
        raw += cfg.feedforward_gain * ff
        clamp_into(raw, out)
        self.observe(out)
        self._has_regressor = True
        return out
