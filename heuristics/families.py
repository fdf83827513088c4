"""The six heuristic families (DESIGN.md, "Heuristics (z)"): distance, alignment, grasp, com, reachability, plan.

Each family is a pure function ``fn(kin, obs, scratch=None, out=None)`` of the observation (paper
Sec. 4.1.2: z = f(s)): it reads joint and finger positions, the cube pose and the target, and
recomputes the TCP pose with Pinocchio; it never sees the simulator. ``scratch`` (a
:class:`~heuristics.base.Scratch` already loaded with this ``obs``) and ``out`` (a float32 ``(dim,)``
to write into) are speed-ups a :class:`~heuristics.registry.HeuristicSet` passes; standalone calls omit them.

Frames: W world (robot base, z up, table top z = 0), T the ``tcp`` frame (+z approach axis out of the
gripper, +y closing axis), G the palm ``gripper_base`` (same axes as T, 8 cm behind it), C the cube.

Bounds are finite and hold for every observation in the env's observation box (positions within
+-2 m, joint angles within +-6.5 rad): :data:`DIFF_M` and :data:`NORM_M` bound differences and
distances of observed positions.
"""

from __future__ import annotations

import math

import numpy as np

from models import robot as robot_model

from .base import Heuristic, Scratch
from .kinematics import Kinematics, chain_offsets, load_model

DIFF_M = 4.1
"""Bound of a coordinate difference of two observed points, m (positions are clipped to +-2 m; COM margin)."""
NORM_M = 7.2
"""Bound of a distance between two observed points, m (> 2 sqrt(3) * 2)."""
JOINT_POS_BOUND_RAD = 6.5
"""Observed joint angles lie within +-6.5 rad (the env's observation bound)."""
HOVER_M = 0.06
"""Pre-grasp waypoint: the TCP this far above the cube centre (as ``drake_env.scripted.HOVER_M``)."""
PAD_HALF_WIDTH_M = 0.01
"""Half the finger pads' width along x_T (the pads are 2 cm wide, ``models.robot``)."""
PAD_Z_T = (
    robot_model.FINGER_JOINT_Z_M - robot_model.TCP_OFFSET_M,
    robot_model.FINGER_JOINT_Z_M + robot_model.FINGER_LENGTH_M - robot_model.TCP_OFFSET_M,
)
"""The pads' extent along the approach axis in T, m: (-0.05, 0.01)."""
MIN_OVERLAP_M = 0.005
"""Between the fingers: the cube overlaps the pads by at least this much along x_T and z_T."""
PENETRATION_TOL_M = 0.01
"""Between the fingers: the cube may reach this far into the pads' faces (compliant contact: under the 20 N squeeze a
rotated cube's edges sink up to ~8 mm into the pads' faces, measured along expert episodes)."""
CONTACT_TOL_M = 0.002
"""Closed on the cube: each pad's face within this distance of the cube's extent along the closing axis."""
LIFT_M = 0.01
"""Lifted: the cube's lowest point at least this high above the table (as Pick-and-Lift's stage 2)."""
DESCEND_XY_M = 0.01
"""Plan phase 1 (descend to the grasp) once the TCP is within this xy distance of the cube, above it."""
WAYPOINTS = ("pregrasp", "grasp", "target")
"""Plan phases 0, 1, 2 and their waypoints (also the IK cache's phase keys)."""
_ARM = tuple(j.removesuffix("_joint") for j in robot_model.ARM_JOINTS)
_HALF_PI = 0.5 * math.pi


def _scratch(kin: Kinematics, obs: np.ndarray, s: Scratch | None) -> Scratch:
    return Scratch().load(kin, np.asarray(obs)) if s is None else s


def _out(out: np.ndarray | None, dim: int) -> np.ndarray:
    return np.empty(dim, np.float32) if out is None else out


def _norm3(v: np.ndarray) -> float:
    return math.sqrt(float(v[0]) ** 2 + float(v[1]) ** 2 + float(v[2]) ** 2)


def wrap_period(angle: float, period: float) -> float:
    """``angle`` modulo ``period``, in [-period/2, period/2]."""
    a = angle - period * round(angle / period)
    return min(max(a, -0.5 * period), 0.5 * period)


def wrap_quarter_turn(angle: float) -> float:
    """``angle`` modulo 90 degrees, in [-pi/4, pi/4] (a cube looks the same after a quarter turn)."""
    return wrap_period(angle, _HALF_PI)


# ---------------------------------------------------------------------------------------------- distance
def distance(kin, obs, s=None, out=None):
    """(|p_WC - p_WT|, |p_WTarget - p_WC|, p_WC - p_WT, p_WTarget - p_WC), m, world frame."""
    s, out = _scratch(kin, obs, s), _out(out, 8)
    d_tc = s.p_WC - s.p_WT
    d_ct = s.p_WTarget - s.p_WC
    out[0] = _norm3(d_tc)
    out[1] = _norm3(d_ct)
    out[2:5] = d_tc
    out[5:8] = d_ct
    return out


# --------------------------------------------------------------------------------------------- alignment
def grasp_face_yaw(R_WC: np.ndarray, half) -> tuple[float, int, float]:
    """For a box of half-extents ``half``: the yaw (rad, unwrapped) of the normal of the side faces the pads should
    close on, its most vertical axis, and the yaw period of that choice.

    Of the two axes that are not the most vertical, the pads close along the narrower one (for Off-Centre-Lift's
    16 x 4 x 4 cm box lying flat: across its 4 cm width; along its 16 cm length it does not fit the 9 cm opening). A
    box looks the same after a half turn about its vertical axis, so the period is 180 degrees; when the two extents
    are equal (a cube, or the box standing on end) either pair of faces will do, and it is 90 degrees (a cube's
    values are v0's, bit for bit)."""
    up = int(np.argmax(np.abs(R_WC[2])))
    a, b = (up + 1) % 3, (up + 2) % 3
    if half[a] == half[b]:
        side, period = a, _HALF_PI
    else:
        side, period = (a if half[a] < half[b] else b), math.pi
    return math.atan2(R_WC[1, side], R_WC[0, side]), up, period


def alignment(kin, obs, s=None, out=None):
    """(yaw error closing axis -> nearest graspable face normal, approach tilt, object tilt, face yaw mod its period),
    rad.

    For a cube the yaw error takes one side-face normal's yaw and wraps it modulo 90 degrees: exact for an upright
    cube (the other side normal projects 90 degrees away); for a tilted cube the projected normals are not 90 degrees
    apart, and the error is off by up to about 0.02 / 0.05 / 0.13 rad at tilts of 0.2 / 0.3 / 0.5 rad. For a box
    whose two horizontal extents differ, the graspable faces are the narrower pair and the period is 180 degrees
    (:func:`grasp_face_yaw`): the yaw error is then in [-pi/2, pi/2]."""
    s, out = _scratch(kin, obs, s), _out(out, 4)
    R_WT, R_WC = s.R_WT, s.R_WC
    psi_gripper = math.atan2(R_WT[1, 1], R_WT[0, 1])  # closing axis y_T, projected on the table plane
    psi_obj, up, period = grasp_face_yaw(R_WC, s.half)
    out[0] = wrap_period(psi_obj - psi_gripper, period)
    out[1] = math.acos(min(max(-float(R_WT[2, 2]), -1.0), 1.0))  # approach axis z_T vs world -z
    out[2] = math.acos(min(abs(float(R_WC[2, up])), 1.0))
    out[3] = wrap_period(psi_obj, period)
    return out


# ------------------------------------------------------------------------------------------------- grasp
_CUBE_EDGES = np.array([(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1])


def cube_extent_under_pads(s: Scratch) -> tuple[float, float] | None:
    """The cube's extent along the closing axis y_T where the pads are: ``(min y_T, max y_T)``, m, or None.

    The cube is projected along the approach axis onto T's xy-plane (a convex polygon: the hull of its
    projected vertices) and cut by the pads' strip ``|x_T| <= PAD_HALF_WIDTH_M``; the extremes of y over
    that cut lie at projected vertices inside the strip or where the strip's edges cross projected cube
    edges. None when the cube misses the strip.
    """
    V = s.verts_C @ s.R_TC.T + s.p_TC_T  # (8, 3) the active object's vertices in T
    x, y = V[:, 0], V[:, 1]
    inside = np.abs(x) <= PAD_HALF_WIDTH_M
    xa, xb = x[_CUBE_EDGES[:, 0]], x[_CUBE_EDGES[:, 1]]
    ya, yb = y[_CUBE_EDGES[:, 0]], y[_CUBE_EDGES[:, 1]]
    dx = xb - xa
    safe = np.where(np.abs(dx) > 1e-12, dx, 1.0)
    ys = [y[inside]]
    for x_line in (-PAD_HALF_WIDTH_M, PAD_HALF_WIDTH_M):
        t = (x_line - xa) / safe
        hit = (t >= 0.0) & (t <= 1.0) & (np.abs(dx) > 1e-12)
        ys.append((ya + t * (yb - ya))[hit])
    ys = np.concatenate(ys)
    if ys.size == 0:
        return None
    return float(ys.min()), float(ys.max())


def grasp_signals(s: Scratch) -> tuple[bool, bool, bool]:
    """(cube between the fingers, fingers closed on it, cube lifted) from the loaded scratch (memoised).

    Between: the cube crosses the pads' strip along x_T, overlaps their length along z_T by
    :data:`MIN_OVERLAP_M`, and its extent along y_T under the pads fits the opening (within
    :data:`PENETRATION_TOL_M`). Closed: also both pad faces within :data:`CONTACT_TOL_M` of that extent.
    Lifted: the cube's lowest point is :data:`LIFT_M` or more above the table.
    """
    g = s.memo.get("grasp")
    if g is not None:
        return g
    between = closed = False
    pz, hz = float(s.p_TC_T[2]), float(s.half_T[2])
    if pz - hz <= PAD_Z_T[1] - MIN_OVERLAP_M and pz + hz >= PAD_Z_T[0] + MIN_OVERLAP_M:
        extent = cube_extent_under_pads(s)
        if extent is not None:
            gap_left = float(s.q[6]) - extent[1]  # left pad face at y_T = +q_left
            gap_right = float(s.q[7]) + extent[0]  # right pad face at y_T = -q_right
            between = gap_left >= -PENETRATION_TOL_M and gap_right >= -PENETRATION_TOL_M
            closed = between and gap_left <= CONTACT_TOL_M and gap_right <= CONTACT_TOL_M
            s.memo["gaps"] = (gap_left, gap_right)
    lowest = s.lowest_z()
    g = (between, closed, lowest >= LIFT_M)
    s.memo["grasp"] = g
    return g


def grasp(kin, obs, s=None, out=None):
    """(between, closed on the cube, lifted) as 0/1 (:func:`grasp_signals`)."""
    s, out = _scratch(kin, obs, s), _out(out, 3)
    out[:] = grasp_signals(s)
    return out


# --------------------------------------------------------------------------------------------------- com
def com(kin, obs, s=None, out=None):
    """``p_TCom`` expressed in G (cube COM minus the TCP, in the palm frame) and its norm, m."""
    s, out = _scratch(kin, obs, s), _out(out, 4)
    p_TCom_T = s.p_TC_T + s.R_TC @ s.com_C  # the object's CoM relative to the grasp centre (tcp), in T
    p_G = kin.R_GT @ p_TCom_T  # ... expressed in the palm frame G
    out[:3] = p_G
    out[3] = _norm3(p_G)
    return out


# ------------------------------------------------------------------------------------------ reachability
def waypoint(kin: Kinematics, s: Scratch, name: str):
    """``(p_WT_des, IKResult)`` of waypoint ``name`` (top-down TCP), through the kinematics' IK cache (memoised)."""
    key = ("ik", name)
    hit = s.memo.get(key)
    if hit is not None:
        return hit
    if name == "pregrasp":
        p = s.p_WC + (0.0, 0.0, HOVER_M)
    elif name == "grasp":
        p = s.p_WC.copy()
    elif name == "target":
        p = s.p_WTarget.copy()
    else:
        raise ValueError(f"unknown waypoint {name!r}; valid: {', '.join(WAYPOINTS)}")
    hit = (p, kin.ik_cache.solve(name, p))
    s.memo[key] = hit
    return hit


def reachability(kin, obs, s=None, out=None):
    """(pre-grasp IK ok, target IK ok, min joint-limit margin rad, manipulability m^3) at the observed joints."""
    s, out = _scratch(kin, obs, s), _out(out, 4)
    out[0] = waypoint(kin, s, "pregrasp")[1].success
    out[1] = waypoint(kin, s, "target")[1].success
    out[2] = kin.joint_limit_margin(s.q)
    out[3] = kin.manipulability(s.q)
    return out


# -------------------------------------------------------------------------------------------------- plan
def plan_phase(s: Scratch) -> int:
    """0: go to the pre-grasp above the cube; 1: descend to the grasp; 2: carry to the target (closed on it)."""
    if grasp_signals(s)[1]:
        return 2
    dx, dy = float(s.p_WT[0] - s.p_WC[0]), float(s.p_WT[1] - s.p_WC[1])
    if dx * dx + dy * dy <= DESCEND_XY_M**2 and s.p_WT[2] >= s.p_WC[2] - MIN_OVERLAP_M:
        return 1
    return 0


def plan(kin, obs, s=None, out=None):
    """(unit dq (6), |dq| rad, TCP-to-waypoint m, phase, IK ok) toward the phase's waypoint IK solution."""
    s, out = _scratch(kin, obs, s), _out(out, 10)
    phase = plan_phase(s)
    p_des, res = waypoint(kin, s, WAYPOINTS[phase])
    dq = res.q - s.q[:6]
    dist = float(np.sqrt(dq @ dq))
    if dist > 1e-9:
        out[:6] = dq / dist
    else:
        out[:6] = 0.0
    out[6] = dist
    out[7] = _norm3(p_des - s.p_WT)
    out[8] = phase
    out[9] = res.success
    return out


# -------------------------------------------------------------------------------------------- the registry
def _bounds(*pairs):
    return np.array([p[0] for p in pairs], np.float32), np.array([p[1] for p in pairs], np.float32)


def _build() -> dict[str, Heuristic]:
    m = load_model()  # joint limits from the URDF
    lower, upper = m.lowerPositionLimit[:6], m.upperPositionLimit[:6]
    margin_low = float(min(np.min(-JOINT_POS_BOUND_RAD - lower), np.min(upper - JOINT_POS_BOUND_RAD)))
    margin_high = float(np.min((upper - lower) / 2))
    # Hadamard: |det J| <= prod_i |J[:, i]| = prod_i sqrt(1 + |w_i x r_i|^2), where |r_i| (joint i to the TCP)
    # is at most the chain's length beyond joint i.
    offsets = chain_offsets(m)
    manip_high = float(np.prod([math.sqrt(1.0 + sum(offsets[i:]) ** 2) for i in range(6)]))
    d, n, r, b = (-DIFF_M, DIFF_M), (0.0, NORM_M), (-NORM_M, NORM_M), (0.0, 1.0)
    q2 = (-_HALF_PI, _HALF_PI)
    families = [
        Heuristic(
            "distance",
            8,
            ("tcp_to_cube_m", "cube_to_target_m")
            + tuple(f"tcp_to_cube_{a}_m" for a in "xyz")
            + tuple(f"cube_to_target_{a}_m" for a in "xyz"),
            *_bounds(n, n, d, d, d, d, d, d),
            distance,
            "How far the gripper is from the cube and the cube from the target: Euclidean distances and the "
            "world-frame vectors tcp->cube and cube->target (TCP from Pinocchio FK of the observed joints).",
        ),
        Heuristic(
            "alignment",
            4,
            ("yaw_error_rad", "tilt_rad", "cube_tilt_rad", "cube_face_yaw_rad"),
            *_bounds(q2, (0.0, math.pi), (0.0, 0.96), q2),
            alignment,
            "A parallel gripper grasps a cube best with its closing axis normal to a pair of faces, approaching "
            "from above: the yaw from the closing axis to the nearest face normal, modulo the cube's 90-degree "
            "symmetry, in [-pi/4, pi/4]; the approach axis' tilt from vertical; the cube's tilt off its faces; "
            "the cube's face yaw modulo 90 degrees. For a box with unequal sides the faces are its narrower "
            "pair and the symmetry 180 degrees, so both yaws lie in [-pi/2, pi/2].",
        ),
        Heuristic(
            "grasp",
            3,
            ("cube_between_fingers_bool", "fingers_closed_on_cube_bool", "cube_lifted_bool"),
            *_bounds(b, b, b),
            grasp,
            "The stages of a grasp as 0/1 signals from kinematics, finger positions and the cube pose: the cube "
            "overlaps the pads and fits the opening; both pads are at the cube's faces (within 2 mm); the "
            "cube's lowest point is 1 cm or more above the table.",
        ),
        Heuristic(
            "com",
            4,
            ("com_gripper_x_m", "com_gripper_y_m", "com_gripper_z_m", "com_offset_m"),
            *_bounds(r, r, r, n),  # components in the rotated frame G: bounded by the distance, not by DIFF_M
            com,
            "A grasp holds best through the load's centre of mass: the cube's COM relative to the grasp centre "
            "(tcp), expressed in the gripper frame, and its distance.",
        ),
        Heuristic(
            "reachability",
            4,
            ("pregrasp_reachable_bool", "target_reachable_bool", "joint_limit_margin_rad", "manipulability_m3"),
            *_bounds(b, b, (margin_low, margin_high), (0.0, manip_high)),
            reachability,
            "Whether the arm can get there at all: top-down IK solutions exist for the pre-grasp above the cube "
            "and for the target (0/1); the smallest joint-limit margin; Yoshikawa manipulability sqrt(det JJ^T) "
            "(0 at a singularity).",
        ),
        Heuristic(
            "plan",
            10,
            tuple(f"plan_dq_{j}_unit" for j in _ARM)
            + ("plan_joint_distance_rad", "tcp_to_waypoint_m", "plan_phase_idx", "waypoint_reachable_bool"),
            *_bounds(*[(-1.0, 1.0)] * 6, (0.0, 2 * math.sqrt(6) * JOINT_POS_BOUND_RAD), n, (0.0, 2.0), b),
            plan,
            "A motion plan sketch: the phase (0 pre-grasp above the cube, 1 grasp at the cube, 2 target when "
            "closed on it) and the unit joint-space direction and distance to the top-down IK solution of that "
            "waypoint; the TCP's distance to it; whether IK solved it.",
        ),
    ]
    return {h.name: h for h in families}


REGISTRY: dict[str, Heuristic] = _build()
"""Name -> :class:`~heuristics.base.Heuristic`, in canonical order (the order of ``"all"``)."""

__all__ = ["REGISTRY", "WAYPOINTS", "grasp_signals", "plan_phase", "waypoint", "wrap_quarter_turn"]
