"""Pick-and-Place v3: v2 with a reward for setting the cube down on the goal and for opening the fingers there."""

from __future__ import annotations

import numpy as np

from ..task_env import RELEASE_OPEN_M, place_reward
from ..tasks_v1.pick_and_place import CUBE
from ..tasks_v2.pick_and_place import PickAndPlaceV2

HELD_REWARD = 0.2
"""Reward per step for holding the cube anywhere off the goal (v2: 0.25)."""
CARRY_REWARD = (0.25, 0.25)
"""Added while held: ``0.25 (1 - tanh(5 d)) + 0.25 (1 - tanh(20 d))`` at distance ``d`` from the goal point. The
second, sharper term pays for the last few centimetres (v2's single ``tanh(5 d)`` term changed by 0.03 per cm
there, and its policy stopped 2.5-6.8 cm short)."""
ON_GOAL_REWARD = 0.75
"""Reward per step once the cube is on the goal (within 2 cm of the goal point, its lowest corner within 5 mm of
the table), held or not."""
OPEN_REWARD = 0.25
"""Added on the goal for opening the fingers: ``0.25 open``, ``open`` from 0 with the pads at the cube's faces
(2 cm from the mid-plane) to 1 at :data:`~drake_env.task_env.RELEASE_OPEN_M` (4 cm), where v1's release is met."""
ON_TABLE_M = 0.005
""""On the goal" needs the cube's lowest corner within this height of the table (as v1's placed)."""


def open_fraction(finger_pos: np.ndarray, grip_m: float = CUBE.size[0] / 2) -> float:
    """How far the less open pad is from closed on the cube (0) to v1's release opening (1), clipped to [0, 1]."""
    return float(np.clip((float(np.min(finger_pos)) - grip_m) / (RELEASE_OPEN_M - grip_m), 0.0, 1.0))


class PickAndPlaceV3(PickAndPlaceV2):
    """Put the 4 cm cube on the green mark and let go: as :class:`~drake_env.tasks_v2.pick_and_place.PickAndPlaceV2`
    (scene, start, observation, success, episode end and dynamics the same) but for the reward.

    ## Rewards
    Every per-step reward is at most 1 and success ends the episode, so the success bonus (110) is worth more than
    never finishing for every discount up to 0.99 (``1 / (1 - γ)``: 50 at the learners' default γ = 0.98).

    * On the goal (``info["is_on_goal"]``: the cube within 2 cm of the goal point and its lowest corner within 5 mm of
      the table; unlike v1's placed, it need not be resting): ``r = 0.75 + 0.25 open``, in [0.75, 1], whether held
      or not, with ``open`` as :func:`open_fraction` (0 closed on the cube, 1 at the release opening).
    * Else held (:func:`drake_env.grasp.is_holding`): ``r = 0.2 + 0.25 (1 - tanh(5 d)) + 0.25 (1 - tanh(20 d))``,
      ``d`` the cube's distance to the goal point: in (0.2, 0.7].
    * Else: ``r = -0.1 - d(tcp, cube)`` (< 0), as v1.
    * Success (as v1: placed and resting, fingers open and clear): ``+110``; it terminates.
    Ranges as v1's: 1, negative for an episode that never holds (or pushes) the cube onto the goal; 2, in (0, 100)
    without success; 3, above 100 with it.

    Why (RESULTS.md, v2's learnability check): v2's policy carried the cube to 2.5-6.8 cm of the goal point and
    held it there, lifted, to the end of every episode. v2 paid 0.81 per step for holding it 2.6 cm away and 0.9 at
    the goal, and placing it paid 1 whether the fingers were open or closed: the last few centimetres and the
    release had almost no gradient. v3 pays 0.55 at 2.6 cm against 0.7 at the goal point and 0.75 on it, and 0.25
    more for opening the fingers there.

    ## Observation Space
    As v2: 48 values (:mod:`drake_env.layout`).

    ## Starting State
    As v1 and v2 (the same draws from the same seed).

    ## Episode End
    As v1: success terminates; the time limit (100 steps) truncates.

    ## Version History
    * v3: the reward above; ``info["is_on_goal"]`` added. Observation, scene, start, success and dynamics as v2.
    * v2: ``tcp_to_cube`` and ``cube_to_goal`` observed; a steeper carry reward
      (:mod:`drake_env.tasks_v2.pick_and_place`).
    * v1: initial release (:mod:`drake_env.tasks_v1.pick_and_place`).
    """

    def evaluate(self, obs):
        ev = super().evaluate(obs)
        ev["is_on_goal"] = ev["cube_to_goal_m"] < self.success_m and self.lowest_z(obs, "cube") < ON_TABLE_M
        return ev

    def held_for_reward(self, ev: dict) -> bool:
        """What the reward counts as held: holding (:func:`drake_env.grasp.is_holding`)."""
        return ev["is_grasped"]

    def compute_dense_reward(self, obs, ev):
        on_goal, fingers = ev["is_on_goal"], obs[self.observation_layout["finger_pos"]]
        place = ON_GOAL_REWARD + OPEN_REWARD * open_fraction(fingers) if on_goal else 0.0
        return place_reward(on_goal, self.held_for_reward(ev), ev["cube_to_goal_m"], ev["tcp_to_cube_m"],
                            ev["is_success"], self.success_bonus, held=HELD_REWARD, carry=CARRY_REWARD[0],
                            carry_near=CARRY_REWARD[1], place=place)  # fmt: skip
