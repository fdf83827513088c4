"""The transition schema, defined once: the replay row (m, s, z, a, r, s', z', terminated, skill) of DESIGN.md.

The collection path (:mod:`ebeac.rollout.behaviour`) builds rows of :data:`FIELDS`, the replay buffer
(:mod:`ebeac.rollout.buffer`) stores them, and a learner reads a :class:`Batch` of them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from torch import Tensor

FIELDS: dict[str, type] = {
    "m": np.int64,
    "s": np.float32,
    "z": np.float32,
    "a": np.float32,
    "r": np.float32,
    "next_s": np.float32,
    "next_z": np.float32,
    "terminated": np.float32,
    "skill": np.int64,
}
"""Every replay field and its numpy dtype, in :class:`Batch` order; ``s, z, a, next_s, next_z`` are vectors."""
VECTOR_FIELDS = ("s", "z", "a", "next_s", "next_z")


class Batch(NamedTuple):
    """A minibatch on the learner's device. Shapes: ``B`` rows; ``m, skill: (B,) int64``, rest float32."""

    m: Tensor
    """Which policy collected the row: 0 = π_s, 1 = π_z (Eq. 5)."""
    s: Tensor
    """State ``(B, ds)``."""
    z: Tensor
    """Heuristic features ``(B, dz)`` (``dz`` may be 0)."""
    a: Tensor
    """Action ``(B, A)`` in env units."""
    r: Tensor
    """Environment reward ``(B,)``."""
    next_s: Tensor
    """Next state ``(B, ds)`` (the true final observation at episode end)."""
    next_z: Tensor
    """Next heuristic features ``(B, dz)``."""
    terminated: Tensor
    """1.0 when s' is terminal (no bootstrap); truncation is 0.0 (bootstrap through time limits)."""
    skill: Tensor
    """DIAYN skill index of the episode (0 without DIAYN)."""


assert tuple(Batch._fields) == tuple(FIELDS), "Batch and FIELDS must list the same fields in the same order"


def as_rows(n: int, **columns) -> dict[str, np.ndarray]:
    """``n`` transitions as arrays of the schema's dtypes (vectors ``(n, dim)``, the rest ``(n,)``); ``KeyError``
    naming any missing field."""
    missing = sorted(set(FIELDS) - set(columns))
    if missing:
        raise KeyError(f"missing replay fields {missing}")
    out = {}
    for name, dtype in FIELDS.items():
        value = np.array(columns[name], dtype=dtype)  # a copy: the caller may reuse its arrays
        out[name] = value.reshape(n, -1) if name in VECTOR_FIELDS else value.reshape(n)
    return out
