"""Learner test fixtures: tiny test environments and a fake ``heuristics`` package (z = f(s) without Drake)."""

from __future__ import annotations

import sys
import types

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces

torch.set_num_threads(1)  # tiny networks: one thread is fastest, and the CPUs are shared


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: small learning tests (seconds each; still run in CI)")


class CountEnv(gym.Env):
    """s = (t/10, x). Terminates at t = 4 (success) when the episode's coin says so, else TimeLimit truncates at 6."""

    metadata: dict = {"render_modes": []}

    def __init__(self, render_mode: str | None = None, nan_after: int | None = None) -> None:
        self.observation_space = spaces.Box(-10.0, 10.0, (2,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.render_mode = render_mode
        self.nan_after = nan_after
        self.total_steps = 0

    def _obs(self) -> np.ndarray:
        return np.array([self.t / 10.0, self.x], dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.t, self.x = 0, float(self.np_random.uniform(-1, 1))
        self.terminates = bool(self.np_random.random() < 0.5)
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        self.total_steps += 1
        self.x = float(np.clip(self.x + 0.1 * action[0], -5, 5))
        reward = -abs(self.x) - 0.01 * float(np.square(action).sum())
        if self.nan_after is not None and self.total_steps > self.nan_after:
            reward = float("nan")
        terminated = self.terminates and self.t >= 4
        return self._obs(), reward, terminated, False, {"is_success": terminated}


class BrokenEnv(CountEnv):
    """CountEnv whose 30th step raises (a bug in an env, seen from a collector process)."""

    def step(self, action):
        if self.total_steps >= 29:
            raise RuntimeError("BrokenEnv: step 30 failed")
        return super().step(action)


class TargetEnv(gym.Env):
    """s = (x, target) on a line; a moves x by 0.25·a; r = −|x − target|. Learnable in about a thousand steps."""

    metadata: dict = {"render_modes": []}

    def __init__(self, render_mode: str | None = None) -> None:
        self.observation_space = spaces.Box(-3.0, 3.0, (2,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.render_mode = render_mode

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.x, self.target = self.np_random.uniform(-1, 1, size=2)
        return np.array([self.x, self.target], np.float32), {}

    def step(self, action):
        self.x = float(np.clip(self.x + 0.25 * float(action[0]), -3, 3))
        gap = abs(self.x - self.target)
        return np.array([self.x, self.target], np.float32), -gap, False, False, {"is_success": gap < 0.1}


gym.register("ebeac_test/Target-v0", entry_point=TargetEnv, max_episode_steps=10)
gym.register("ebeac_test/Count-v0", entry_point=CountEnv, max_episode_steps=6)
gym.register("ebeac_test/Broken-v0", entry_point=lambda **kw: BrokenEnv(**kw), max_episode_steps=6)
gym.register("ebeac_test/NanReward-v0", entry_point=lambda **kw: CountEnv(nan_after=120, **kw), max_episode_steps=6)

FAKE_HEURISTICS = {"norm": 1, "first": 1, "sign": 1, "gap": 1}


class FakeHeuristicSet:
    def __init__(self, names: tuple[str, ...]) -> None:
        self.names = names
        self.dim = sum(FAKE_HEURISTICS[n] for n in names)

    @classmethod
    def parse(cls, spec: str) -> FakeHeuristicSet:
        names = tuple(n.strip() for n in spec.split(",") if n.strip())
        for n in names:
            if n not in FAKE_HEURISTICS:
                raise ValueError(f"unknown heuristic {n!r}; valid: {', '.join(FAKE_HEURISTICS)}")
        if len(set(names)) != len(names):
            raise ValueError(f"repeated heuristic in {spec!r}")
        return cls(names)

    def __call__(self, s: np.ndarray) -> np.ndarray:
        parts = {"norm": [np.linalg.norm(s)], "first": [s[0]], "sign": [np.sign(s[0])], "gap": [s[-1] - s[0]]}
        return np.concatenate([parts[n] for n in self.names]).astype(np.float32)


class FakeHeuristicObservation(gym.ObservationWrapper):
    """Box obs s -> Dict(state=s, heuristic=z), z = f(s) (stands in for heuristics.HeuristicObservation)."""

    def __init__(self, env: gym.Env, spec: str) -> None:
        super().__init__(env)
        self.set = FakeHeuristicSet.parse(spec)
        big = np.full(self.set.dim, 100.0, np.float32)
        self.observation_space = spaces.Dict(state=env.observation_space, heuristic=spaces.Box(-big, big))

    def observation(self, observation):
        return {"state": observation, "heuristic": self.set(observation)}


@pytest.fixture
def fake_heuristics(monkeypatch):
    """Install the fake ``heuristics`` package for the test's duration (valid names: norm, first, sign, gap)."""
    module = types.ModuleType("heuristics")
    module.HeuristicSet = FakeHeuristicSet
    module.HeuristicObservation = FakeHeuristicObservation
    module.available = lambda: list(FAKE_HEURISTICS)
    monkeypatch.setitem(sys.modules, "heuristics", module)
    return module


TINY = dict(
    env_id="ebeac_test/Count-v0",
    heuristics="norm,first",
    total_steps=200,
    learning_starts=50,
    eval_every=100,
    eval_episodes=1,
    batch_size=16,
    hidden=16,
    skills=2,
    progress=False,
    tensorboard=False,
)
"""A TrainConfig that trains in well under a second."""


@pytest.fixture
def tiny(tmp_path):
    """``tiny(**overrides)`` -> TrainConfig with a fresh run dir under tmp_path."""
    from ebeac.config import TrainConfig

    counter = iter(range(1000))

    def make(**overrides) -> TrainConfig:
        values = dict(TINY, run_dir=str(tmp_path / f"run{next(counter)}"))
        values.update(overrides)
        return TrainConfig(**values)

    return make
