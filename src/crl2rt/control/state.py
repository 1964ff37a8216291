"""The network state of Eq. 76, built from a preallocated history, allocation-free.

    s_n = [(o^{n-M}, a^{n-M}), ..., (o^n, a^n), E^n, ..., E^{n+H}]

o^n are the four flap angles at step n, a^n the action applied over the step that ended at n,
E^{n+j} the CPG commands for steps n..n+H. With M = 7, H = 3: 8 * 8 + 4 * 4 = 80 values.
Angles and commands are divided by ``task.angle_scale_rad`` (pi/2), actions are already in
[-1, 1]. Layout of the vector: pair blocks oldest first, each [o1..o4, a1..a4], then the
commands, step-major, wing-minor. One implementation serves the env and the edge.
"""

from __future__ import annotations

import numba
import numpy as np

from crl2rt.config import TaskConfig

PAIR = 8  # 4 angles + 4 actions


class StateBuilder:
    """Keeps the last M+1 (o, a) pairs in a doubled ring and writes Eq. 76 into a buffer."""

    def __init__(self, task: TaskConfig) -> None:
        self.pairs = task.history + 1
        self.commands = task.horizon + 1
        self.dim = task.state_dim
        self.inv_scale = 1.0 / task.angle_scale_rad
        self._ring = np.zeros(2 * self.pairs * PAIR)
        self._head = 0  # index of the oldest pair
        self._zero = np.zeros(4)

    def reset(self, phi: np.ndarray) -> None:
        """Fill the history with the resting pair (phi, zero action)."""
        for k in range(self.pairs):
            self._write(k, phi, None)
        self._head = 0

    def _write(self, slot: int, phi: np.ndarray, action: np.ndarray | None) -> None:
        _write_pair(self._ring, slot, self.pairs, phi, self._zero if action is None else action,
                    self.inv_scale)

    def push(self, phi: np.ndarray, applied_action: np.ndarray) -> None:
        """Append (o^n, a^n): the new angles and the action that produced them."""
        _write_pair(self._ring, self._head, self.pairs, phi, applied_action, self.inv_scale)
        self._head = (self._head + 1) % self.pairs

    def build(self, commands: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write the state into ``out`` (shape (dim,)); ``commands`` is (H+1, 4) rad."""
        _build(self._ring, self._head, self.pairs, commands, self.commands, self.inv_scale, out)
        return out


@numba.njit(cache=True)
def _write_pair(ring: np.ndarray, slot: int, pairs: int, phi: np.ndarray, action: np.ndarray,
                inv_scale: float) -> None:
    for base in (slot * PAIR, (slot + pairs) * PAIR):  # both halves of the doubled ring
        for i in range(4):
            ring[base + i] = phi[i] * inv_scale
            ring[base + 4 + i] = action[i]


@numba.njit(cache=True)
def _build(ring: np.ndarray, head: int, pairs: int, commands: np.ndarray, n_commands: int,
           inv_scale: float, out: np.ndarray) -> None:
    n_hist = pairs * PAIR
    start = head * PAIR
    for j in range(n_hist):
        out[j] = ring[start + j]
    for r in range(n_commands):
        for i in range(4):
            out[n_hist + 4 * r + i] = commands[r, i] * inv_scale
