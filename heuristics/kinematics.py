"""Pinocchio kinematics of the composed UR3 + gripper (the same URDF Drake loads), for z = f(s).

Conventions (Pinocchio's, see ``examples/inverse-kinematics.py``): :attr:`Kinematics.model` describes the
robot and is shared; :attr:`Kinematics.data` is this object's scratch (:meth:`Kinematics.spawn` makes
another object with its own data on the same model). Poses are named for the frames they relate
(``X_WT``: pose of the TCP frame T in the world W), and every Jacobian takes its reference frame as an
explicit argument.

Configurations: every method taking ``q`` accepts either the six UR3 arm joints ``(6,)`` (the fingers
are then taken at 0, closed; no arm-side frame depends on them) or the full Pinocchio configuration
``(8,)``: six arm joints, then ``left_finger_joint``, ``right_finger_joint`` (the observation's
``finger_pos``). Not thread-safe: one :class:`Kinematics` per thread (``spawn`` is cheap).
"""

from __future__ import annotations

import functools
import logging
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from models import robot as robot_model

log = logging.getLogger(__name__)

R_WTCP_DOWN = robot_model.R_WTCP_DOWN
"""Top-down TCP orientation (defined in :mod:`models.robot`, shared with the env's ee_delta control)."""
HOME_TCP_M = np.array([0.25, 0.11, 0.22])
"""Where the canonical IK seed :attr:`Kinematics.home_q` puts the TCP (top-down), m: mid-workspace."""


class IKResult(NamedTuple):
    """Outcome of :meth:`Kinematics.ik`."""

    q: np.ndarray
    """Arm joints ``(6,)`` of the last iterate (the solution if ``success``), within the joint limits."""
    success: bool
    """Both errors within tolerance."""
    iterations: int
    """Damped least-squares iterations taken (0: the seed already solved it)."""
    position_error_m: float
    """``|p_WT(q) - p_des|``."""
    rotation_error_rad: float
    """Angle of ``R_des R_WT(q)^T`` (0 when the orientation is free)."""


@functools.lru_cache(maxsize=4)
def load_model(urdf_path: str | None = None) -> pin.Model:
    """The Pinocchio model of the composed URDF (built once per path and shared)."""
    path = str(urdf_path or robot_model.robot_urdf_path())
    model = pin.buildModelFromUrdf(path)
    log.debug("loaded %s: nq=%d", path, model.nq)
    return model


def chain_offsets(model: pin.Model) -> list[float]:
    """Lengths of the fixed offsets along the arm: joint i -> joint i+1 (i = 1..5), then wrist_3 -> tcp, m."""
    offsets = [float(np.linalg.norm(model.jointPlacements[j].translation)) for j in range(2, 7)]
    tcp = model.frames[model.getFrameId(robot_model.TCP_FRAME)]
    if tcp.parentJoint != 6:
        raise ValueError("expected the tcp frame on the sixth joint (wrist_3)")
    offsets.append(float(np.linalg.norm(tcp.placement.translation)))
    return offsets


class Kinematics:
    """UR3 + gripper kinematics: FK, frame Jacobians, damped least-squares IK, manipulability.

    Attributes: ``model`` (shared ``pin.Model``), ``data`` (own ``pin.Data``), ``tcp_id`` / ``gripper_id``
    (frame ids of ``tcp`` and ``gripper_base``), ``R_GT`` (the tcp frame's fixed orientation in the palm
    frame), ``arm_lower`` / ``arm_upper`` (arm joint limits ``(6,)``, rad), ``max_reach_m`` (a rigorous upper
    bound of the TCP's distance from the shoulder, by the triangle inequality over the chain's fixed
    offsets), ``home_q`` (canonical top-down IK seed), ``ik_cache`` (:class:`IKCache`, own per object).
    """

    def __init__(self, model: pin.Model | None = None, urdf_path: str | None = None):
        self.model = model if model is not None else load_model(urdf_path)
        self.data = self.model.createData()
        m = self.model
        if m.nq != 8:
            raise ValueError(f"expected the UR3 + gripper model with nq = 8, got nq = {m.nq}")
        self.tcp_id = m.getFrameId(robot_model.TCP_FRAME)
        self.gripper_id = m.getFrameId(robot_model.GRIPPER_FRAME)
        self.arm_lower = m.lowerPositionLimit[:6].copy()
        self.arm_upper = m.upperPositionLimit[:6].copy()
        self._q = np.zeros(m.nq)
        # Max reach: |p_WT - o_shoulder| <= sum of the fixed offsets from joint 2 on, plus the TCP's.
        self.max_reach_m = float(sum(chain_offsets(m)))
        self.shoulder_W = m.jointPlacements[1].translation.copy()
        pin.framesForwardKinematics(m, self.data, self._q)
        self.R_GT = (self.data.oMf[self.gripper_id].inverse() * self.data.oMf[self.tcp_id]).rotation.copy()
        self.home_q = self._solve_home()
        self.ik_cache = IKCache(self)

    def spawn(self) -> Kinematics:
        """Another :class:`Kinematics` sharing this model (and its home seed), with its own data."""
        other = object.__new__(Kinematics)
        other.__dict__.update(self.__dict__)
        other.data = self.model.createData()
        other._q = np.zeros(self.model.nq)
        other.ik_cache = IKCache(other)
        return other

    # ------------------------------------------------------------------ configurations and FK
    def full_q(self, q: np.ndarray) -> np.ndarray:
        """The Pinocchio configuration ``(8,)`` for ``q`` (6,) (fingers 0) or (8,). Returns a scratch view."""
        q = np.asarray(q, dtype=float)
        if q.shape == (6,):
            self._q[:6] = q
            self._q[6:] = 0.0
        elif q.shape == (8,):
            self._q[:] = q
        else:
            raise ValueError(f"q must have shape (6,) arm joints or (8,) arm + fingers, got {q.shape}")
        return self._q

    def forward(self, q: np.ndarray) -> None:
        """Forward kinematics into :attr:`data` (joint placements and the tcp frame)."""
        pin.forwardKinematics(self.model, self.data, self.full_q(q))
        pin.updateFramePlacement(self.model, self.data, self.tcp_id)

    def tcp_pose(self, q: np.ndarray) -> pin.SE3:
        """``X_WT``: the pose of the ``tcp`` frame in the world for configuration ``q`` (a copy)."""
        self.forward(q)
        return pin.SE3(self.data.oMf[self.tcp_id])

    def frame_id(self, frame: str | int) -> int:
        """The id of a frame given by name (or id); ``ValueError`` for an unknown name."""
        if isinstance(frame, int):
            return frame
        if not self.model.existFrame(frame):
            raise ValueError(f"no frame {frame!r} in the model")
        return self.model.getFrameId(frame)

    def frame_pose(self, q: np.ndarray, frame: str | int) -> pin.SE3:
        """``X_WF`` of any frame of the model (name or id), a copy."""
        fid = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, self.full_q(q))
        return pin.SE3(self.data.oMf[fid])

    def frame_jacobian(self, q: np.ndarray, frame: str | int, *, reference: pin.ReferenceFrame) -> np.ndarray:
        """Frame Jacobian ``(6, 8)``, rows (linear; angular) in ``reference`` (e.g. ``pin.LOCAL_WORLD_ALIGNED``)."""
        fid = self.frame_id(frame)
        return pin.computeFrameJacobian(self.model, self.data, self.full_q(q), fid, reference)

    def tcp_jacobian(self, q: np.ndarray, *, reference: pin.ReferenceFrame) -> np.ndarray:
        """TCP Jacobian over the six arm joints ``(6, 6)``, rows (linear; angular) in ``reference``.

        The finger columns are zero for the tcp frame (it is fixed to the palm), so they are dropped.
        """
        return self.frame_jacobian(q, self.tcp_id, reference=reference)[:, :6]

    def manipulability(self, q: np.ndarray, rows: str = "full") -> float:
        """Yoshikawa manipulability ``sqrt(det(J J^T))`` of the TCP over the arm joints.

        ``rows="full"``: the 6x6 Jacobian (``= |det J|``, m^3); ``"linear"``: its 3 translational rows (m^3).
        Invariant to the choice of reference orientation, so ``LOCAL_WORLD_ALIGNED`` is used.
        """
        J = self.tcp_jacobian(q, reference=pin.LOCAL_WORLD_ALIGNED)
        if rows == "linear":
            J = J[:3]
        elif rows != "full":
            raise ValueError(f"rows must be 'full' or 'linear', got {rows!r}")
        return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))

    def joint_limit_margin(self, q: np.ndarray) -> float:
        """Smallest distance of an arm joint to its limit, rad (negative when a limit is exceeded)."""
        q6 = np.asarray(q, dtype=float)[:6]
        return float(min(np.min(q6 - self.arm_lower), np.min(self.arm_upper - q6)))

    def within_reach_bound(self, p_WT: np.ndarray) -> bool:
        """Necessary condition for IK: ``p_WT`` is no farther from the shoulder than :attr:`max_reach_m`."""
        return bool(np.linalg.norm(np.asarray(p_WT) - self.shoulder_W) <= self.max_reach_m)

    # ------------------------------------------------------------------ IK
    def ik(
        self,
        p_WT_des: np.ndarray,
        q0: np.ndarray | None = None,
        *,
        top_down: bool = False,
        R_WT_des: np.ndarray | None = None,
        tol_m: float = 1e-4,
        tol_rad: float = 1e-3,
        max_iter: int = 100,
        damping: float = 1e-6,
        max_step_rad: float = 0.3,
    ) -> IKResult:
        """Damped least-squares IK of the TCP position (and orientation), within the joint limits.

        Each iterate ``q <- clip(q + J^T (J J^T + damping I)^-1 e, lower, upper)`` with ``J`` the TCP
        Jacobian in ``LOCAL_WORLD_ALIGNED`` (world-aligned axes at the TCP, so that ``e`` is the world
        position error and, with an orientation, the world-frame rotation error ``log3(R_des R^T)``) and
        the step clipped to ``max_step_rad`` per joint. ``top_down=True`` asks for :data:`R_WTCP_DOWN`;
        ``R_WT_des`` for any orientation; neither: position only (3 rows). Warm start: ``q0`` (6,)
        (default :attr:`home_q`); returns at iteration 0 if the seed already solves it. Goals beyond
        :attr:`max_reach_m` fail at once.
        """
        if top_down and R_WT_des is None:
            R_WT_des = R_WTCP_DOWN
        p_des = np.asarray(p_WT_des, dtype=float)
        q = np.clip(np.array(self.home_q if q0 is None else q0, dtype=float)[:6], self.arm_lower, self.arm_upper)
        reachable = self.within_reach_bound(p_des)
        model, data, fid = self.model, self.data, self.tcp_id
        qf = self._q
        qf[6:] = 0.0
        n_rows = 3 if R_WT_des is None else 6
        eye = damping * np.eye(n_rows)
        err = np.zeros(n_rows)
        it = 0
        while True:
            qf[:6] = q
            pin.forwardKinematics(model, data, qf)
            X = pin.updateFramePlacement(model, data, fid)
            err[:3] = p_des - X.translation
            e_pos = float(np.linalg.norm(err[:3]))
            e_rot = 0.0
            if n_rows == 6:
                err[3:] = pin.log3(R_WT_des @ X.rotation.T)
                e_rot = float(np.linalg.norm(err[3:]))
            ok = e_pos <= tol_m and e_rot <= tol_rad
            if ok or it >= max_iter or not reachable:
                return IKResult(q, ok, it, e_pos, e_rot)
            J = pin.computeFrameJacobian(model, data, qf, fid, pin.LOCAL_WORLD_ALIGNED)[:n_rows, :6]
            dq = J.T @ np.linalg.solve(J @ J.T + eye, err)
            np.clip(dq, -max_step_rad, max_step_rad, out=dq)
            q = np.clip(q + dq, self.arm_lower, self.arm_upper)
            it += 1

    def _solve_home(self) -> np.ndarray:
        res = self.ik(HOME_TCP_M, np.array(robot_model.HOME_Q), top_down=True, tol_m=1e-9, tol_rad=1e-9, max_iter=200)
        if not res.success:
            log.warning("home IK did not converge (%.2e m, %.2e rad)", res.position_error_m, res.rotation_error_rad)
        return res.q.copy()


class IKCache:
    """Warm starts for the waypoint IK of the heuristics (``pregrasp``, ``grasp``, ``target``).

    Keyed by (waypoint name, the 1 cm cell of the goal): within an episode the cube rests and the target
    is fixed, so each phase's waypoint keeps hitting one cell. A lookup always runs :meth:`Kinematics.ik`
    (top-down) from the cell's stored solution, or from the canonical :attr:`Kinematics.home_q` on a
    miss; the stored seed only saves iterations (0 when it already solves the new goal within
    tolerance), so the returned solution solves the goal within ``tol_m`` / ``tol_rad`` whatever the
    cache holds, and normally in the same branch as a cold solve from ``home_q`` (seeds come from
    nearby goals): a cold and a cached solution differ by at most the IK tolerance in task space
    (``tests/test_heuristics.py::test_ik_cache_does_not_change_results``). No per-observation state is
    kept, so batches mixing episodes are safe (they only miss more). Bounded to ``max_entries``
    (cleared when full). Not thread-safe (one per :class:`Kinematics`).
    """

    def __init__(self, kin: Kinematics, cell_m: float = 0.01, max_entries: int = 4096, **ik_kwargs):
        self.kin = kin
        self.cell_m = cell_m
        self.max_entries = max_entries
        self.ik_kwargs = {"top_down": True, "tol_m": 1e-4, "tol_rad": 1e-3, "max_iter": 100, **ik_kwargs}
        self._seeds: dict[tuple, np.ndarray] = {}
        self.hits = 0
        self.misses = 0

    def solve(self, name: str, p_WT_des: np.ndarray) -> IKResult:
        """Top-down IK for waypoint ``name`` at ``p_WT_des``, warm-started from the cache."""
        c = self.cell_m
        key = (name, int(np.floor(p_WT_des[0] / c)), int(np.floor(p_WT_des[1] / c)), int(np.floor(p_WT_des[2] / c)))
        seed = self._seeds.get(key)
        if seed is None:
            self.misses += 1
            res = self.kin.ik(p_WT_des, self.kin.home_q, **self.ik_kwargs)
        else:
            self.hits += 1
            res = self.kin.ik(p_WT_des, seed, **self.ik_kwargs)
        if res.success:
            if len(self._seeds) >= self.max_entries:
                self._seeds.clear()
            self._seeds[key] = res.q
        return res

    def clear(self) -> None:
        self._seeds.clear()
        self.hits = self.misses = 0
