"""``HeuristicObservation``: a Gymnasium wrapper turning the flat state s into ``{"state": s, "heuristic": z}``."""

from __future__ import annotations

import logging

import gymnasium as gym
import numpy as np

from .kinematics import Kinematics
from .registry import HeuristicSet
from .view import TaskView

log = logging.getLogger(__name__)


class HeuristicObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """Append the heuristic features z = f(s) (paper Sec. 4.1.2) of a :class:`HeuristicSet` to each observation.

    ## Observation Space
    ``Dict(state=<the env's Box>, heuristic=Box(set.low, set.high, (set.dim,), float32))``. z is recomputed
    from the state alone at every ``reset``/``step`` and clipped to its (finite) bounds.

    Works on every task: v0's layout, or a v1 task's (its active object and goal, :mod:`heuristics.view`). Works
    inside ``SyncVectorEnv`` and ``AsyncVectorEnv`` (each copy builds its own Pinocchio data and IK
    cache in its process). ``heuristics`` is a spec string (``"distance,alignment,grasp"``) or a set.
    """

    def __init__(self, env: gym.Env, heuristics: str | HeuristicSet = "distance,alignment,grasp"):
        spec = heuristics.spec if isinstance(heuristics, HeuristicSet) else heuristics
        gym.utils.RecordConstructorArgs.__init__(self, heuristics=spec)  # lets gym.make re-create the wrapped env
        gym.ObservationWrapper.__init__(self, env)
        space = env.observation_space
        if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
            raise ValueError(f"HeuristicObservation needs a flat Box observation space, got {space}")
        view = TaskView.from_env(env)  # v0's layout, or a v1 task's active object and goal
        if space.shape != (view.dim,):
            raise ValueError(f"HeuristicObservation needs a Box({view.dim},) observation space, got {space}")
        if isinstance(heuristics, HeuristicSet):
            self.heuristic_set = HeuristicSet(heuristics.heuristics, Kinematics(heuristics.kin.model), view)
        else:
            self.heuristic_set = HeuristicSet.parse(heuristics, view=view)
        hs = self.heuristic_set
        self.observation_space = gym.spaces.Dict(
            {"state": space, "heuristic": gym.spaces.Box(hs.low, hs.high, (hs.dim,), np.float32)}
        )
        log.debug("heuristics %s: dim %d", hs.spec, hs.dim)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Reset the env; a seeded reset also clears the IK warm-start cache, so that z in an episode begun with
        a seed does not depend on what the process computed before (exact resume at segment boundaries)."""
        if seed is not None:
            self.heuristic_set.kin.ik_cache.clear()
        return super().reset(seed=seed, options=options)

    def observation(self, observation: np.ndarray) -> dict[str, np.ndarray]:
        hs = self.heuristic_set
        z = hs(observation)
        np.clip(z, hs.low, hs.high, out=z)
        return {"state": observation, "heuristic": z}
