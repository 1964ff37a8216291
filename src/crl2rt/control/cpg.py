"""The reference: CPG flap commands (Eq. 1) with the paper's amplitude sampling rule.

phi_exp,i(t) = A_i sin(2 pi f t + phase_i). Every ``amplitude_hold_s`` a new amplitude is drawn
(with probability ``p_nominal`` the nominal 60 deg, else from {45, 47.5, ..., 75} deg weighted
by a normal pdf around the nominal) and each wing adopts it at its next upward zero crossing,
so the command stays continuous. ``hold_draw`` names the current hold's draw by its index in
``values``: the performance guard keeps the classical controller's cost per amplitude. The
generator runs ``lookahead`` steps ahead so the state can carry future commands (Eq. 76); it
is seeded, and sequential in the step index. The draws are ``Generator.choice``'s on the same
stream, made ``DRAW_BLOCK`` at a time so that no hold's step calls into NumPy.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from crl2rt.config import Config
from crl2rt.errors import ConfigError

N_WINGS = 4
DRAW_BLOCK = 1024  # amplitude draws made at once: 1 024 holds (512 s at the default hold)


def amplitude_table(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """The discrete amplitudes (rad) and their draw probabilities, nominal mass included."""
    r = cfg.reference
    n = int(round((r.amplitude_max_deg - r.amplitude_min_deg) / r.amplitude_step_deg)) + 1
    values_deg = r.amplitude_min_deg + r.amplitude_step_deg * np.arange(n)
    pdf = np.exp(-0.5 * ((values_deg - r.amplitude_nominal_deg) / r.amplitude_sd_deg) ** 2)
    probs = (1.0 - r.p_nominal) * pdf / pdf.sum()
    nominal = np.isclose(values_deg, r.amplitude_nominal_deg)
    if nominal.any():
        probs[nominal] += r.p_nominal
        return np.radians(values_deg), probs
    return (np.radians(np.append(values_deg, r.amplitude_nominal_deg)),
            np.append(probs, r.p_nominal))


class CPG:
    """Seeded reference generator; ``window`` holds commands for steps k .. k + lookahead."""

    def __init__(self, cfg: Config, seed: int | None = None, lookahead: int | None = None) -> None:
        self.dt = cfg.sim.dt
        self.freq = cfg.condition.frequency_hz
        self.phases = np.radians(np.asarray(cfg.reference.phases_deg, dtype=np.float64))
        self._phase_cycles = self.phases / (2 * math.pi)
        self.hold_steps = max(1, int(round(cfg.reference.amplitude_hold_s / self.dt)))
        self.values, self.probs = amplitude_table(cfg)
        # choice(n, p=probs) is this cdf's searchsorted of random(); random(n) is n of those
        self._cdf = self.probs.cumsum()
        self._cdf /= self._cdf[-1]
        self._values_list = self.values.tolist()
        self.lookahead = max(1, cfg.task.horizon if lookahead is None else lookahead)
        self._seed = cfg.seed if seed is None else seed
        self._ring = np.zeros((2 * (self.lookahead + 1), N_WINGS))  # doubled ring: window is a slice
        self._amp = np.zeros(N_WINGS)
        self._pending = np.full(N_WINGS, np.nan)
        self._cycle_prev = np.zeros(N_WINGS)
        self._draws = [0, 0]  # index in ``values`` of the draw of hold h, at h % 2
        if self.lookahead >= self.hold_steps:
            raise ConfigError("reference.amplitude_hold_s", cfg.reference.amplitude_hold_s,
                              f"must be longer than the lookahead of {self.lookahead} steps")
        self.reset()

    def reset(self, seed: int | None = None) -> None:
        """Back to step 0; a new ``seed`` changes the amplitude draws."""
        if seed is not None:
            self._seed = seed
        self.rng = np.random.default_rng(self._seed)
        self._ahead: list[int] = []  # draws made ahead, in stream order
        self._taken = 0
        self._amp[:] = self._draw(0)
        self._pending[:] = np.nan
        self._cycle_prev[:] = self._phase_cycles - 1e-12
        self.step = 0
        self._head = 0
        self._generated = -1
        for _ in range(self.lookahead + 1):
            self._generate_next()

    def _draw(self, hold: int) -> float:
        if self._taken == len(self._ahead):
            self._ahead = self._cdf.searchsorted(self.rng.random(DRAW_BLOCK), side="right").tolist()
            self._taken = 0
        index = self._ahead[self._taken]
        self._taken += 1
        self._draws[hold % 2] = index
        return self._values_list[index]

    def _generate_next(self) -> None:
        n = self._generated + 1
        draw = self._draw(n // self.hold_steps) if n > 0 and n % self.hold_steps == 0 else math.nan
        _generate(n, self.freq * self.dt, self._phase_cycles, self._cycle_prev, self._pending,
                  draw, self._amp, self._ring, n % (self.lookahead + 1), self.lookahead + 1)
        self._generated = n

    def advance(self) -> None:
        """Move to the next step (generates one more command at the far end)."""
        self.step += 1
        self._head = self.step % (self.lookahead + 1)
        self._generate_next()

    @property
    def window(self) -> np.ndarray:
        """Commands for steps k .. k + lookahead, rad, shape (lookahead + 1, 4): a view."""
        return self._ring[self._head : self._head + self.lookahead + 1]

    @property
    def current(self) -> np.ndarray:
        """phi_exp at the current step (rad, a view)."""
        return self._ring[self._head]

    @property
    def next(self) -> np.ndarray:
        """phi_exp at the next step (rad, a view)."""
        return self._ring[self._head + 1]

    @property
    def hold_draw(self) -> int:
        """The index in ``values`` of the amplitude drawn for the current step's hold (the wings
        adopt it at their next upward zero crossings, within a flap cycle of the hold's start)."""
        return self._draws[(self.step // self.hold_steps) % 2]

    @property
    def amplitudes(self) -> np.ndarray:
        """The amplitudes in force at the far end of the window (rad)."""
        return self._amp.copy()


@numba.njit(cache=True)
def _generate(n: int, cycles_per_step: float, phase_cycles: np.ndarray, cycle_prev: np.ndarray,
              pending: np.ndarray, draw: float, amp: np.ndarray, ring: np.ndarray, slot: int,
              half: int) -> None:
    """Command of step n into both halves of the doubled ring; a new ``draw`` (nan: none) is
    pending for every wing, and a pending amplitude is adopted at the wing's upward crossing."""
    if not math.isnan(draw):
        for i in range(N_WINGS):
            pending[i] = draw
    elapsed = cycles_per_step * n
    for i in range(N_WINGS):
        cycle = elapsed + phase_cycles[i]
        # an upward zero crossing: the cycle count passed an integer since the last step
        if math.floor(cycle) > math.floor(cycle_prev[i]) and not math.isnan(pending[i]):
            amp[i] = pending[i]
            pending[i] = math.nan
        cycle_prev[i] = cycle
        value = math.sin(cycle * (2 * math.pi)) * amp[i]
        ring[slot, i] = value
        ring[slot + half, i] = value
