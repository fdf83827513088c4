"""Registered ids never change behaviour: a recorded v0 episode replays bit for bit (issue 18).

``tests/data/v0_replay.npz`` was recorded by ``tests/data/record_v0.py`` from the code before the v1 tasks existed:
per env the actions, and the observations, rewards, (terminated, truncated, is_grasped) flags and the ``all``
heuristic features they produced. Replaying the actions must reproduce every value exactly.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import drake_env  # noqa: F401
from heuristics import HeuristicSet

DATA = np.load(Path(__file__).parent / "data" / "v0_replay.npz")


@pytest.mark.parametrize("env_id", ["drake_env/PickAndLift-v0", "drake_env/Reach-v0"])
def test_v0_episode_replays_bit_for_bit(env_id):
    name = env_id.split("/")[1].replace("-", "_")
    actions, rewards = DATA[f"{name}/actions"], DATA[f"{name}/rewards"]
    env = gym.make(env_id)
    obs, _ = env.reset(seed=3)
    observations, got_rewards, flags = [obs], [], []
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        got_rewards.append(reward)
        flags.append((terminated, truncated, info.get("is_grasped", False)))
    env.close()
    observations = np.stack(observations)
    np.testing.assert_array_equal(observations, DATA[f"{name}/obs"])
    np.testing.assert_array_equal(np.array(got_rewards), rewards)
    np.testing.assert_array_equal(np.array(flags), DATA[f"{name}/flags"])
    np.testing.assert_array_equal(HeuristicSet.parse("all")(observations), DATA[f"{name}/z"])
