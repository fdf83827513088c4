"""Pick-and-Lift v1: the paper's task (as v0) with a grasp that means holding."""

from __future__ import annotations

import math

import numpy as np

from ..objects import GoalSpec, ObjectSpec
from ..task_env import Binding, TaskEnv, dist

CUBE = ObjectSpec("cube", size=(0.04, 0.04, 0.04), mass=0.1, friction=1.0, colour=(0.85, 0.15, 0.15, 1.0))
LIFT_M = 0.01
"""Stage 2 (move) once the held cube's centre is this far above its resting height."""


class PickAndLiftV1(TaskEnv):
    """Pick up the 4 cm cube and bring it to the target point above the table.

    ## Action Space
    As v0 (:class:`drake_env.base.ArmCubeEnv`).

    ## Observation Space
    :mod:`drake_env.layout` for one object ``cube`` and one goal ``target``: v0's 39 values, name for name, then
    ``cube_com`` (3, always 0 here): 42 values.

    ## Rewards (staged as in the paper; v0's, with the v1 grasp)
    * Not held (stage 0, reach): ``r = -0.1 - d(tcp, cube)`` (< 0): an episode that never holds the cube has a
      negative return (Range 1).
    * Held (:func:`drake_env.grasp.is_holding`; stage 1 grasp, stage 2 once lifted 1 cm):
      ``r = 0.5 + 0.5 (1 - tanh(5 d(cube, target)))`` in (0.5, 1]: an episode that holds and never reaches the target
      lands in (0, 100) over 100 steps (Range 2).
    * Success: ``+110`` on the step where the cube is held within 5 cm of the target, which terminates: a successful
      episode's return exceeds 100 unless the grasp comes late (Range 3).
    ``info``: ``is_success``, ``is_grasped``, ``stage``, ``tcp_to_cube_m``, ``cube_to_target_m``, ``reward_reach``,
    ``reward_grasp``, ``reward_success``, ``sim_failure``.

    ## Starting State
    As v0, drawn in v0's order (the same seed gives v0's start): home joints + uniform ±0.02 rad, fingers open; cube
    xy uniform in [0.20, 0.32] × [-0.02, 0.22] m, yaw uniform in [-45°, 45°]; target = cube xy + uniform ±8 cm, 10–22
    cm above the table.

    ## Episode End
    Success terminates; the time limit (100 steps = 5 s, set at registration) truncates.

    ## Version History
    * v1: "grasped" means holding (force floor and direction on both pads, :mod:`drake_env.grasp`); the observation
      adds ``cube_com``; built from the task layer (:mod:`drake_env.task_env`), whose table collides as a half-space
      under v0's table top (:data:`drake_env.task_env.TABLE`: same contact model and step, nothing falls off an edge).
    * v0: initial release (:class:`drake_env.tasks.PickAndLiftEnv`): any 1 N contact on both pads counted as a grasp.
    """

    objects = (CUBE,)
    goals = (GoalSpec("target"),)
    binding = Binding("cube", "target_pos")
    success_m = 0.05
    success_bonus = 110.0

    def initialize_episode(self, rng, options):
        q = self.start_q(rng)
        xy = rng.uniform([0.20, -0.02], [0.32, 0.22])
        yaw = rng.uniform(-math.pi / 4, math.pi / 4)
        target = np.r_[xy + rng.uniform(-0.08, 0.08, 2), rng.uniform(0.10, 0.22)]
        self._rest_z = CUBE.size[2] / 2
        self.start(q, {"cube": (np.r_[xy, self._rest_z], yaw)}, {"target": target})

    def evaluate(self, obs):
        L = self.observation_layout
        grasped = self.is_grasped("cube")
        d_ct = dist(obs, L["cube_pos"], L["target_pos"])
        lifted = obs[L["cube_pos"]][2] > self._rest_z + LIFT_M
        return {
            "is_success": grasped and d_ct < self.success_m,
            "is_grasped": grasped,
            "stage": 0 if not grasped else (2 if lifted else 1),
            "tcp_to_cube_m": dist(obs, L["tcp_pos"], L["cube_pos"]),
            "cube_to_target_m": d_ct,
        }

    def compute_dense_reward(self, obs, ev):
        grasped = ev["is_grasped"]
        r_reach = 0.0 if grasped else -0.1 - ev["tcp_to_cube_m"]
        r_grasp = 0.5 + 0.5 * (1.0 - math.tanh(5.0 * ev["cube_to_target_m"])) if grasped else 0.0
        r_success = self.success_bonus if ev["is_success"] else 0.0
        parts = {"reward_reach": r_reach, "reward_grasp": r_grasp, "reward_success": r_success}
        return r_reach + r_grasp + r_success, parts
