"""The replay buffer of SARSA tuples (s, a, r, s', a', done), preallocated, on the learner's device.

Built from the edge's transition rows (``protocol/rows.py``): consecutive rows k, k+1 of one
life make the tuple (s_k, a_k, r_k = c_{k+1}, s_{k+1}, a_{k+1}) whichever controller acted
(Eq. 41: the next action actually taken), ``done`` when row k+1 flags damage. A row after a
gap or after a damage reset starts a new chain. A ring of ``capacity`` tuples (2000, the
paper's); sampling is uniform with replacement from a seeded torch generator. A batch is
gathered from strided views of the ring straight into contiguous buffers kept per batch size
([s, a] and [s', a'] whole, as the critic takes them), valid until the next ``sample`` of
its size.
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
        # on the CPU a tuple is written through a NumPy view of the ring (float64 to float32 as
        # astype rounds), without building tensors per row
        self._ring = self._rows.numpy() if self._rows.device.type == "cpu" else None
        self.size = 0
        self.head = 0
        self.added = 0
        self._prev = np.zeros(w)
        self._has_prev = False
        self.generator = torch.Generator(device=device)
        self.generator.manual_seed(seed)
        lay = self.layout
        assert lay.state.stop == lay.action.start  # [s, a] is one slice of a row
        sa = slice(lay.state.start, lay.action.stop)
        # what a batch gathers: [s, a] of row k, [s', a'] and r, done of row k + 1
        self._columns = {"sa": self._rows[:, 0, sa], "sa2": self._rows[:, 1, sa],
                         "r": self._rows[:, 1, tr.COST], "done": self._rows[:, 1, tr.DAMAGE]}
        self._batches: dict[int, dict[str, torch.Tensor]] = {}

    def observe(self, row: np.ndarray) -> bool:
        """Take the next transition row; True if it completed a tuple."""
        made = False
        if (self._has_prev and row[tr.STEP] == self._prev[tr.STEP] + 1
                and not self._prev[tr.DAMAGE]):
            ring = self._ring
            if ring is not None:
                ring[self.head, 0] = self._prev
                ring[self.head, 1] = row
            else:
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
        """A batch of tuples: s, a, r, s2, a2, done, and sa = [s, a], sa2 = [s2, a2] (float32
        on the device, in buffers that the next ``sample(batch)`` overwrites)."""
        if batch not in self._batches:
            self._batches[batch] = self._batch_buffers(batch)
        out = self._batches[batch]
        idx = torch.randint(0, self.size, (batch,), generator=self.generator, device=self.device)
        for name, column in self._columns.items():  # index_select: 4x faster than indexing here
            torch.index_select(column, 0, idx, out=out[name])
        return out

    def _batch_buffers(self, batch: int) -> dict[str, torch.Tensor]:
        n = self.layout.state.stop - self.layout.state.start
        with torch.inference_mode(False):  # normal tensors, whoever samples first
            out = {name: column.new_empty((batch, *column.shape[1:]))
                   for name, column in self._columns.items()}
            return {**out, "s": out["sa"][:, :n], "a": out["sa"][:, n:],
                    "s2": out["sa2"][:, :n], "a2": out["sa2"][:, n:]}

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
