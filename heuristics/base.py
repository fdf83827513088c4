"""What every heuristic family is made of: :class:`Heuristic` (a named pure function of the observation) and the
per-observation :class:`Scratch` that a :class:`~heuristics.registry.HeuristicSet` computes once for all families.

Kept apart from :mod:`heuristics.registry` so that :mod:`heuristics.families` (which defines the families) and the
registry (which looks them up) import this module, not each other.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from models.scene import CUBE_SIZE_M

from .kinematics import Kinematics
from .view import V0, TaskView, box_vertices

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
