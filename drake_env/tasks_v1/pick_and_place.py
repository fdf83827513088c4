"""Pick-and-Place v1: lift the cube, carry it, set it down on a marked goal on the table, and let go."""

from __future__ import annotations

import math

import numpy as np

from ..objects import GoalSpec, ObjectSpec
from ..task_env import OBJECT_XY_HIGH, OBJECT_XY_LOW, Binding, TaskEnv, dist, place_reward, xy_apart

CUBE = ObjectSpec("cube", size=(0.04, 0.04, 0.04), mass=0.1, friction=1.0, colour=(0.85, 0.15, 0.15, 1.0))
GOAL_Z_M = 0.001
"""The goal marker (a 2 mm disc) lies on the table; its centre is 1 mm up."""


class PickAndPlaceV1(TaskEnv):
    """Put the 4 cm cube on the green mark and let go.

    ## Action Space
    As v0 (:class:`drake_env.base.ArmCubeEnv`).

    ## Observation Space
    :mod:`drake_env.layout` for object ``cube`` and goal ``goal``: robot (23), cube pos/quat/vel/angvel (13),
    ``goal_pos`` (3), ``cube_com`` (3): 42 values.

    ## Rewards (staged; ranges as the paper's)
    * Placed (stage 3: the cube within 2 cm of the goal point, its centre 2 cm above the mark, and resting): ``r = 1``.
    * Else held (:func:`drake_env.grasp.is_holding`; stage 1, stage 2 once lifted 1 cm):
      ``r = 0.5 + 0.4 (1 - tanh(5 d(cube, goal point)))``, in (0.5, 0.9].
    * Else (stage 0): ``r = -0.1 - d(tcp, cube)`` (< 0).
    * Success: ``+110`` when placed with the fingers open and clear (no pad force on the cube, both pads >= 4 cm
      from the mid-plane); it terminates.
    Range 1: an episode that never holds (or pushes) the cube onto the goal has a negative return. Range 2: holding
    or placing without letting go gives at most 1 per step, so at most 100 over the 100 steps (in practice (0, 100):
    the reach steps cost). Range 3: a success adds 110, so its return exceeds 100 unless the grasp comes very late.
    ``info``: ``is_success``, ``is_grasped``, ``is_placed``, ``is_released``, ``stage``, ``tcp_to_cube_m``,
    ``cube_to_goal_m``, ``reward_*``, ``sim_failure``.

    ## Starting State
    Arm and cube as Pick-and-Lift (home + ±0.02 rad, cube xy in [0.20, 0.32] × [-0.02, 0.22] m, yaw in ±45°); the goal
    mark 8–16 cm from the cube in a uniform direction, inside [0.15, 0.37] × [-0.06, 0.26] m.

    ## Episode End
    Success terminates; the time limit (100 steps = 5 s, set at registration) truncates.

    ## Version History
    * v1: initial release.
    """

    objects = (CUBE,)
    goals = (GoalSpec("goal", radius=0.02, flat=True),)
    binding = Binding("cube", "goal_pos", goal_offset=(0.0, 0.0, CUBE.size[2] / 2 - GOAL_Z_M), release=True)
    success_m = 0.02
    success_bonus = 110.0

    def initialize_episode(self, rng, options):
        q = self.start_q(rng)
        xy = rng.uniform(OBJECT_XY_LOW, OBJECT_XY_HIGH)
        yaw = rng.uniform(-math.pi / 4, math.pi / 4)
        goal = np.r_[xy_apart(rng, xy, 0.08, 0.16), GOAL_Z_M]
        self._rest_z = CUBE.size[2] / 2
        self.start(q, {"cube": (np.r_[xy, self._rest_z], yaw)}, {"goal": goal})

    def evaluate(self, obs):
        L = self.observation_layout
        grasped = self.is_grasped("cube")
        d_goal = dist(obs, L["cube_pos"], self.goal_point(obs))
        placed = d_goal < self.success_m and self.resting(obs, "cube") and self.lowest_z(obs, "cube") < 0.005
        released = self.released(obs, "cube")
        lifted = obs[L["cube_pos"]][2] > self._rest_z + 0.01
        stage = 3 if placed else (0 if not grasped else (2 if lifted else 1))
        return {
            "is_success": placed and released,
            "is_grasped": grasped,
            "is_placed": placed,
            "is_released": released,
            "stage": stage,
            "tcp_to_cube_m": dist(obs, L["tcp_pos"], L["cube_pos"]),
            "cube_to_goal_m": d_goal,
        }

    def compute_dense_reward(self, obs, ev):
        placed, grasped, success = ev["is_placed"], ev["is_grasped"], ev["is_success"]
        return place_reward(placed, grasped, ev["cube_to_goal_m"], ev["tcp_to_cube_m"], success, self.success_bonus)
