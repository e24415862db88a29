"""Uniform experience replay over preallocated tensors (FIFO overwrite).

A transition is the N-step tuple (obs (16,), action (6,) normalised to [-1, 1], ret,
next_obs (16,), done, discount); observations are stored already normalised, as the
original did. Sampling is uniform with replacement.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import torch

FIELDS = {"obs": 16, "action": 6, "ret": 0, "next_obs": 16, "done": 0, "discount": 0}
"""Stored fields and their widths (0: scalar per transition)."""


class ReplayBuffer:
    """FIFO buffer of ``capacity`` transitions held as float32 torch tensors."""

    def __init__(self, capacity: int):
        if capacity < 1:
            raise ValueError(f"replay capacity must be positive, got {capacity}")
        self.capacity = int(capacity)
        self.data = {k: torch.zeros((self.capacity, w) if w else (self.capacity,)) for k, w in FIELDS.items()}
        self.position = 0
        self.size = 0
        self.total_added = 0

    def __len__(self) -> int:
        return self.size

    def add(self, batch: dict[str, np.ndarray]) -> None:
        """Append M transitions given as arrays with leading dimension M."""
        m = len(batch["ret"])
        if m == 0:
            return
        if m > self.capacity:
            batch = {k: v[-self.capacity :] for k, v in batch.items()}
            m = self.capacity
        idx = (self.position + np.arange(m)) % self.capacity
        for k in FIELDS:
            self.data[k].numpy()[idx] = batch[k]  # a copy, cast to float32 (batch arrays may be read-only)
        self.position = int((self.position + m) % self.capacity)
        self.size = min(self.size + m, self.capacity)
        self.total_added += m

    def sample(self, batch_size: int, generator: torch.Generator | None = None) -> dict[str, torch.Tensor]:
        """A uniform batch (with replacement) of tensors keyed like :data:`FIELDS`."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        idx = torch.randint(self.size, (batch_size,), generator=generator)
        return {k: v[idx] for k, v in self.data.items()}

    # ---------------------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        """Write the filled part to ``path`` (.npz), atomically."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "wb") as f:
            np.savez(
                f,
                position=self.position,
                size=self.size,
                total_added=self.total_added,
                **{k: v[: self.size].numpy() for k, v in self.data.items()},
            )
        os.replace(tmp, path)

    def load(self, path: str | Path) -> None:
        """Restore from :meth:`save`'s file; a capacity change keeps the newest that fit."""
        with np.load(path) as f:
            size = int(f["size"])
            if size > self.capacity:
                raise ValueError(f"replay file {path} holds {size} transitions, more than capacity {self.capacity}")
            for k in FIELDS:
                self.data[k][:size] = torch.from_numpy(f[k])
            self.size = size
            self.position = int(f["position"]) % self.capacity
            self.total_added = int(f["total_added"])
