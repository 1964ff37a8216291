"""Integrators behind one interface: advance the plant state by one zero-order-hold step.

``radau`` is the reference: SciPy ``solve_ivp(method="Radau")`` over each step with the
analytic Jacobian, at ``sim.radau_rtol`` / ``sim.radau_atol``. ``fast`` is the compiled
fixed-step Radau IIA of ``radau_fast``. Both integrate the same compiled right-hand side.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
from scipy.integrate import solve_ivp

from crl2rt.config import SimConfig
from crl2rt.errors import ConfigError, SimulationError
from crl2rt.plant import radau_fast
from crl2rt.plant.dynamics import jacobian_into, rhs_into
from crl2rt.plant.params import STATE_DIM

INTEGRATORS = ("fast", "radau")


class Integrator(Protocol):
    """Advances ``x`` in place by ``dt`` with the action ``u`` held constant."""

    name: str

    def advance(self, x: np.ndarray, u: np.ndarray, dt: float) -> None: ...

    def reset(self) -> None:
        """Forget anything carried between steps (a new trajectory starts)."""


class FastRadau:
    """Compiled fixed-step Radau IIA; allocation-free per step."""

    name = "fast"

    def __init__(self, p: np.ndarray, substeps: int, tol: float, max_iter: int) -> None:
        self.p = p
        self.substeps = substeps
        self.tol = tol
        self.max_iter = max_iter
        self.ws = radau_fast.RadauWorkspace()

    def reset(self) -> None:
        self.ws.have_prev[0] = 0  # the Newton start must not come from another trajectory

    def advance(self, x: np.ndarray, u: np.ndarray, dt: float) -> None:
        if not radau_fast.advance(x, u, self.p, dt, self.substeps, self.tol, self.max_iter,
                                  self.ws):
            raise SimulationError(
                f"fast Radau failed to converge within dt={dt} (substeps={self.substeps}, "
                f"tol={self.tol}); state {x.tolist()}")


class ScipyRadau:
    """SciPy ``solve_ivp(method="Radau")`` per step: the reference integrator."""

    name = "radau"

    def __init__(self, p: np.ndarray, rtol: float, atol: float) -> None:
        self.p = p
        self.rtol = rtol
        self.atol = atol
        self._dq = np.zeros((2, 5))
        self.nfev = 0

    def reset(self) -> None:
        """Nothing is carried between SciPy calls."""

    def advance(self, x: np.ndarray, u: np.ndarray, dt: float) -> None:
        p, dq = self.p, self._dq

        def fun(t: float, y: np.ndarray) -> np.ndarray:
            out = np.empty(STATE_DIM)
            rhs_into(t, y, u, p, out, dq)
            return out

        def jac(t: float, y: np.ndarray) -> np.ndarray:
            out = np.empty((STATE_DIM, STATE_DIM))
            jacobian_into(t, y, u, p, out, dq)
            return out

        sol = solve_ivp(fun, (0.0, dt), x, method="Radau", rtol=self.rtol, atol=self.atol,
                        jac=jac)
        if not sol.success or not np.all(np.isfinite(sol.y[:, -1])):
            raise SimulationError(f"SciPy Radau failed: {sol.message}")
        self.nfev += sol.nfev
        x[:] = sol.y[:, -1]


def make_integrator(sim: SimConfig, p: np.ndarray, kind: str | None = None) -> Integrator:
    """The integrator named ``kind`` (default ``sim.integrator``) for parameter vector ``p``."""
    kind = kind or sim.integrator
    if kind == "fast":
        return FastRadau(p, sim.substeps, sim.newton_tol, sim.newton_max_iter)
    if kind == "radau":
        return ScipyRadau(p, sim.radau_rtol, sim.radau_atol)
    raise ConfigError("sim.integrator", kind, f"valid integrators are {list(INTEGRATORS)}")
