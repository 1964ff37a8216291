"""MRAC: an online autoregressive plant model (RLS with forgetting) plus PID feedback (Table 4).

Per wing, the plant is identified as phi[k+1] = sum_j a_j phi[k-j] + b u[k] + c by recursive
least squares with forgetting factor lambda (covariance reset if its trace exceeds
``rls_init_cov`` x dimension). A first-order reference model y_m[k+1] = p y_m[k] +
(1 - p) r[k+1] sets the target for the next step; the model is inverted for the feedforward
u_ff = (y_m[k+1] - sum_j a_j phi[k-j] - c) / b (only once |b| > b_min), and the action is
clamp(feedforward_gain * u_ff + PID(E)). The RLS runs every step on the angles (``measure``,
before any controller acts) and the action actually applied (``observe``), so it keeps
learning while another controller acts; the caller must drive both every step.
"""

from __future__ import annotations

import numpy as np

from crl2rt.config import MRACConfig
from crl2rt.control.controllers import kernels as k
from crl2rt.control.controllers.base import N_WINGS, Controller, PIDCore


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
        self._p_psi = np.zeros(self.dim)
        self.adapted = (self.theta, self.cov)  # the plant model; the regressor stays measured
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

    def measure(self, phi: np.ndarray) -> None:
        cfg = self.cfg
        if not self._has_regressor:
            self.y_model[:] = phi
        k.rls_measure(self.theta, self.cov, self.regressor, self.order, cfg.forgetting,
                      cfg.rls_init_cov, phi, self._has_regressor, self._gain, self._p_psi)

    def observe(self, applied: np.ndarray) -> None:
        self.regressor[:, self.order] = applied
        self._has_regressor = True

    def act(self, reference: np.ndarray, reference_next: np.ndarray, phi: np.ndarray,
            dt: float, out: np.ndarray) -> np.ndarray:
        cfg = self.cfg
        k.mrac_feedforward(self.theta, self.regressor, self.order, self.y_model, cfg.model_pole,
                           reference_next, cfg.b_min, self._ff)
        k.add_scaled_clamp(self.core.update(reference, phi, dt), cfg.feedforward_gain, self._ff, out)
        return out
