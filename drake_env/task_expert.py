"""The scripted expert of every v1 task, driven by the task's :class:`~drake_env.task_env.Binding` and the
observation alone (``drake_env.scripted.Expert(env)`` builds it for a v1 env).

Phases, each read from the observation: approach above the active object (open) → descend to its grasp point →
close and squeeze → carry its centre to the goal point (a release task moves above the goal first, then lowers) →
(release tasks) open once the object is at the goal point, and back off upward.
"""

from __future__ import annotations

import numpy as np

from models import robot as robot_model

from .base import MAX_TCP_STEP_M
from .layout import quat_matrix

HOVER_M = 0.06
"""Approach height of the TCP above the grasp point before descending (as the v0 expert)."""
GRASP_DEPTH_M = 0.008
"""The TCP closes this far below the object's centre (as the v0 expert)."""
CLOSE_XY_M = 0.004
"""Close once the TCP is this close to the grasp point in xy (v0's expert: 8 mm; a heavy off-centre load needs the
grasp on its CoM)."""
SQUEEZE_STEPS = 4
"""Steps to keep squeezing once the pads are on the object, before moving it (v0: 2; the 0.8 kg box needs the full
20 N on both pads before it is lifted)."""
CARRY_CLEARANCE_M = 0.05
"""Release tasks: carry the object this far above its goal point until within :data:`ALIGN_XY_M` of it in xy."""
ALIGN_XY_M = 0.006
"""Release tasks: lower the object onto the goal once its centre is this close to the goal point in xy."""
RELEASE_Z_M = 0.003
"""Release tasks: open once the object's centre is within this height of its goal point (and aligned in xy)."""
STALLED_Z_M = 0.009
"""Release tasks: also open when the object has stopped descending within this height of its goal point (it sits on
its support: a compliant cube on a compliant cube rests a few mm lower than their nominal sizes put it)."""
AT_GOAL_XY_M = 0.012
"""Release tasks: an object this close to the goal point in xy, and within 1 cm in height, counts as delivered."""
BACK_OFF_M = 0.08
"""After releasing, the TCP backs off to this height above the goal point."""


class TaskExpert:
    """``obs -> action`` for a v1 task in ``ee_delta`` mode. ``grasp_at``: ``"com"`` or ``"centre"`` (default: the
    binding's ``grasp_at_com``) picks the grasp point along the object's top face: its CoM's projection (read from
    ``<object>_com``) or its geometric centre."""

    def __init__(self, env, grasp_at: str | None = None, gain: float = 1.0):
        base = env.unwrapped
        if grasp_at not in (None, "com", "centre"):
            raise ValueError(f"grasp_at must be 'com' or 'centre', got {grasp_at!r}")
        L, b = base.observation_layout, base.binding
        self.base = base
        self.sl = {k: L[f"{b.object}_{k}"] for k in ("pos", "quat", "com", "vel")}
        self.tcp, self.fingers = L["tcp_pos"], L["finger_pos"]
        self.goal_sl, self.offset = L[b.goal], np.asarray(b.goal_offset, float)
        self.release = b.release
        self.at_com = b.grasp_at_com if grasp_at is None else grasp_at == "com"
        self.size = np.array(base._specs[b.object].size)
        self.gain = gain
        self._closed_steps = 0

    def _move(self, tcp, goal, gripper):
        delta = np.clip(self.gain * (goal - tcp) / MAX_TCP_STEP_M, -1.0, 1.0)
        return np.r_[delta, gripper].astype(np.float32)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        tcp, fingers = obs[self.tcp].astype(float), obs[self.fingers]
        obj = obs[self.sl["pos"]].astype(float)
        R = quat_matrix(obs[self.sl["quat"]])
        goal = obs[self.goal_sl].astype(float) + self.offset
        to_goal = goal - obj
        delivered = np.hypot(*to_goal[:2]) < AT_GOAL_XY_M and abs(to_goal[2]) < 0.01
        centre = obj + R @ obs[self.sl["com"]] if self.at_com else obj
        grasp_point = np.r_[centre[:2], obj[2] - GRASP_DEPTH_M]
        err = grasp_point - tcp
        xy_err, z_err = np.hypot(*err[:2]), abs(err[2])
        half_width = 0.5 * float(np.abs(R[0]) @ self.size) + 0.004  # the object's half-extent along world x (closing)
        near = np.hypot(*(centre - tcp)[:2]) < 0.02 and abs(obj[2] - tcp[2]) < 0.025
        closed_on = np.all(fingers < half_width) and np.all(fingers > 0.012) and near
        self._closed_steps = self._closed_steps + 1 if closed_on else 0
        if closed_on:  # at the goal point, or stalled just above it (set down on a compliant support)
            stalled = abs(float(obs[self.sl["vel"]][2])) < 0.01 and abs(to_goal[2]) < STALLED_Z_M
            release_now = np.hypot(*to_goal[:2]) < 1.5 * ALIGN_XY_M and (abs(to_goal[2]) < RELEASE_Z_M or stalled)
        else:
            release_now = delivered  # set down: keep opening, then back off
        if self.release and release_now:
            if np.any(fingers < robot_model.FINGER_OPEN_M - 0.003):
                return np.array([0, 0, 0, -1.0], np.float32)  # open in place
            return self._move(tcp, np.r_[tcp[:2], goal[2] + BACK_OFF_M], -1.0)  # back off upward
        if self._closed_steps > SQUEEZE_STEPS:
            carry = tcp - centre  # keep the grasp offset: bring the grasp's reference point to the goal point
            if self.release and np.hypot(*to_goal[:2]) > ALIGN_XY_M:
                high = goal[2] + CARRY_CLEARANCE_M
                if obj[2] < high - 0.01 and np.hypot(*to_goal[:2]) > 3 * AT_GOAL_XY_M:
                    return self._move(tcp, np.r_[obj[:2], high] + carry, 1.0)  # straight up first: clear the rest
                return self._move(tcp, np.r_[goal[:2], max(high, obj[2])] + carry, 1.0)
            if self.release:
                return self._move(tcp, goal + carry, 1.0) * np.array([0.5, 0.5, 0.5, 1.0], np.float32)
            return self._move(tcp, goal + carry, 1.0)
        if closed_on or (xy_err < CLOSE_XY_M and z_err < 0.008):
            return np.array([0, 0, 0, 1.0], np.float32)  # close (and keep squeezing)
        if np.all(fingers < robot_model.FINGER_OPEN_M - 0.005):
            return self._move(tcp, tcp + np.array([0, 0, 0.02]), -1.0)  # re-open while backing off
        if xy_err < 0.01:
            return self._move(tcp, grasp_point, -1.0)  # descend
        return self._move(tcp, np.r_[grasp_point[:2], obj[2] + HOVER_M], -1.0)  # approach from above
