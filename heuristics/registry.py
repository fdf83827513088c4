"""The heuristic registry: named families z_k = f_k(s), and ordered sets of them (z = [f_1(s), ..., f_K(s)]).

Paper Sec. 4.1.2: the heuristic information z is a function of the state s. Here every family reads
only the flat observation (:data:`models.observation.OBSERVATION_LAYOUT`): joint and finger positions,
cube pose and target; kinematics are recomputed with Pinocchio (:class:`~heuristics.kinematics.Kinematics`),
never read from the simulator.

A :class:`HeuristicSet` computes the per-observation quantities every family needs once (forward
kinematics of the observed joints, cube rotation, the cube in the TCP frame: a :class:`Scratch`) and
passes them to each family in turn.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import numpy as np

from . import families
from .base import CUBE_HALF_M, Heuristic, HeuristicFn, Scratch, quat_to_matrix
from .kinematics import Kinematics
from .view import V0, TaskView

log = logging.getLogger(__name__)

__all__ = ["CUBE_HALF_M", "Heuristic", "HeuristicFn", "HeuristicSet", "Scratch", "available", "get", "quat_to_matrix"]


def _registry() -> dict[str, Heuristic]:
    return families.REGISTRY


def available() -> list[str]:
    """Names of the registered heuristic families, in their canonical order (``"all"`` selects them all)."""
    return list(_registry())


def get(name: str) -> Heuristic:
    """The registered family ``name``; ``ValueError`` naming the valid ones if unknown."""
    reg = _registry()
    if name not in reg:
        raise ValueError(f"unknown heuristic {name!r}; valid: {', '.join(reg)} (or 'all')")
    return reg[name]


class HeuristicSet:
    """An ordered set of heuristic families: ``z = concat(f_1(s), ..., f_K(s))``.

    ``__call__`` takes one observation ``(D,)`` -> ``(dim,)`` or a batch ``(N, D)`` -> ``(N, dim)``, float32, where
    ``D = view.dim`` (39 for v0). Forward kinematics is computed once per observation and shared (:class:`Scratch`).
    Values are not clipped here (they lie within ``low``/``high`` by construction; the wrapper clips).
    """

    def __init__(self, heuristics: Sequence[Heuristic], kin: Kinematics | None = None, view: TaskView = V0):
        if not heuristics:
            raise ValueError(f"a heuristic set needs at least one family; valid: {', '.join(available())} (or 'all')")
        self.heuristics = tuple(heuristics)
        self.kin = kin if kin is not None else Kinematics()
        self.names = tuple(h.name for h in self.heuristics)
        self.component_names = tuple(c for h in self.heuristics for c in h.components)
        self.dim = len(self.component_names)
        self.low = np.concatenate([h.low for h in self.heuristics]).astype(np.float32)
        self.high = np.concatenate([h.high for h in self.heuristics]).astype(np.float32)
        self.slices = {}
        start = 0
        for h in self.heuristics:
            self.slices[h.name] = slice(start, start + h.dim)
            start += h.dim
        self._parts = tuple((h.fn, self.slices[h.name]) for h in self.heuristics)
        self.view = view
        """The task's active object and goal in its observation (:mod:`heuristics.view`)."""
        self._scratch = Scratch(view)

    @classmethod
    def parse(cls, spec: str, kin: Kinematics | None = None, view: TaskView = V0) -> HeuristicSet:
        """``"distance,alignment,grasp"`` -> that ordered set; ``"all"`` -> every family.

        Raises ``ValueError`` (naming the valid families) for an empty spec, an unknown or a repeated name.
        """
        valid = available()
        names = [n.strip() for n in str(spec).split(",") if n.strip()]
        if not names:
            raise ValueError(f"empty heuristic set {spec!r}; valid: {', '.join(valid)} (or 'all')")
        if names == ["all"]:
            names = valid
        seen = set()
        for n in names:
            if n not in valid:
                raise ValueError(f"unknown heuristic {n!r} in {spec!r}; valid: {', '.join(valid)} (or 'all')")
            if n in seen:
                raise ValueError(f"heuristic {n!r} repeated in {spec!r}; valid: {', '.join(valid)} (or 'all')")
            seen.add(n)
        return cls([get(n) for n in names], kin, view)

    @property
    def spec(self) -> str:
        return ",".join(self.names)

    def __repr__(self) -> str:
        return f"HeuristicSet({self.spec!r}, dim={self.dim})"

    def _one(self, obs: np.ndarray, out: np.ndarray) -> None:
        kin, s = self.kin, self._scratch
        s.load(kin, obs)
        for fn, sl in self._parts:
            fn(kin, obs, s, out[sl])

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs)
        n = self.view.dim
        if obs.ndim == 1 and obs.shape[0] == n:
            out = np.empty(self.dim, np.float32)
            self._one(obs, out)
            return out
        if obs.ndim == 2 and obs.shape[1] == n:
            out = np.empty((obs.shape[0], self.dim), np.float32)
            for i in range(obs.shape[0]):
                self._one(obs[i], out[i])
            return out
        raise ValueError(f"observation must have shape ({n},) or (N, {n}), got {obs.shape}")
