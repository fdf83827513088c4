"""Off-Centre Lift v1: lift a heavy box whose centre of mass is off its geometric centre, and carry it level."""

from __future__ import annotations

import math

import numpy as np

from ..objects import GoalSpec, ObjectSpec
from ..task_env import OBJECT_XY_HIGH, OBJECT_XY_LOW, Binding, TaskEnv, dist, tilt

BOX = ObjectSpec("box", size=(0.16, 0.04, 0.04), mass=0.8, friction=1.0, colour=(0.9, 0.6, 0.1, 1.0))
COM_OFFSET_M = (0.03, 0.06)
"""The CoM lies this far (uniform, m) from the centre along the box's long axis x, toward +x or −x (a coin)."""
LEVEL_RAD = math.radians(10.0)
"""Success needs the box carried level: its z axis within this angle of vertical."""


class OffCentreLiftV1(TaskEnv):
    """Lift the 16 × 4 × 4 cm, 0.8 kg box, whose CoM is 3–6 cm off centre along its length, and bring it, level, to
    the target point.

    Grasped across its 4 cm width at its geometric centre, the box's weight acts 3–6 cm from the pads, a torque of
    0.24–0.47 N·m about the closing axis that the pads' friction does not hold: the box swings out of level or
    drops. Grasped at the CoM (observed as ``box_com``; the ``com`` heuristic reads it) it stays level.

    ## Action Space
    As v0 (:class:`drake_env.base.ArmCubeEnv`).

    ## Observation Space
    :mod:`drake_env.layout` for object ``box`` and goal ``target``: robot (23), box pos/quat/vel/angvel (13),
    ``target_pos`` (3), ``box_com`` (3, the episode's CoM in the box frame): 42 values.

    ## Rewards (staged; ranges as the paper's)
    * Not held (stage 0): ``r = -0.1 - d(tcp, box CoM)`` (< 0): never holding gives a negative return (Range 1).
    * Held (:func:`drake_env.grasp.is_holding`; stage 1, stage 2 once lifted 1 cm):
      ``r = 0.5 + 0.5 (1 - tanh(5 d(box CoM, target))) - 0.4 min(tilt / 90°, 1)``, in [0.1, 1]: holding without
      success lands in (0, 100) over 100 steps (Range 2).
    * Success: ``+110`` when held, level (tilt < 10°) and with its CoM within 5 cm of the target; it terminates
      (Range 3: > 100).
    ``info``: ``is_success``, ``is_grasped``, ``stage``, ``tilt_rad``, ``tcp_to_com_m``, ``com_to_target_m``,
    ``reward_*``, ``sim_failure``.

    ## Starting State
    Arm as Pick-and-Lift; the box flat on the table, centre xy in [0.20, 0.32] × [-0.02, 0.22] m, its long axis along
    world y (yaw 90° ± 5°, so the gripper's fixed closing axis, world x, crosses its width); the CoM offset as
    :data:`COM_OFFSET_M` (option ``com_offset_m=(low, high)``, within (0, 0.08]); the target = box xy + ±8 cm, 10–22
    cm above the table.

    ## Episode End
    Success terminates; the time limit (100 steps = 5 s, set at registration) truncates.

    ## Version History
    * v1: initial release.
    """

    objects = (BOX,)
    goals = (GoalSpec("target"),)
    options = {"com_offset_m": COM_OFFSET_M}
    binding = Binding("box", "target_pos", grasp_at_com=True)
    success_m = 0.05
    success_bonus = 110.0

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        low, high = (float(v) for v in self.task_options["com_offset_m"])
        if not 0.0 <= low <= high <= BOX.size[0] / 2:
            raise ValueError(f"com_offset_m must be (low, high) with 0 <= low <= high <= 0.08, got {(low, high)}")
        self._com_range = (low, high)

    def initialize_episode(self, rng, options):
        q = self.start_q(rng)
        xy = rng.uniform(OBJECT_XY_LOW, OBJECT_XY_HIGH)
        yaw = math.pi / 2 + rng.uniform(-1.0, 1.0) * math.radians(5.0)
        offset = rng.uniform(*self._com_range) * (1.0 if rng.uniform() < 0.5 else -1.0)
        target = np.r_[xy + rng.uniform(-0.08, 0.08, 2), rng.uniform(0.10, 0.22)]
        self.set_com("box", (offset, 0.0, 0.0))
        self._rest_z = BOX.size[2] / 2
        self.start(q, {"box": (np.r_[xy, self._rest_z], yaw)}, {"target": target})

    def com_world(self, obs) -> np.ndarray:
        from ..layout import quat_matrix

        L = self.observation_layout
        return obs[L["box_pos"]] + quat_matrix(obs[L["box_quat"]]) @ obs[L["box_com"]]

    def evaluate(self, obs):
        L = self.observation_layout
        grasped = self.is_grasped("box")
        p_com = self.com_world(obs)
        d_ct = dist(obs, L["target_pos"], p_com)
        angle = tilt(obs, L["box_quat"])
        lifted = obs[L["box_pos"]][2] > self._rest_z + 0.01
        return {
            "is_success": grasped and d_ct < self.success_m and angle < LEVEL_RAD,
            "is_grasped": grasped,
            "stage": 0 if not grasped else (2 if lifted else 1),
            "tilt_rad": angle,
            "tcp_to_com_m": dist(obs, L["tcp_pos"], p_com),
            "com_to_target_m": d_ct,
        }

    def compute_dense_reward(self, obs, ev):
        grasped = ev["is_grasped"]
        r_reach = 0.0 if grasped else -0.1 - ev["tcp_to_com_m"]
        r_grasp = 0.0
        if grasped:
            level = 0.4 * min(ev["tilt_rad"] / (0.5 * math.pi), 1.0)
            r_grasp = 0.5 + 0.5 * (1.0 - math.tanh(5.0 * ev["com_to_target_m"])) - level
        r_success = self.success_bonus if ev["is_success"] else 0.0
        parts = {"reward_reach": r_reach, "reward_grasp": r_grasp, "reward_success": r_success}
        return r_reach + r_grasp + r_success, parts
