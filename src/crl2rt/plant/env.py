"""The Gymnasium environment ``crl2rt/TandemWing-v0``: the plant, the CPG reference and Eq. 17."""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from crl2rt.config import Config, load_config
from crl2rt.control.cost import damage_limit_rad, is_damage, tracking_cost
from crl2rt.control.cpg import CPG
from crl2rt.control.state import StateBuilder
from crl2rt.errors import ConfigError
from crl2rt.plant.render import WingTraces
from crl2rt.plant.simulator import Plant

# Scaled angles beyond 4 (360 deg) are far past damage (|E| > 90 deg ends the episode first).
OBS_BOUND = 4.0


class TandemWingEnv(gym.Env):
    """Tracking control of the 8-DOF direct-drive tandem-wing platform (DDTWEP).

    ## Description

    Four wings (1 fore-left, 2 fore-right, 3 hind-left, 4 hind-right) each have a motor-driven
    flapping angle φ_i and a passive pitch angle θ_i (the paper's Eqs. 2-16; model details in
    ``docs/plant-model.md``). The agent sets the four motor torques every 0.5 ms so that each φ_i
    tracks the CPG command φ_exp,i = A_i sin(2π f t + ϕ_i) (Eq. 1). The amplitude is re-drawn
    every 0.5 s (60° with probability 0.5, else 45°-75°) and each wing adopts it at its next
    upward zero crossing.

    ## Action Space

    ``Box(-1, 1, (4,), float32)``: normalised torque per wing; T_M,i = Const_motor · a_i (Eq. 2).

    | index | wing        |
    |-------|-------------|
    | 0     | fore-left   |
    | 1     | fore-right  |
    | 2     | hind-left   |
    | 3     | hind-right  |

    A non-finite action raises ``PlantInputError`` and is never integrated.

    ## Observation Space

    ``Box(-4, 4, (80,), float32)``, the state of Eq. 76 with M = 7, H = 3: eight pairs
    (o^n, a^n), oldest first, each [φ_1..φ_4 / (π/2), a_1..a_4], where a^n is the action applied
    over the step that ended at n; then the commands φ_exp for steps n..n+3, divided by π/2.

    ## Rewards

    r = -λ Σ_i |φ_exp,i - φ_i| with λ = 1/(2π) (Eq. 17): 0 for perfect tracking, -1 for a 90°
    error on all four wings.

    ## Starting State

    All wings at rest at their spring neutrals (x = 0); the reference starts at zero.

    ## Episode End

    Terminated when any |E_i| exceeds 90° (the wing hits the support: a damage event).
    Truncated by ``TimeLimit`` at 20,000 steps (10 s) when made through ``gymnasium.make``.

    ## Arguments

    ``gymnasium.make("crl2rt/TandemWing-v0", condition="load1-60hz", integrator=None,
    config=None, render_mode=None)``: ``condition`` is one of the six operating conditions
    (``load{1,2}-{20,40,60}hz``), ``integrator`` ``"fast"`` (default) or ``"radau"`` (the SciPy
    reference), ``config`` a ``Config`` to use instead of the shipped defaults, ``render_mode``
    None or ``"rgb_array"``.

    ``info`` holds ``cost``, ``errors`` (the four E_i, rad), ``damage`` and ``time``.

    ## Rendering

    ``"rgb_array"``: ``render()`` returns a 320 x 512 RGB uint8 frame with one panel per wing,
    φ_i against φ_exp,i over the last 0.1 s (200 steps), the ±90° damage limit marked
    (``plant/render.py``). ``render_fps`` is the control rate, one frame per step (2000).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 2000}

    def __init__(self, condition: str = "load1-60hz", integrator: str | None = None,
                 config: Config | None = None, render_mode: str | None = None) -> None:
        super().__init__()
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError("render_mode", render_mode,
                              f"valid render modes are None and {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self.cfg = config if config is not None else load_config(condition=condition)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.cfg.sim.dt)}
        self._traces = (WingTraces(self.cfg.sim.dt, self.cfg.task.damage_deg)
                        if render_mode == "rgb_array" else None)
        self.plant = Plant(self.cfg, integrator)
        self.cpg = CPG(self.cfg)
        self.state = StateBuilder(self.cfg.task)
        self._scale = self.cfg.task.cost_scale
        self._limit = damage_limit_rad(self.cfg.task.damage_deg)
        self._obs = np.zeros(self.cfg.task.state_dim)
        self._action = np.zeros(4)
        self.action_space = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)
        self.observation_space = spaces.Box(-OBS_BOUND, OBS_BOUND, (self.cfg.task.state_dim,),
                                            dtype=np.float32)

    def _observation(self) -> np.ndarray:
        self.state.build(self.cpg.window, self._obs)
        np.clip(self._obs, -OBS_BOUND, OBS_BOUND, out=self._obs)
        return self._obs.astype(np.float32)

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        cpg_seed = int(self.np_random.integers(2**63 - 1))
        self.cpg.reset(seed=cpg_seed)
        phi = self.plant.reset()
        self.state.reset(phi)
        errors = self.cpg.current - phi
        if self._traces is not None:
            self._traces.reset()
            self._traces.record(self.cpg.current, phi)
        return self._observation(), {"cost": 0.0, "errors": errors, "damage": False,
                                     "time": 0.0}

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        requested = np.asarray(action, dtype=np.float64)
        phi = self.plant.step(requested)  # refuses a non-finite or misshapen action
        np.clip(requested, -1.0, 1.0, out=self._action)  # the action actually applied
        self.cpg.advance()
        ref = self.cpg.current
        cost = tracking_cost(ref, phi, self._scale)
        damage = is_damage(ref, phi, self._limit)
        self.state.push(phi, self._action)
        if self._traces is not None:
            self._traces.record(ref, phi)
        info = {"cost": cost, "errors": ref - phi, "damage": damage, "time": self.plant.time}
        return self._observation(), -cost, damage, False, info

    def render(self) -> np.ndarray | None:
        """The ``rgb_array`` frame of the last 0.1 s; None (with Gymnasium's warning) without a mode."""
        if self._traces is None:
            gym.logger.warn("render() called without a render_mode; make the env with "
                            "render_mode='rgb_array'")
            return None
        return self._traces.frame()
