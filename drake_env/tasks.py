"""The two tasks: Pick-and-Lift (the paper's task) and Reach (a fast learning check)."""

from __future__ import annotations

import math

import numpy as np

from models import robot as robot_model
from models import scene as scene_model
from models.observation import OBSERVATION_LAYOUT as L

from .base import ArmCubeEnv

CUBE_XY_LOW = np.array([0.20, -0.02])
CUBE_XY_HIGH = np.array([0.32, 0.22])
"""Cube start: uniform in this xy box on the table (m), yaw uniform in [-pi/4, pi/4]."""
JOINT_NOISE_RAD = 0.02
"""Start: the home configuration plus uniform joint noise of this size."""
LIFT_M = 0.01
"""Stage 2 (move) starts once the grasped cube is this far above its resting height."""


def _dist(obs: np.ndarray, a: slice, b: slice) -> float:
    """``float(np.linalg.norm(obs[a] - obs[b]))`` (computed in float32 like it), without its per-call overhead."""
    d = obs[a] - obs[b]
    return float(np.sqrt(d @ d))


class PickAndLiftEnv(ArmCubeEnv):
    """Pick up the cube and bring it to the target point above the table.

    ## Rewards (staged as in the paper)
    * Not grasped (stage 0, reach): ``r = -0.1 - d(tcp, cube)`` (always < 0), so an episode that never
      grasps has a negative return.
    * Grasped (stage 1 grasp / stage 2 move): ``r = 0.5 + 0.5 (1 - tanh(5 d(cube, target)))``, in (0.5, 1],
      so an episode that grasps early, holds and never reaches the target typically lands in (0, 100) over 100
      steps. "Grasped" is :meth:`is_grasped`: both pads carry >= 1 N of contact force, in any direction, so
      closed fingers pressing down on top of the cube count as well.
    * Success: ``+110`` on the step where the cube is grasped and within :attr:`success_m` (5 cm) of the
      target, which also terminates: a successful episode's return typically exceeds 100 (not after a late
      grasp: the reach steps before it cost up to about 0.5 each).
    ``info`` carries ``reward_reach``, ``reward_grasp``, ``reward_success``, ``is_grasped``, ``is_success``,
    ``stage`` (0 reach, 1 grasp, 2 move), ``tcp_to_cube_m``, ``cube_to_target_m`` and ``sim_failure``.

    ## Starting State
    Home configuration plus uniform joint noise of ±0.02 rad, fingers open; cube xy uniform in
    [0.20, 0.32] × [-0.02, 0.22] m, yaw uniform in [-45°, 45°]; target = cube xy + uniform ±8 cm, height
    10–22 cm above the table. All from ``self.np_random``.

    ## Episode End
    Success terminates; the time limit (100 steps = 5 s, set at registration) truncates.

    ## Version History
    * v1 (:class:`drake_env.tasks_v1.pick_and_lift.PickAndLiftV1`): "grasped" means holding; ``cube_com`` observed.
    * v0: initial release; kept bit for bit (``tests/test_versions.py``) because ``results/`` ran on it.
    """

    success_m = 0.05
    success_bonus = 110.0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        rng = self.np_random
        q = self._home_q + rng.uniform(-JOINT_NOISE_RAD, JOINT_NOISE_RAD, 6)
        xy = rng.uniform(CUBE_XY_LOW, CUBE_XY_HIGH)
        yaw = rng.uniform(-math.pi / 4, math.pi / 4)
        half = scene_model.CUBE_SIZE_M / 2
        target = np.r_[xy + rng.uniform(-0.08, 0.08, 2), rng.uniform(0.10, 0.22)]
        self._cube_rest_z = half
        self._set_state(q, [robot_model.FINGER_OPEN_M] * 2, np.r_[xy, half], yaw, target)
        obs = self._observe()
        return obs, self._info(obs, False, 0.0, 0.0, 0.0, False)

    def _info(self, obs, grasped, r_reach, r_grasp, r_success, success, failure=None, d_tc=None, d_ct=None):
        if d_tc is None:
            d_tc = _dist(obs, L["tcp_pos"], L["cube_pos"])
            d_ct = _dist(obs, L["cube_pos"], L["target_pos"])
        lifted = obs[L["cube_pos"]][2] > self._cube_rest_z + LIFT_M
        stage = 0 if not grasped else (2 if lifted else 1)
        info = {
            "is_success": bool(success),
            "is_grasped": bool(grasped),
            "stage": stage,
            "reward_reach": r_reach,
            "reward_grasp": r_grasp,
            "reward_success": r_success,
            "tcp_to_cube_m": d_tc,
            "cube_to_target_m": d_ct,
            "sim_failure": failure is not None,
        }
        if failure is not None:
            info["sim_failure_reason"] = failure
        return info

    def step(self, action):
        action = self._check_action(action)
        self._apply_action(action)
        failure = self._advance()
        if failure is not None:
            return self._obs.copy(), 0.0, False, True, self._info(self._obs, False, 0.0, 0.0, 0.0, False, failure)
        obs = self._observe()
        grasped = self.is_grasped()
        d_tc = _dist(obs, L["tcp_pos"], L["cube_pos"])
        d_ct = _dist(obs, L["cube_pos"], L["target_pos"])
        r_reach = 0.0 if grasped else -0.1 - d_tc
        r_grasp = 0.5 + 0.5 * (1.0 - math.tanh(5.0 * d_ct)) if grasped else 0.0
        success = grasped and d_ct < self.success_m
        r_success = self.success_bonus if success else 0.0
        reward = r_reach + r_grasp + r_success
        info = self._info(obs, grasped, r_reach, r_grasp, r_success, success, d_tc=d_tc, d_ct=d_ct)
        return obs, reward, success, False, info


class ReachEnv(ArmCubeEnv):
    """Bring the TCP to the target point (the same scene; learnable in minutes).

    ## Rewards
    ``r = -10 d(tcp, target)`` per step (d in m; scaled so that a step's reward is of order 1), plus ``+10`` on
    success (TCP within 4 cm of the target).

    ## Starting State
    As Pick-and-Lift; the target is uniform in [0.18, 0.34] × [-0.04, 0.24] × [0.06, 0.26] m.

    ## Episode End
    Success terminates; the time limit (50 steps, set at registration) truncates.

    ## Version History
    * v0: initial release; kept bit for bit (``tests/test_versions.py``). No v1: Reach has no grasp, and its
      dynamics, reward and observation did not change.
    """

    success_m = 0.04

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        rng = self.np_random
        q = self._home_q + rng.uniform(-JOINT_NOISE_RAD, JOINT_NOISE_RAD, 6)
        xy = rng.uniform(CUBE_XY_LOW, CUBE_XY_HIGH)
        yaw = rng.uniform(-math.pi / 4, math.pi / 4)
        target = rng.uniform([0.18, -0.04, 0.06], [0.34, 0.24, 0.26])
        self._set_state(q, [robot_model.FINGER_OPEN_M] * 2, np.r_[xy, scene_model.CUBE_SIZE_M / 2], yaw, target)
        obs = self._observe()
        return obs, self._info(obs, False)

    def _info(self, obs, success, failure=None, d=None):
        d = _dist(obs, L["tcp_pos"], L["target_pos"]) if d is None else d
        info = {"is_success": bool(success), "tcp_to_target_m": d, "sim_failure": failure is not None}
        if failure is not None:
            info["sim_failure_reason"] = failure
        return info

    def step(self, action):
        action = self._check_action(action)
        self._apply_action(action)
        failure = self._advance()
        if failure is not None:
            return self._obs.copy(), 0.0, False, True, self._info(self._obs, False, failure)
        obs = self._observe()
        d = _dist(obs, L["tcp_pos"], L["target_pos"])
        success = d < self.success_m
        return obs, -10.0 * d + (10.0 if success else 0.0), success, False, self._info(obs, success, d=d)
