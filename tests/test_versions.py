"""Registered ids never change behaviour: a recorded v0 episode replays (issue 18).

``tests/data/v0_replay.npz`` was recorded by ``tests/data/record_v0.py`` from the code before the v1 tasks existed:
per env the actions, and the observations, rewards, (terminated, truncated, is_grasped) flags and the ``all``
heuristic features they produced.

Bit for bit on the CPU types it was recorded and first checked on (Intel Xeon, AVX2-only AMD EPYC). Drake's
arithmetic is not the same on every CPU type, though: on an AMD EPYC with AVX-512 (family 25, model 17, seen
2026-12-21) the first step's observation differs from the recording by 2e-16, and contact amplifies that to 5e-6 by
step 40. So the replay must match to rounding at the first step (1e-12) and to 1e-4 after it, its rewards to 1e-6,
and its flags exactly; the heuristics of the recorded observations must give the recorded z bit for bit. A change of
dynamics, reward or observation shows at 1e-3 or more.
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
    observations, recorded = np.stack(observations), DATA[f"{name}/obs"]
    assert observations.shape == recorded.shape and observations.dtype == recorded.dtype
    np.testing.assert_array_equal(observations[0], recorded[0])  # the reset: no simulation step yet
    np.testing.assert_allclose(observations[1], recorded[1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(observations, recorded, rtol=0, atol=1e-4)
    np.testing.assert_allclose(np.array(got_rewards), rewards, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(np.array(flags), DATA[f"{name}/flags"])
    np.testing.assert_array_equal(HeuristicSet.parse("all")(recorded), DATA[f"{name}/z"])
    np.testing.assert_allclose(HeuristicSet.parse("all")(observations), DATA[f"{name}/z"], rtol=0, atol=1e-4)
