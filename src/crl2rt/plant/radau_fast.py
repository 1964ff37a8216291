"""Fixed-step 3-stage Radau IIA (order 5) with simplified Newton, compiled with numba.

One call advances the plant by one zero-order-hold step ``dt`` in ``substeps`` equal substeps.
Each substep evaluates the analytic Jacobian once, factors the two decoupled Newton matrices
(one real, one complex: the eigen-decomposition of the Radau matrix A^-1 = V D V^-1, as in
Hairer & Wanner, Solving ODEs II, IV.8) and iterates until the scaled increment is below
``tol``. The left wings (1, 3) and right wings (2, 4) are dynamically independent, so each
Newton matrix is factored as two 8x8 blocks. Newton starts from the previous substep's
collocation polynomial, extrapolated. A substep whose Newton iteration does not converge is
retried in halves, down to 1/64 of the nominal substep; past that the step fails and the
caller raises. All work buffers are preallocated by :class:`RadauWorkspace`; the compiled
kernel allocates nothing.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from crl2rt.plant.dynamics import jacobian_into, rhs_into
from crl2rt.plant.params import STATE_DIM


def _radau_iia_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Nodes c, eigenvalues d of A^-1 (real first, then a conjugate pair), V and V^-1."""
    r6 = math.sqrt(6.0)
    a = np.array([
        [(88 - 7 * r6) / 360, (296 - 169 * r6) / 1800, (-2 + 3 * r6) / 225],
        [(296 + 169 * r6) / 1800, (88 + 7 * r6) / 360, (-2 - 3 * r6) / 225],
        [(16 - r6) / 36, (16 + r6) / 36, 1 / 9],
    ])
    c = np.array([(4 - r6) / 10, (4 + r6) / 10, 1.0])
    d, v = np.linalg.eig(np.linalg.inv(a))
    real = int(np.argmin(np.abs(d.imag)))
    cplx = [k for k in range(3) if k != real]
    cplx.sort(key=lambda k: d[k].imag)
    order = [real, *cplx]
    d, v = d[order], v[:, order]
    v[:, 0] = v[:, 0].real / np.max(np.abs(v[:, 0].real))
    v[:, 2] = np.conj(v[:, 1])
    d[2] = np.conj(d[1])
    return c, d, v.astype(np.complex128), np.linalg.inv(v).astype(np.complex128)


def _extrapolation_matrix(c: np.ndarray) -> np.ndarray:
    """X with Z_next = X @ Z_prev: the collocation cubic q (q(0) = 0, q(c_i) = Z_i) read at
    1 + c_i, minus q(1) = Z_3, for an equal next substep."""
    vand = np.stack([c, c**2, c**3], axis=1)
    coeff = np.linalg.inv(vand)  # q(x) = [x, x^2, x^3] @ coeff @ Z
    xs = 1.0 + c
    at_next = np.stack([xs, xs**2, xs**3], axis=1) @ coeff
    at_one = np.array([1.0, 1.0, 1.0]) @ coeff
    return at_next - at_one[None, :]


NODES, EIGS, V, VINV = _radau_iia_tables()
EXTRAP = _extrapolation_matrix(NODES)
SIDES = np.array([[0, 2, 4, 6, 8, 10, 12, 14], [1, 3, 5, 7, 9, 11, 13, 15]], dtype=np.int64)
MU_REAL = float(EIGS[0].real)
MU_CPLX = complex(EIGS[1])
V_REAL0 = np.ascontiguousarray(V[:, 0].real)  # real eigenvector column
V_CPLX1 = np.ascontiguousarray(V[:, 1])
VINV_REAL0 = np.ascontiguousarray(VINV[0].real)
VINV_CPLX1 = np.ascontiguousarray(VINV[1])
MIN_FRACTION = 1.0 / 64.0
REUSE_ITERS = 3  # keep the factors while Newton converges this fast


class RadauWorkspace:
    """Preallocated buffers for :func:`radau_advance` (one per simulator)."""

    def __init__(self, n: int = STATE_DIM) -> None:
        half = n // 2
        self.jac = np.zeros((n, n))
        self.a_real = np.zeros((2, half, half))
        self.a_cplx = np.zeros((2, half, half), dtype=np.complex128)
        self.piv_real = np.zeros((2, half), dtype=np.int64)
        self.piv_cplx = np.zeros((2, half), dtype=np.int64)
        self.z = np.zeros((3, n))
        self.z_prev = np.zeros((3, n))
        self.b_real = np.zeros(half)
        self.b_cplx = np.zeros(half, dtype=np.complex128)
        self.have_prev = np.zeros(1, dtype=np.int64)
        self.w_real = np.zeros(n)
        self.w_cplx = np.zeros(n, dtype=np.complex128)
        self.f = np.zeros((3, n))
        self.xs = np.zeros(n)
        self.g_real = np.zeros(n)
        self.g_cplx = np.zeros(n, dtype=np.complex128)
        self.dq = np.zeros((2, 5))
        self.stats = np.zeros(3, dtype=np.int64)  # substeps, newton iterations, subdivisions


@njit(cache=True)
def _lu_factor(a: np.ndarray, piv: np.ndarray) -> bool:
    """In-place LU with partial pivoting; False if the matrix is singular."""
    n = a.shape[0]
    for k in range(n):
        p = k
        best = abs(a[k, k])
        for i in range(k + 1, n):
            if abs(a[i, k]) > best:
                best = abs(a[i, k])
                p = i
        if best == 0.0:
            return False
        piv[k] = p
        if p != k:
            for j in range(n):
                tmp = a[k, j]
                a[k, j] = a[p, j]
                a[p, j] = tmp
        inv = 1.0 / a[k, k]
        for i in range(k + 1, n):
            a[i, k] *= inv
            lik = a[i, k]
            if lik != 0.0:
                for j in range(k + 1, n):
                    a[i, j] -= lik * a[k, j]
    return True


@njit(cache=True)
def _lu_solve(a: np.ndarray, piv: np.ndarray, b: np.ndarray) -> None:
    """Solve in place for b, given ``_lu_factor``'s output."""
    n = a.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            tmp = b[k]
            b[k] = b[p]
            b[p] = tmp
    for i in range(n):
        acc = b[i]
        for j in range(i):
            acc -= a[i, j] * b[j]
        b[i] = acc
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for j in range(i + 1, n):
            acc -= a[i, j] * b[j]
        b[i] = acc / a[i, i]


@njit(cache=True)
def _substep(x, u, p, h, tol, max_iter, nodes, v0, v1, vi0, vi1, mu_r, mu_c, extrap, sides,
             jac, a_real, a_cplx, piv_r, piv_c, z, z_prev, have_prev, b_r, b_c, w_r, w_c, f,
             xs, g_r, g_c, dq, stats, refactor):
    """One Radau IIA substep of length h, in place on x.

    With ``refactor`` the Jacobian is evaluated at x and both Newton matrices factored;
    otherwise the factors from an earlier substep of the same h are reused. Returns the Newton
    iteration count, or -1 if Newton failed (x untouched).
    """
    n = x.shape[0]
    half = n // 2
    mr = mu_r / h
    mc = mu_c / h
    for side in range(2):
        if not refactor:
            break
        if side == 0:
            jacobian_into(0.0, x, u, p, jac, dq)
        idx = sides[side]
        for i in range(half):
            for j in range(half):
                a_real[side, i, j] = -jac[idx[i], idx[j]]
                a_cplx[side, i, j] = -jac[idx[i], idx[j]]
            a_real[side, i, i] += mr
            a_cplx[side, i, i] += mc
        if not _lu_factor(a_real[side], piv_r[side]) or not _lu_factor(a_cplx[side], piv_c[side]):
            return -1
    # Newton start: extrapolated collocation polynomial, or zero; W = V^-1 Z
    for j in range(n):
        for s in range(3):
            acc = 0.0
            if have_prev[0] != 0:
                for r in range(3):
                    acc += extrap[s, r] * z_prev[r, j]
            z[s, j] = acc
        w_r[j] = vi0[0] * z[0, j] + vi0[1] * z[1, j] + vi0[2] * z[2, j]
        w_c[j] = vi1[0] * z[0, j] + vi1[1] * z[1, j] + vi1[2] * z[2, j]
    for it in range(max_iter):
        stats[1] += 1
        for s in range(3):
            for j in range(n):
                xs[j] = x[j] + z[s, j]
            rhs_into(nodes[s] * h, xs, u, p, f[s], dq)
        for j in range(n):
            fr = vi0[0] * f[0, j] + vi0[1] * f[1, j] + vi0[2] * f[2, j]
            fc = vi1[0] * f[0, j] + vi1[1] * f[1, j] + vi1[2] * f[2, j]
            if not (math.isfinite(fr) and math.isfinite(fc.real) and math.isfinite(fc.imag)):
                have_prev[0] = 0
                return -1
            g_r[j] = fr - mr * w_r[j]
            g_c[j] = fc - mc * w_c[j]
        for side in range(2):
            idx = sides[side]
            for i in range(half):
                b_r[i] = g_r[idx[i]]
                b_c[i] = g_c[idx[i]]
            _lu_solve(a_real[side], piv_r[side], b_r)
            _lu_solve(a_cplx[side], piv_c[side], b_c)
            for i in range(half):
                g_r[idx[i]] = b_r[i]
                g_c[idx[i]] = b_c[i]
        worst = 0.0
        for j in range(n):
            w_r[j] += g_r[j]
            w_c[j] += g_c[j]
            for s in range(3):
                dz = v0[s] * g_r[j] + 2.0 * (v1[s] * g_c[j]).real
                z[s, j] = v0[s] * w_r[j] + 2.0 * (v1[s] * w_c[j]).real
                r = abs(dz) / (1.0 + abs(x[j]))
                if r > worst:
                    worst = r
        if worst <= tol:
            for j in range(n):
                x[j] += z[2, j]
                for s in range(3):
                    z_prev[s, j] = z[s, j]
            have_prev[0] = 1
            return it + 1
    have_prev[0] = 0
    return -1


@njit(cache=True)
def radau_advance(x, u, p, dt, substeps, tol, max_iter, nodes, v0, v1, vi0, vi1, mu_r, mu_c,
                  extrap, sides, jac, a_real, a_cplx, piv_r, piv_c, z, z_prev, have_prev, b_r,
                  b_c, w_r, w_c, f, xs, g_r, g_c, dq, stats) -> bool:
    """Advance x (in place) by dt under the held action u; False if a substep cannot converge.

    The Newton matrices are factored at the first substep and reused while Newton converges
    in at most ``REUSE_ITERS`` iterations; a slow or failed substep refactors at the current
    state, and a substep that fails with fresh factors is retried in halves.
    """
    h_nom = dt / substeps
    h = h_nom
    factored_h = 0.0
    remaining = dt
    while remaining > 1e-9 * dt:
        h_try = h if h < remaining else remaining
        if h_try != h_nom:
            have_prev[0] = 0  # the extrapolation assumes equal substeps
        fresh = factored_h != h_try
        iters = _substep(x, u, p, h_try, tol, max_iter, nodes, v0, v1, vi0, vi1, mu_r, mu_c,
                         extrap, sides, jac, a_real, a_cplx, piv_r, piv_c, z, z_prev, have_prev,
                         b_r, b_c, w_r, w_c, f, xs, g_r, g_c, dq, stats, fresh)
        if iters < 0 and not fresh:
            iters = _substep(x, u, p, h_try, tol, max_iter, nodes, v0, v1, vi0, vi1, mu_r,
                             mu_c, extrap, sides, jac, a_real, a_cplx, piv_r, piv_c, z, z_prev,
                             have_prev, b_r, b_c, w_r, w_c, f, xs, g_r, g_c, dq, stats, True)
            fresh = True
        if iters >= 0:
            stats[0] += 1
            remaining -= h_try
            factored_h = h_try if iters <= REUSE_ITERS else 0.0
            h = min(2.0 * h, h_nom)
        else:
            stats[2] += 1
            factored_h = 0.0
            h *= 0.5
            if h < MIN_FRACTION * h_nom:
                return False
    return True


def advance(x: np.ndarray, u: np.ndarray, p: np.ndarray, dt: float, substeps: int, tol: float,
            max_iter: int, ws: RadauWorkspace) -> bool:
    """Python-facing wrapper of :func:`radau_advance` using workspace ``ws``."""
    return radau_advance(
        x, u, p, dt, substeps, tol, max_iter, NODES, V_REAL0, V_CPLX1, VINV_REAL0, VINV_CPLX1,
        MU_REAL, MU_CPLX, EXTRAP, SIDES, ws.jac, ws.a_real, ws.a_cplx, ws.piv_real,
        ws.piv_cplx, ws.z, ws.z_prev, ws.have_prev, ws.b_real, ws.b_cplx, ws.w_real, ws.w_cplx,
        ws.f, ws.xs, ws.g_real, ws.g_cplx, ws.dq, ws.stats,
    )
