"""Pick-and-Place v4: v3, but a cube set down on the table while still in the fingers stays "in hand"."""

from __future__ import annotations

import math

import numpy as np

from ..grasp import GRASP_MIN_FORCE_N
from ..tasks_v3.pick_and_place import PickAndPlaceV3


def both_pads_press(f_P: np.ndarray) -> bool:
    """Each pad pushes on the object with at least :data:`~drake_env.grasp.GRASP_MIN_FORCE_N`, in any direction."""
    return all(math.sqrt(float(f @ f)) >= GRASP_MIN_FORCE_N for f in f_P[:2])


class PickAndPlaceV4(PickAndPlaceV3):
    """Put the 4 cm cube on the green mark and let go: as :class:`~drake_env.tasks_v3.pick_and_place.PickAndPlaceV3`
    (scene, start, observation, success, episode end and dynamics the same) but for what the reward counts as held.

    ## Rewards
    v3's, with "held" replaced by *in hand* (``info["is_in_hand"]``): holding (:func:`drake_env.grasp.is_holding`),
    or in hand at the previous step and both pads still pushing on the cube with at least 1 N in any direction. A
    grasp can only be started by holding; once started, it lasts while both pads stay on the cube. ``is_grasped``
    (and the stages) stay v1's, holding only.

    * On the goal (as v3): ``r = 0.75 + 0.25 open``, in [0.75, 1].
    * Else in hand: ``r = 0.2 + 0.25 (1 - tanh(5 d)) + 0.25 (1 - tanh(20 d))``, in (0.2, 0.7].
    * Else: ``r = -0.1 - d(tcp, cube)`` (< 0). Success (as v1): ``+110``; it terminates.
    Every per-step reward is at most 1 and success ends the episode, so the bonus beats never finishing for every
    discount up to 0.99. Ranges as v1's: 1, negative for an episode that never holds (or pushes) the cube onto the
    goal; 2, in (0, 100) without success; 3, above 100 with it.

    Why (RESULTS.md, v3's learnability check, and a probe of its SAC policy at 150k steps): lowering a held cube onto
    the table pushes the pads down its sides, their forces turn upward past the holding rule's 40 degrees, and v3
    paid -0.11 instead of about 0.5: setting the cube down anywhere but within 2 cm of the goal was a cliff, and the
    policies hovered 2-5 cm above and beside the goal. The press from above (issue 18) still pays nothing: it never
    starts with holding.

    ## Observation Space
    As v2: 48 values (:mod:`drake_env.layout`).

    ## Starting State
    As v1 (the same draws from the same seed).

    ## Episode End
    As v1: success terminates; the time limit (100 steps) truncates.

    ## Version History
    * v4: "held" in the reward is *in hand* (above); ``info["is_in_hand"]`` added. All else as v3.
    * v3: a reward for the last centimetres, for setting the cube down and for opening the fingers on the goal
      (:mod:`drake_env.tasks_v3.pick_and_place`).
    * v2: ``tcp_to_cube`` and ``cube_to_goal`` observed; a steeper carry reward.
    * v1: initial release (:mod:`drake_env.tasks_v1.pick_and_place`).
    """

    def initialize_episode(self, rng, options):
        self._in_hand = False
        super().initialize_episode(rng, options)

    def evaluate(self, obs):
        ev = super().evaluate(obs)
        pressing = self._stepped and both_pads_press(self.pad_forces.f_P["cube"])
        self._in_hand = bool(ev["is_grasped"] or (self._in_hand and pressing))
        ev["is_in_hand"] = self._in_hand
        return ev

    def held_for_reward(self, ev: dict) -> bool:
        """In hand (see Rewards), not only holding."""
        return ev["is_in_hand"]
