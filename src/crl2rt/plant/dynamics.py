"""The 8-DOF tandem-wing equations of motion as a pure function f(t, x, u, p) and its Jacobian.

Per wing i (1 fore-left, 2 fore-right, 3 hind-left, 4 hind-right), with the constant mass matrix
M = [[J_MZZ + J_WZZ, J_WYZ], [J_WYZ, J_WYY]] (Eq. 11):

    M [phi_dd, theta_dd] = [Q_phi, Q_theta]
    Q_phi   = Const_motor * clip(u, -1, 1) - K_A phi + (1 + C_t) T_z,wing
    Q_theta = (1 + C_t) T_y,wing + T_VTM + T_YAW

Aerodynamics (quasi-steady, fixed bench; the sign of phi_dot folded in so every term is C1):

    C_N(theta) = a sin2θ sinθ + b cosθ + c cos2θ cosθ          (C_N(α) at α = π/2 − sgn(φ̇)θ)
    g(theta)   = d1 sinθ − d3 sin3θ + d5 sin5θ                  (d_cp = d0 − sgn(φ̇) g)
    T_z,wing   = −K_z C_N cosθ φ̇|φ̇|
    T_y,wing   =  K_y C_N (d0 φ̇|φ̇| − g φ̇²) − K_rot |θ̇|θ̇
    C_t        = C_static,i + gain · kmax · tanh(φ_i φ_partner / (φ_ref² kmax))

Membrane and stop: T_VTM = −k_m θ − c_m θ̇ − w(|θ| − θ_lim) [k_s (|θ| − θ_lim) sgnθ + c_s θ̇].
Yaw mechanism (Load 2): T_YAW = −k_y (θ − σ θ_b) − w(−σθ − θ_c) [−σ k_c (−σθ − θ_c) + c_c θ̇],
with σ = +1 on left wings, −1 on right wings, and w a C1 smoothstep of width ``P_WIDTH``.
θ is clipped to ±π/2 inside the aerodynamic terms (α kept in [0, π]).

State x = (φ1..4, θ1..4, φ̇1..4, θ̇1..4). Everything is numba-compiled; ``rhs_into`` and
``jacobian_into`` write into caller buffers and allocate nothing.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from crl2rt.plant.params import (
    P_CMEM,
    P_CN_A,
    P_CN_B,
    P_CN_C,
    P_CONST_MOTOR,
    P_CS,
    P_D0,
    P_D1,
    P_D3,
    P_D5,
    P_K_A,
    P_KM,
    P_KROT,
    P_KS,
    P_KY,
    P_KZ,
    P_MINV00,
    P_MINV01,
    P_MINV11,
    P_TAN0,
    P_TAN_GAIN,
    P_TAN_INVREF2,
    P_TAN_KMAX,
    P_THLIM,
    P_WIDTH,
    P_YAW_BIAS,
    P_YAW_CC,
    P_YAW_CONTACT,
    P_YAW_K,
    P_YAW_KC,
    P_YAW_ON,
    STATE_DIM,
)

HALF_PI = 0.5 * math.pi


@njit(cache=True, inline="always")
def _smooth_step(z: float, width: float) -> tuple[float, float]:
    """C2 (quintic) step from 0 (z <= 0) to 1 (z >= width) and its derivative."""
    if z <= 0.0:
        return 0.0, 0.0
    if z >= width:
        return 1.0, 0.0
    s = z / width
    return s * s * s * (10.0 + s * (6.0 * s - 15.0)), 30.0 * s * s * (1.0 - s) ** 2 / width


@njit(cache=True)
def _wing(i: int, x: np.ndarray, u: np.ndarray, p: np.ndarray, dq: np.ndarray,
          want_jac: bool) -> tuple[float, float]:
    """Generalised forces (Q_phi, Q_theta) on wing i; with ``want_jac`` their partials in dq.

    dq[0, :] and dq[1, :] hold d/d(phi_i, phi_partner, theta_i, phi_dot_i, theta_dot_i).
    """
    partner = (i + 2) % 4
    side = 1.0 if i % 2 == 0 else -1.0
    phi, th, om, nu = x[i], x[4 + i], x[8 + i], x[12 + i]
    phi_p = x[partner]

    # aerodynamics (theta clipped to +-pi/2 keeps alpha in [0, pi])
    inside = -HALF_PI < th < HALF_PI
    thc = th if inside else (HALF_PI if th > 0.0 else -HALF_PI)
    s1, c1 = math.sin(thc), math.cos(thc)
    ss, cs = s1 * s1, c1 * c1  # multiple angles by Chebyshev recurrences: two trig calls
    s2, c2 = 2.0 * s1 * c1, cs - ss
    s3, c3 = s1 * (3.0 - 4.0 * ss), c1 * (4.0 * cs - 3.0)
    s5, c5 = s1 * (16.0 * ss * ss - 20.0 * ss + 5.0), c1 * (16.0 * cs * cs - 20.0 * cs + 5.0)
    ca, cb, cc = p[P_CN_A], p[P_CN_B], p[P_CN_C]
    cn = ca * s2 * s1 + cb * c1 + cc * c2 * c1
    g = p[P_D1] * s1 - p[P_D3] * s3 + p[P_D5] * s5
    oabs = abs(om)
    h = om * oabs  # phi_dot |phi_dot|
    q = om * om
    kz, ky, krot, d0 = p[P_KZ], p[P_KY], p[P_KROT], p[P_D0]
    az = -kz * cn * c1 * h
    ay = ky * cn * (d0 * h - g * q) - krot * abs(nu) * nu

    # tandem correction
    kmax = p[P_TAN_KMAX]
    inv2 = p[P_TAN_INVREF2]
    th_k = math.tanh(phi * phi_p * inv2 / kmax)
    fac = 1.0 + p[P_TAN0 + i] + p[P_TAN_GAIN] * kmax * th_k

    # viscoelastic membrane and stop
    z = abs(th) - p[P_THLIM]
    sg = 1.0 if th >= 0.0 else -1.0
    w, dw = _smooth_step(z, p[P_WIDTH])
    stop = w * (p[P_KS] * z * sg + p[P_CS] * nu)
    t_vtm = -p[P_KM] * th - p[P_CMEM] * nu - stop

    # yaw mechanism: bias spring and a contact on the side opposite the bias
    t_yaw = 0.0
    wy, dwy, yz = 0.0, 0.0, 0.0
    if p[P_YAW_ON] != 0.0:
        yz = -side * th - p[P_YAW_CONTACT]
        wy, dwy = _smooth_step(yz, p[P_WIDTH])
        contact = wy * (-side * p[P_YAW_KC] * yz + p[P_YAW_CC] * nu)
        t_yaw = -p[P_YAW_K] * (th - side * p[P_YAW_BIAS]) - contact

    u_i = u[i]
    u_i = 1.0 if u_i > 1.0 else (-1.0 if u_i < -1.0 else u_i)
    q_phi = p[P_CONST_MOTOR] * u_i - p[P_K_A] * phi + fac * az
    q_th = fac * ay + t_vtm + t_yaw

    if want_jac:
        dcn = 0.0
        dg = 0.0
        if inside:
            dcn = (ca * (2.0 * c2 * s1 + s2 * c1) - cb * s1
                   + cc * (-2.0 * s2 * c1 - c2 * s1))
            dg = p[P_D1] * c1 - 3.0 * p[P_D3] * c3 + 5.0 * p[P_D5] * c5
        sech2 = 1.0 - th_k * th_k
        dfac_phi = p[P_TAN_GAIN] * sech2 * phi_p * inv2
        dfac_par = p[P_TAN_GAIN] * sech2 * phi * inv2
        daz_th = -kz * h * (dcn * c1 - (cn * s1 if inside else 0.0))
        daz_om = -kz * cn * c1 * 2.0 * oabs
        day_th = ky * (dcn * (d0 * h - g * q) - cn * dg * q)
        day_om = ky * cn * (d0 * 2.0 * oabs - g * 2.0 * om)
        day_nu = -krot * 2.0 * abs(nu)
        dstop_th = dw * sg * (p[P_KS] * z * sg + p[P_CS] * nu) + w * p[P_KS]
        dvtm_th = -p[P_KM] - dstop_th
        dvtm_nu = -p[P_CMEM] - w * p[P_CS]
        dyaw_th = 0.0
        dyaw_nu = 0.0
        if p[P_YAW_ON] != 0.0:
            dcontact_th = -side * dwy * (-side * p[P_YAW_KC] * yz + p[P_YAW_CC] * nu) \
                + wy * p[P_YAW_KC]
            dyaw_th = -p[P_YAW_K] - dcontact_th
            dyaw_nu = -wy * p[P_YAW_CC]
        dq[0, 0] = -p[P_K_A] + dfac_phi * az
        dq[0, 1] = dfac_par * az
        dq[0, 2] = fac * daz_th
        dq[0, 3] = fac * daz_om
        dq[0, 4] = 0.0
        dq[1, 0] = dfac_phi * ay
        dq[1, 1] = dfac_par * ay
        dq[1, 2] = fac * day_th + dvtm_th + dyaw_th
        dq[1, 3] = fac * day_om
        dq[1, 4] = fac * day_nu + dvtm_nu + dyaw_nu
    return q_phi, q_th


@njit(cache=True)
def rhs_into(t: float, x: np.ndarray, u: np.ndarray, p: np.ndarray, out: np.ndarray,
             dq: np.ndarray) -> None:
    """Write dx/dt into ``out``; ``dq`` is a (2, 5) scratch (the plant is autonomous: t unused)."""
    m00, m01, m11 = p[P_MINV00], p[P_MINV01], p[P_MINV11]
    for i in range(4):
        q_phi, q_th = _wing(i, x, u, p, dq, False)
        out[i] = x[8 + i]
        out[4 + i] = x[12 + i]
        out[8 + i] = m00 * q_phi + m01 * q_th
        out[12 + i] = m01 * q_phi + m11 * q_th


@njit(cache=True)
def jacobian_into(t: float, x: np.ndarray, u: np.ndarray, p: np.ndarray, out: np.ndarray,
                  dq: np.ndarray) -> None:
    """Write d(dx/dt)/dx (16x16) into ``out``; ``dq`` is a (2, 5) scratch buffer."""
    m00, m01, m11 = p[P_MINV00], p[P_MINV01], p[P_MINV11]
    out[:, :] = 0.0
    for i in range(4):
        out[i, 8 + i] = 1.0
        out[4 + i, 12 + i] = 1.0
        _wing(i, x, u, p, dq, True)
        cols = (i, (i + 2) % 4, 4 + i, 8 + i, 12 + i)
        for k in range(5):
            c = cols[k]
            out[8 + i, c] += m00 * dq[0, k] + m01 * dq[1, k]
            out[12 + i, c] += m01 * dq[0, k] + m11 * dq[1, k]


def rhs(t: float, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
    """f(t, x, u, p): the state derivative as a new array."""
    out = np.empty(STATE_DIM)
    rhs_into(t, np.ascontiguousarray(x, dtype=np.float64), np.asarray(u, dtype=np.float64), p, out,
             np.empty((2, 5)))
    return out


def jacobian(t: float, x: np.ndarray, u: np.ndarray, p: np.ndarray) -> np.ndarray:
    """df/dx as a new (16, 16) array."""
    out = np.empty((STATE_DIM, STATE_DIM))
    jacobian_into(t, np.ascontiguousarray(x, dtype=np.float64), np.asarray(u, dtype=np.float64),
                  p, out, np.empty((2, 5)))
    return out


def mechanical_energy(x: np.ndarray, p: np.ndarray) -> float:
    """Kinetic + flap-spring + membrane energy (the stop's energy excluded), J."""
    det = p[P_MINV00] * p[P_MINV11] - p[P_MINV01] ** 2  # M = inverse of the stored M^-1
    m00, m01, m11 = p[P_MINV11] / det, -p[P_MINV01] / det, p[P_MINV00] / det
    phi, th, om, nu = x[0:4], x[4:8], x[8:12], x[12:16]
    kinetic = 0.5 * np.sum(m00 * om * om + 2.0 * m01 * om * nu + m11 * nu * nu)
    return float(kinetic + 0.5 * p[P_K_A] * np.sum(phi**2) + 0.5 * p[P_KM] * np.sum(th**2))
