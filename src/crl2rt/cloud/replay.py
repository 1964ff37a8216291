"""The replay buffer of SARSA tuples (s, a, r, s', a', done), preallocated, on the learner's device.

Built from the edge's transition rows (``protocol/rows.py``): consecutive rows k, k+1 of one
life make the tuple (s_k, a_k, r_k = c_{k+1}, s_{k+1}, a_{k+1}) whichever controller acted
(Eq. 41: the next action actually taken), ``done`` when row k+1 flags damage. A row after a
gap or after a damage reset starts a new chain. A ring of ``capacity`` tuples (2000, the
paper's); sampling is uniform with replacement from a seeded torch generator.
"""

from __future__ import annotations

import numpy as np
import torch

from crl2rt.protocol import rows as tr


class ReplayBuffer:
    """Ring buffer of SARSA tuples built from consecutive transition rows."""

    def __init__(self, capacity: int, state_dim: int, device: torch.device, seed: int = 0) -> None:
        self.capacity = capacity
        self.layout = tr.TransitionLayout(state_dim)
        self.device = device
        w = self.layout.width
        self._rows = torch.zeros((capacity, 2, w), dtype=torch.float32, device=device)
        self.size = 0
        self.head = 0
        self.added = 0
        self._prev = np.zeros(w)
        self._has_prev = False
        self.generator = torch.Generator(device=device)
        self.generator.manual_seed(seed)

    def observe(self, row: np.ndarray) -> bool:
        """Take the next transition row; True if it completed a tuple."""
        made = False
        if (self._has_prev and row[tr.STEP] == self._prev[tr.STEP] + 1
                and not self._prev[tr.DAMAGE]):
            pair = torch.from_numpy(np.stack((self._prev, row)).astype(np.float32))
            self._rows[self.head] = pair.to(self.device)
            self.head = (self.head + 1) % self.capacity
            self.size = min(self.size + 1, self.capacity)
            self.added += 1
            made = True
        self._prev[:] = row
        self._has_prev = True
        return made

    def sample(self, batch: int) -> dict[str, torch.Tensor]:
        """A batch of tuples: s, a, r, s2, a2, done (float32 tensors on the device)."""
        idx = torch.randint(0, self.size, (batch,), generator=self.generator, device=self.device)
        rows = torch.index_select(self._rows, 0, idx)  # = self._rows[idx], 4x faster here
        now, nxt = rows[:, 0], rows[:, 1]
        s, a = self.layout.state, self.layout.action
        return {"s": now[:, s], "a": now[:, a], "r": nxt[:, tr.COST], "s2": nxt[:, s],
                "a2": nxt[:, a], "done": nxt[:, tr.DAMAGE]}

    def state_dict(self) -> dict:
        return {"rows": self._rows.cpu(), "size": self.size, "head": self.head,
                "added": self.added, "prev": torch.from_numpy(self._prev.copy()),
                "has_prev": self._has_prev, "generator": self.generator.get_state()}

    def load_state_dict(self, state: dict) -> None:
        self._rows.copy_(state["rows"].to(self.device))
        self.size, self.head, self.added = int(state["size"]), int(state["head"]), int(state["added"])
        self._prev[:] = state["prev"].numpy()
        self._has_prev = bool(state["has_prev"])
        self.generator.set_state(state["generator"])
