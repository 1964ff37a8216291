"""The stateful plant: holds x, refuses bad actions, steps one dt, reports the sensor reading.

A thin shell around the pure dynamics and an integrator (python-control style). The sensor
is the four flap angles; pitch angles are ground truth only (``theta``).
"""

from __future__ import annotations

import math

import numpy as np

from crl2rt.config import Config
from crl2rt.errors import PlantInputError
from crl2rt.plant.integrators import Integrator, make_integrator
from crl2rt.plant.params import N_WINGS, STATE_DIM, pack_params


class Plant:
    """Simulated tandem-wing platform for one operating condition."""

    def __init__(self, cfg: Config, integrator: str | None = None) -> None:
        self.cfg = cfg
        self.params = pack_params(cfg)
        self.integrator: Integrator = make_integrator(cfg.sim, self.params, integrator)
        self.dt = cfg.sim.dt
        self.x = np.zeros(STATE_DIM)
        self._u = np.zeros(N_WINGS)
        self.step_index = 0

    def reset(self, x0: np.ndarray | None = None) -> np.ndarray:
        """Back to rest (or to ``x0``); returns the sensor reading."""
        self.x[:] = 0.0 if x0 is None else x0
        self.step_index = 0
        self.integrator.reset()
        return self.phi

    @property
    def phi(self) -> np.ndarray:
        """Flap angles (the sensor reading), a view into the state."""
        return self.x[0:N_WINGS]

    @property
    def theta(self) -> np.ndarray:
        """Pitch angles (not observed by the controller)."""
        return self.x[N_WINGS : 2 * N_WINGS]

    @property
    def time(self) -> float:
        return self.step_index * self.dt

    def step(self, action: np.ndarray) -> np.ndarray:
        """Hold ``action`` (4 values in [-1, 1]) for one dt; returns the new flap angles.

        A non-finite or wrongly shaped action raises :class:`PlantInputError` and leaves the
        state untouched: it is never integrated. Finite values outside [-1, 1] are clamped.
        """
        u = self._u
        if np.shape(action) != (N_WINGS,):
            raise PlantInputError(f"action must have shape (4,), got {np.shape(action)}")
        for i in range(N_WINGS):
            a = float(action[i])
            if not math.isfinite(a):
                raise PlantInputError(
                    f"action[{i}] is {a}: non-finite actions are refused, the plant was not stepped")
            u[i] = min(1.0, max(-1.0, a))
        self.integrator.advance(self.x, u, self.dt)
        self.step_index += 1
        return self.phi
