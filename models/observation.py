"""The flat observation vector shared by the envs and the heuristics.

Units: positions in m, angles in rad, linear velocities in m/s, angular in rad/s; quaternions are
(w, x, y, z), world frame W at the robot base with +z up; the table top is the plane z = 0.
"""

from __future__ import annotations

OBSERVATION_LAYOUT: dict[str, slice] = {
    "joint_pos": slice(0, 6),  # UR3 joint angles, rad
    "joint_vel": slice(6, 12),  # rad/s
    "finger_pos": slice(12, 14),  # each pad's distance from the gripper mid-plane, m (0 closed, 0.045 open)
    "finger_vel": slice(14, 16),  # m/s
    "tcp_pos": slice(16, 19),  # p_WTcp, m, as Drake computes it
    "tcp_quat": slice(19, 23),  # R_WTcp as (w, x, y, z)
    "cube_pos": slice(23, 26),  # p_WCube (geometric centre), m
    "cube_quat": slice(26, 30),  # R_WCube as (w, x, y, z)
    "cube_vel": slice(30, 33),  # v_WCube, m/s
    "cube_angvel": slice(33, 36),  # w_WCube, rad/s
    "target_pos": slice(36, 39),  # p_WTarget, m
}
OBS_DIM = 39
