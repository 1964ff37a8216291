"""Packs the plant's configuration into one float64 vector for the compiled dynamics.

The dynamics (``dynamics.py``) are numba-compiled and take ``p``, a flat array; this module
owns its layout (the ``P_*`` indices) and every derived constant (spring stiffness Eq. 16,
inverse mass matrix Eq. 11, lumped aerodynamic coefficients, tandem static coefficients).
"""

from __future__ import annotations

import math

import numpy as np

from crl2rt.config import Config

N_WINGS = 4
STATE_DIM = 16  # (phi 1..4, theta 1..4, phi_dot 1..4, theta_dot 1..4)
PARTNER = (2, 3, 0, 1)  # ipsilateral fore/hind partner: 1<->3, 2<->4 (0-based)
SIDE = (1.0, -1.0, 1.0, -1.0)  # +1 left wings (1, 3), -1 right wings (2, 4)

(
    P_K_A, P_CONST_MOTOR, P_MINV00, P_MINV01, P_MINV11,
    P_KZ, P_KY, P_KROT, P_CN_A, P_CN_B, P_CN_C, P_D0, P_D1, P_D3, P_D5,
    P_TAN0, P_TAN1, P_TAN2, P_TAN3, P_TAN_GAIN, P_TAN_INVREF2, P_TAN_KMAX,
    P_THLIM, P_KM, P_CMEM, P_KS, P_CS, P_WIDTH,
    P_YAW_ON, P_YAW_BIAS, P_YAW_K, P_YAW_CONTACT, P_YAW_KC, P_YAW_CC,
    N_PARAMS,
) = range(35)


def spring_stiffness(frequency_hz: float, J_MZZ: float) -> float:
    """Eq. 16: K_A = 4 pi^2 f^2 J_MZZ, tuned to the flapping frequency."""
    return 4.0 * math.pi**2 * frequency_hz**2 * J_MZZ


def tandem_static_coefficients(cfg: Config) -> np.ndarray:
    """Static C_tandem per wing, so that the cycle mean at nominal counter-stroking hits the target.

    The unsteady part is ``gain * kmax * tanh(phi_i * phi_p / (phi_ref^2 * kmax))``; under the
    nominal reference (amplitude A, partner in anti-phase) its cycle mean is negative, so the
    static part is the literature mean minus that cycle mean.
    """
    t = cfg.plant.tandem
    amp = math.radians(cfg.reference.amplitude_nominal_deg)
    phase = np.linspace(0.0, 2.0 * math.pi, 4096, endpoint=False)
    kappa = -((amp * np.sin(phase)) ** 2) / math.radians(t.phi_ref_deg) ** 2
    unsteady_mean = t.unsteady_gain * float(np.mean(t.kappa_max * np.tanh(kappa / t.kappa_max)))
    fore, hind = t.mean_fore - unsteady_mean, t.mean_hind - unsteady_mean
    return np.array([fore, fore, hind, hind])


def pack_params(cfg: Config) -> np.ndarray:
    """The flat parameter vector ``p`` for ``dynamics.rhs`` / ``dynamics.jacobian``."""
    pl = cfg.plant
    i, a, m, y = pl.inertia, pl.aero, pl.membrane, pl.yaw
    p = np.zeros(N_PARAMS)
    p[P_K_A] = spring_stiffness(cfg.condition.frequency_hz, i.J_MZZ)
    p[P_CONST_MOTOR] = pl.motor.const_motor
    m00, m01, m11 = i.J_MZZ + i.J_WZZ, i.J_WYZ, i.J_WYY
    det = m00 * m11 - m01 * m01  # = C of Eq. 11
    p[P_MINV00], p[P_MINV01], p[P_MINV11] = m11 / det, -m01 / det, m00 / det
    r_cp = a.wing_length * a.r33 / a.r22
    p[P_KZ] = 0.5 * a.rho * a.mean_chord * a.wing_length**3 * a.r22 * r_cp
    p[P_KY] = 0.5 * a.rho * a.mean_chord**2 * a.wing_length**3 * a.z_cp2
    p[P_KROT] = 0.125 * a.rho * a.rot_damping_coeff * a.wing_length * a.mean_chord**4 * a.z_rd
    p[P_CN_A], p[P_CN_B], p[P_CN_C] = a.cn_coeffs
    p[P_D0], p[P_D1], p[P_D3], p[P_D5] = a.dcp_coeffs
    p[P_TAN0 : P_TAN3 + 1] = tandem_static_coefficients(cfg)
    p[P_TAN_GAIN] = pl.tandem.unsteady_gain
    p[P_TAN_INVREF2] = 1.0 / math.radians(pl.tandem.phi_ref_deg) ** 2
    p[P_TAN_KMAX] = pl.tandem.kappa_max
    p[P_THLIM], p[P_KM], p[P_CMEM] = m.theta_lim, m.k_m, m.c_m
    p[P_KS], p[P_CS], p[P_WIDTH] = m.k_s, m.c_s, m.smooth_width
    p[P_YAW_ON] = 1.0 if cfg.condition.yaw_mechanism else 0.0
    p[P_YAW_BIAS], p[P_YAW_K] = y.bias_rad, y.k_bias
    p[P_YAW_CONTACT], p[P_YAW_KC], p[P_YAW_CC] = y.contact_rad, y.k_contact, y.c_contact
    return p
