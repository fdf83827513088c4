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

import dataclasses
import logging
from collections.abc import Callable, Sequence

import numpy as np

from models.scene import CUBE_SIZE_M

from .kinematics import Kinematics
from .view import V0, TaskView, box_vertices

log = logging.getLogger(__name__)

CUBE_HALF_M = CUBE_SIZE_M / 2

HeuristicFn = Callable[..., np.ndarray]
"""``fn(kin, obs, scratch=None, out=None) -> (dim,) float32``; ``scratch`` / ``out`` are optional speed-ups."""


@dataclasses.dataclass(frozen=True)
class Heuristic:
    """One heuristic family: a pure function of the observation with named, bounded components."""

    name: str
    """Registry key, e.g. ``"distance"``."""
    dim: int
    """Number of components."""
    components: tuple[str, ...]
    """Component names carrying their units (``tcp_to_cube_m``, ``yaw_error_rad``, ``*_bool`` for 0/1)."""
    low: np.ndarray
    """Finite lower bounds ``(dim,)`` float32."""
    high: np.ndarray
    """Finite upper bounds ``(dim,)`` float32."""
    fn: HeuristicFn
    """``fn(kin, obs, scratch=None, out=None)``: reads ``obs`` (39,) only; writes and returns ``out`` (dim,)."""
    knowledge: str
    """What human knowledge it encodes (one paragraph; shown by ``python -m heuristics``)."""

    def __post_init__(self):
        low = np.asarray(self.low, np.float32).reshape(-1)
        high = np.asarray(self.high, np.float32).reshape(-1)
        object.__setattr__(self, "low", low)
        object.__setattr__(self, "high", high)
        object.__setattr__(self, "components", tuple(self.components))
        if not (len(self.components) == self.dim == low.size == high.size):
            raise ValueError(f"heuristic {self.name!r}: dim, components and bounds disagree")
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(low <= high)):
            raise ValueError(f"heuristic {self.name!r}: bounds must be finite with low <= high")

    def __call__(self, kin: Kinematics, obs: np.ndarray) -> np.ndarray:
        """``fn(kin, obs)`` for one observation ``(39,)``."""
        return self.fn(kin, np.asarray(obs), None, None)


class Scratch:
    """Per-observation quantities shared by the families of a set (filled once by :meth:`load`).

    Attributes (float64): ``q`` (8,) joint + finger positions; ``p_WT``, ``R_WT``: TCP pose from Pinocchio FK
    of ``q``; ``p_WC``, ``R_WC``: cube pose (quaternion normalised); ``p_WTarget``; ``p_TC_T``: cube centre
    in the TCP frame; ``R_TC``; ``half_T``: half-extents of the cube's bounding box along the TCP axes.
    ``memo``: per-observation results families share (grasp signals, waypoint IK), cleared by ``load``.
    """

    __slots__ = (
        *("q", "p_WT", "R_WT", "p_WC", "R_WC", "p_WTarget", "p_TC_T", "R_TC", "half_T", "memo"),
        *("view", "half", "verts_C", "com_C"),
    )

    def __init__(self, view: TaskView = V0):
        self.view = view
        """Where the active object and the goal lie in the observation (:mod:`heuristics.view`); v0's by default."""
        self.half = np.array(view.half)
        self.verts_C = box_vertices(view.half)
        self.com_C = np.array(view.com_const, float)
        """The active object's CoM in its frame: read from the observation where it carries it."""
        self.q = np.zeros(8)
        self.p_WT = np.zeros(3)
        self.R_WT = np.eye(3)
        self.p_WC = np.zeros(3)
        self.R_WC = np.eye(3)
        self.p_WTarget = np.zeros(3)
        self.p_TC_T = np.zeros(3)
        self.R_TC = np.eye(3)
        self.half_T = np.zeros(3)
        self.memo: dict = {}

    def load(self, kin: Kinematics, obs: np.ndarray) -> Scratch:
        """Fill from one observation (one Pinocchio FK call)."""
        v, q = self.view, self.q
        q[:6] = obs[v.joint_pos]
        q[6:] = obs[v.finger_pos]
        kin.forward(q)
        X_WT = kin.data.oMf[kin.tcp_id]
        self.p_WT[:] = X_WT.translation
        self.R_WT[:] = X_WT.rotation
        self.p_WC[:] = obs[v.obj_pos]
        quat_to_matrix(obs[v.obj_quat], self.R_WC)
        v.goal_point(obs, self.p_WTarget)
        if v.obj_com is not None:
            self.com_C[:] = obs[v.obj_com]
        np.dot(self.R_WT.T, self.p_WC - self.p_WT, out=self.p_TC_T)
        np.dot(self.R_WT.T, self.R_WC, out=self.R_TC)
        if v.is_cube:  # v0's arithmetic, bit for bit
            np.abs(self.R_TC).sum(axis=1, out=self.half_T)
            self.half_T *= self.half[0]
        else:
            np.dot(np.abs(self.R_TC), self.half, out=self.half_T)
        self.memo.clear()
        return self

    def lowest_z(self) -> float:
        """Height of the active object's lowest corner, m (from its observed pose)."""
        if self.view.is_cube:
            return float(self.p_WC[2]) - float(self.half[0]) * float(np.abs(self.R_WC[2]).sum())
        return float(self.p_WC[2]) - float(np.abs(self.R_WC[2]) @ self.half)


def quat_to_matrix(wxyz: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Rotation matrix of a (w, x, y, z) quaternion, normalised first (identity for a zero quaternion)."""
    w, x, y, z = (float(v) for v in wxyz)
    n = w * w + x * x + y * y + z * z
    out = np.empty((3, 3)) if out is None else out
    if n < 1e-12:
        out[:] = np.eye(3)
        return out
    s = 2.0 / n
    out[0, 0], out[0, 1], out[0, 2] = 1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)
    out[1, 0], out[1, 1], out[1, 2] = s * (x * y + w * z), 1 - s * (x * x + z * z), s * (y * z - w * x)
    out[2, 0], out[2, 1], out[2, 2] = s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x * x + y * y)
    return out


def _registry() -> dict[str, Heuristic]:
    from . import families  # imported lazily: families imports this module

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
