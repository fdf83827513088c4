"""The behaviour of Eq. 5 (Alg. 1 l.6), written once: the in-process loop, ``--overlap`` and collector processes
all collect through :class:`Behaviour`.

Per environment step and per env: m ~ Bernoulli(ε) (only for algorithms with π_z); during the warm-up a uniform
random action, else the learner's action with policy m (π_z if m = 1 else π_s); the transition built in the schema
of :mod:`ebeac.transitions`; at an episode's end its return, and (DIAYN) a new skill c ~ Uniform{0..K-1}. Every draw
comes from the one generator given (the trainer's, or a collector's own), in this order: m, the warm-up action, then
the skills of the episodes that ended, in env order. Stepping the envs is the caller's (a vector env, with or
without ``step_async``, or one env in a collector process).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import torch

from ebeac.transitions import as_rows

if TYPE_CHECKING:
    from ebeac.algos.learner import Learner
    from ebeac.config import TrainConfig


class Behaviour:
    """The state of collection over ``n`` envs: the current (s, z), the episodes' skills and running returns.

    Args:
        config: the run's configuration (ε, the algorithm's spec, the number of skills K).
        n: envs stepped together.
        action_low, action_high: Box bounds (the warm-up draws uniformly between them).
        rng: where every draw comes from.
        device: the learner's device (observations are sent there to act).
    """

    def __init__(self, config: TrainConfig, n: int, action_low, action_high, rng: np.random.Generator, device) -> None:
        spec = config.spec
        self.n, self.rng, self.device = n, rng, torch.device(device)
        self.epsilon = float(config.epsilon or 0.0) if spec.needs_z else None
        self.skills = config.skills if spec.needs_skills else 0
        self.low, self.high = np.asarray(action_low, np.float32), np.asarray(action_high, np.float32)
        self.s = self.z = None
        self.skill = np.zeros(n, np.int64)
        self.ep_return = np.zeros(n)

    def start(self, s: np.ndarray, z: np.ndarray) -> None:
        """New episodes in every env from observations ``s: (n, ds), z: (n, dz)``: new skills, returns at 0."""
        self.s, self.z = s, z
        self.skill = self.rng.integers(0, self.skills, size=self.n) if self.skills else np.zeros(self.n, np.int64)
        self.ep_return = np.zeros(self.n)

    def choose(self, learner: Learner, warmup: bool) -> tuple[np.ndarray, np.ndarray]:
        """``(action (n, A) float32, m (n,) int64)`` for the current observations (Eq. 5)."""
        n = self.n
        m = (self.rng.random(n) < self.epsilon).astype(np.int64) if self.epsilon is not None else np.zeros(n, np.int64)
        if warmup:
            action = self.rng.uniform(self.low, self.high, size=(n, self.low.size))
        else:
            to = lambda x: torch.from_numpy(x).to(self.device)  # noqa: E731
            skill = to(self.skill) if self.skills else None
            action = learner.act(to(self.s), to(self.z), skill, to(m)).cpu().numpy()
        return action.astype(np.float32), m

    def record(
        self, action, m, reward, next_s, next_z, terminated, done, s, z
    ) -> tuple[dict[str, np.ndarray], list[tuple[int, float]]]:
        """The step's transitions (s' and z' are the true next observations, also at an episode's end) and the
        episodes that ended, ``[(env index, return)]``; then the envs go on from ``s, z`` (reset where done)."""
        rows = as_rows(self.n, m=m, s=self.s, z=self.z, a=action, r=reward, next_s=next_s, next_z=next_z,
                       terminated=terminated, skill=self.skill)  # fmt: skip
        self.ep_return += reward
        ended = []
        for i in np.flatnonzero(done):
            ended.append((int(i), float(self.ep_return[i])))
            self.ep_return[i] = 0.0
            if self.skills:
                self.skill[i] = self.rng.integers(0, self.skills)
        self.s, self.z = s, z
        return rows, ended
