"""Pick-and-Place v2: v1 with the cube-to-goal vector observed and a steeper reward for carrying the cube there."""

from __future__ import annotations

from ..task_env import place_reward
from ..tasks_v1.pick_and_place import PickAndPlaceV1

HELD_REWARD = 0.25
"""Reward per step for holding the cube anywhere (v1: 0.5)."""
CARRY_REWARD = 0.65
"""Added for holding it at the goal point, ``CARRY_REWARD (1 - tanh(5 d))`` at distance ``d`` (v1: 0.4)."""


class PickAndPlaceV2(PickAndPlaceV1):
    """Put the 4 cm cube on the green mark and let go: as :class:`~drake_env.tasks_v1.pick_and_place.PickAndPlaceV1`
    (scene, start, success, episode end and dynamics the same) but for two changes.

    ## Observation Space
    v1's 42 values, then ``tcp_to_cube`` (3, the cube's centre minus the TCP) and ``cube_to_goal`` (3, the goal
    point minus the cube's centre), m, world frame: 48 values (:mod:`drake_env.layout`).

    ## Rewards
    * Placed (stage 3): ``r = 1``.
    * Else held: ``r = 0.25 + 0.65 (1 - tanh(5 d(cube, goal point)))``, in (0.25, 0.9] (v1: ``0.5 + 0.4 (...)``).
    * Else: ``r = -0.1 - d(tcp, cube)``; success adds ``+110`` and terminates. The Ranges are v1's.

    Why: in v1's learnability check (EBE-AC(0.1), seed 0; RESULTS.md) the policy held and lifted the cube in its
    evaluations but did not bring it within 8 cm of the goal or place it. v1 pays 0.69 per step for holding the cube
    12 cm from the goal and 0.9 at it, a difference of 0.21; v2 pays 0.55 against 0.9, 0.35 apart, and gives the
    policy the direction to carry the cube in, rather than two absolute positions.

    ## Starting State
    As v1 (the same draws from the same seed).

    ## Episode End
    As v1: success terminates; the time limit (100 steps) truncates.

    ## Version History
    * v2: ``tcp_to_cube`` and ``cube_to_goal`` observed; holding pays 0.25 (was 0.5) plus 0.65 (was 0.4) for
      closeness to the goal.
    * v1: initial release (:mod:`drake_env.tasks_v1.pick_and_place`).
    """

    relative_obs = True

    def compute_dense_reward(self, obs, ev):
        placed, grasped, success = ev["is_placed"], ev["is_grasped"], ev["is_success"]
        return place_reward(placed, grasped, ev["cube_to_goal_m"], ev["tcp_to_cube_m"], success, self.success_bonus,
                            held=HELD_REWARD, carry=CARRY_REWARD)  # fmt: skip
