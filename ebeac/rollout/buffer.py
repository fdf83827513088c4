"""Preallocated replay buffer shared by all learners; its rows are :mod:`ebeac.transitions`' schema."""

from __future__ import annotations

import numpy as np
import torch

from ebeac.transitions import FIELDS as _FIELDS
from ebeac.transitions import Batch


class ReplayBuffer:
    """Ring buffer of numpy arrays with its own seeded ``np.random.Generator`` for sampling.

    ``np.zeros`` only commits memory pages as rows are written, so a large capacity costs nothing up front.
    """

    def __init__(self, capacity: int, state_dim: int, heuristic_dim: int, action_dim: int, seed: int) -> None:
        self.capacity = capacity
        self.dims = {"s": state_dim, "z": heuristic_dim, "a": action_dim, "next_s": state_dim, "next_z": heuristic_dim}
        self.data: dict[str, np.ndarray] = {
            name: np.zeros((capacity, self.dims[name]) if name in self.dims else (capacity,), dtype=dtype)
            for name, dtype in _FIELDS.items()
        }
        self.pos = 0
        self.size = 0
        self.rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return self.size

    def add(self, **rows: np.ndarray) -> None:
        """Append ``n`` rows; every field in :class:`Batch` is required, each with leading dim ``n``."""
        missing = set(_FIELDS) - set(rows)
        if missing:
            raise KeyError(f"missing replay fields {sorted(missing)}")
        n = len(rows["r"])
        idx = (self.pos + np.arange(n)) % self.capacity
        for name, value in rows.items():
            self.data[name][idx] = value
        self.pos = int((self.pos + n) % self.capacity)
        self.size = int(min(self.size + n, self.capacity))

    def sample_indices(self, batch_size: int) -> np.ndarray:
        return self.rng.integers(0, self.size, size=batch_size)

    def sample(self, batch_size: int, device: torch.device | str = "cpu") -> Batch:
        """Uniform minibatch over all stored rows, whoever collected them."""
        idx = self.sample_indices(batch_size)
        return Batch(**{name: torch.from_numpy(arr[idx]).to(device) for name, arr in self.data.items()})

    def column(self, name: str) -> np.ndarray:
        """The stored rows of one field, oldest first (a copy)."""
        if self.size < self.capacity:
            return self.data[name][: self.size].copy()
        return np.concatenate([self.data[name][self.pos :], self.data[name][: self.pos]])

    def state_dict(self) -> dict:
        """Stored rows in memory order (as torch tensors, so ``torch.load(weights_only=True)`` accepts them), the
        write position and the sampling RNG: loading reproduces every later sample exactly."""
        return {
            "capacity": self.capacity,
            "dims": dict(self.dims),
            "size": self.size,
            "pos": self.pos,
            "rng": self.rng.bit_generator.state,
            "rows": {name: torch.from_numpy(self.data[name][: self.size].copy()) for name in _FIELDS},
        }

    def load_state_dict(self, state: dict) -> None:
        if state["dims"] != self.dims:
            raise ValueError(f"replay buffer dims {state['dims']} do not match {self.dims}")
        size, pos = int(state["size"]), int(state["pos"])
        wrapped = size == int(state["capacity"]) and pos != 0
        if size > self.capacity or (wrapped and self.capacity != int(state["capacity"])):
            raise ValueError(f"checkpoint buffer (capacity {state['capacity']}) does not fit capacity {self.capacity}")
        for name in _FIELDS:
            rows = state["rows"][name].numpy()
            if rows.shape[0] != size:
                raise ValueError(f"replay field {name!r} has {rows.shape[0]} rows, expected {size}")
            self.data[name][:size] = rows
        self.size = size
        self.pos = pos % self.capacity
        self.rng.bit_generator.state = state["rng"]
