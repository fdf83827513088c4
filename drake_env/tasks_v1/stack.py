"""Stack v1: put cube A on cube B."""

from __future__ import annotations

import math

import numpy as np

from ..objects import ObjectSpec
from ..task_env import OBJECT_XY_HIGH, OBJECT_XY_LOW, Binding, TaskEnv, dist, place_reward, xy_apart

A = ObjectSpec("A", size=(0.04, 0.04, 0.04), mass=0.1, friction=1.0, colour=(0.85, 0.15, 0.15, 1.0))
B = ObjectSpec("B", size=(0.05, 0.05, 0.05), mass=0.3, friction=1.0, colour=(0.15, 0.3, 0.85, 1.0))
ON_TOP_Z = (A.size[2] + B.size[2]) / 2
"""A rests on B when A's centre is this far above B's centre, m."""


class StackV1(TaskEnv):
    """Put the red 4 cm cube A on the blue 5 cm cube B, centred, and let go.

    ## Action Space
    As v0 (:class:`drake_env.base.ArmCubeEnv`).

    ## Observation Space
    :mod:`drake_env.layout` for objects ``A``, ``B`` and no goal marker: robot (23), A and B pos/quat/vel/angvel (26),
    ``A_com``, ``B_com`` (6): 55 values. The goal point (the heuristics' and the expert's) is the top of B:
    ``B_pos + (0, 0, 4.5 cm)``, where A's centre rests when stacked.

    ## Rewards (staged; ranges as the paper's)
    * Stacked (stage 3: A's centre within 1 cm of B's in xy, 4.5 cm ± 5 mm above it, and resting): ``r = 1``.
    * Else A held (:func:`drake_env.grasp.is_holding`; stage 1, stage 2 once lifted 1 cm):
      ``r = 0.5 + 0.4 (1 - tanh(5 d(A, top of B)))``, in (0.5, 0.9].
    * Else (stage 0): ``r = -0.1 - d(tcp, A)`` (< 0).
    * Success: ``+110`` when stacked with the fingers open and clear of A; it terminates.
    Range 1: never holding A (nor pushing it onto B) gives a negative return; Range 2: holding or stacking without
    letting go gives at most 1 per step, at most 100 over 100 steps; Range 3: a success adds 110 (> 100).
    ``info``: ``is_success``, ``is_grasped``, ``is_stacked``, ``is_released``, ``stage``, ``tcp_to_a_m``,
    ``a_to_goal_m``, ``a_to_b_xy_m``, ``reward_*``, ``sim_failure``.

    ## Starting State
    Arm as Pick-and-Lift; A as Pick-and-Lift's cube (xy in [0.20, 0.32] × [-0.02, 0.22] m, yaw in ±45°); B 9–15 cm
    from A in a uniform direction inside [0.15, 0.37] × [-0.06, 0.26] m, yaw in ±45°.

    ## Episode End
    Success terminates; the time limit (100 steps = 5 s, set at registration) truncates.

    ## Version History
    * v1: initial release.
    """

    objects = (A, B)
    binding = Binding("A", "B_pos", goal_offset=(0.0, 0.0, ON_TOP_Z), release=True)
    centred_m = 0.01
    success_bonus = 110.0

    def initialize_episode(self, rng, options):
        q = self.start_q(rng)
        xy_a = rng.uniform(OBJECT_XY_LOW, OBJECT_XY_HIGH)
        yaw_a = rng.uniform(-math.pi / 4, math.pi / 4)
        xy_b = xy_apart(rng, xy_a, 0.09, 0.15)
        yaw_b = rng.uniform(-math.pi / 4, math.pi / 4)
        self._rest_z = A.size[2] / 2
        objects = {"A": (np.r_[xy_a, A.size[2] / 2], yaw_a), "B": (np.r_[xy_b, B.size[2] / 2], yaw_b)}
        self.start(q, objects, {})

    def evaluate(self, obs):
        L = self.observation_layout
        grasped = self.is_grasped("A")
        d = obs[L["A_pos"]] - obs[L["B_pos"]]
        xy = float(math.hypot(d[0], d[1]))
        stacked = xy < self.centred_m and abs(float(d[2]) - ON_TOP_Z) < 0.005 and self.resting(obs, "A")
        released = self.released(obs, "A")
        lifted = obs[L["A_pos"]][2] > self._rest_z + 0.01
        return {
            "is_success": stacked and released,
            "is_grasped": grasped,
            "is_stacked": stacked,
            "is_released": released,
            "stage": 3 if stacked else (0 if not grasped else (2 if lifted else 1)),
            "tcp_to_a_m": dist(obs, L["tcp_pos"], L["A_pos"]),
            "a_to_goal_m": dist(obs, L["A_pos"], self.goal_point(obs)),
            "a_to_b_xy_m": xy,
        }

    def compute_dense_reward(self, obs, ev):
        return place_reward(ev["is_stacked"], ev["is_grasped"], ev["a_to_goal_m"], ev["tcp_to_a_m"], ev["is_success"],
                            self.success_bonus)  # fmt: skip
