"""Registered ids never change behaviour: a recorded v0 episode replays (issue 18).

``tests/data/v0_replay.npz`` was recorded by ``tests/data/record_v0.py`` from the code before the v1 tasks existed:
per env the actions, and the observations, rewards, (terminated, truncated, is_grasped) flags and the ``all``
heuristic features they produced.

Bit for bit where the CPU's arithmetic is the recording's: the Intel Xeon and the AVX2-only AMD EPYC, where the
first step already matches exactly. Drake's arithmetic is not the same on every CPU type, though: on an AMD EPYC
with AVX-512 (family 25, model 17, seen 2026-12-21) the first step's observation differs at float32 rounding, and
contact amplifies that to 5e-6 by step 40. There the first step must match to float32 rounding (4 eps relative,
1e-12 absolute), every step to 1e-4, the rewards to 1e-6 relative, the flags exactly, and the recorded
observations' z bit for bit. A 0.1% change of the first action alone moves the first step's observation by 1e-3
(measured on both envs), so a change of dynamics, reward or observation still fails it.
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
def test_v0_episode_replays(env_id):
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
    np.testing.assert_array_equal(np.array(flags), DATA[f"{name}/flags"])
    np.testing.assert_array_equal(HeuristicSet.parse("all")(recorded), DATA[f"{name}/z"])
    if np.array_equal(observations[1], recorded[1]):  # the recording's arithmetic: everything bit for bit
        np.testing.assert_array_equal(observations, recorded)
        np.testing.assert_array_equal(np.array(got_rewards), rewards)
        np.testing.assert_array_equal(HeuristicSet.parse("all")(observations), DATA[f"{name}/z"])
        return
    eps = float(np.finfo(np.float32).eps)  # first step: float32 rounding (values near 0 differ by < 1e-12)
    np.testing.assert_allclose(observations[1], recorded[1], rtol=4 * eps, atol=1e-12)
    np.testing.assert_allclose(observations, recorded, rtol=0, atol=1e-4)
    np.testing.assert_allclose(np.array(got_rewards), rewards, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(HeuristicSet.parse("all")(observations), DATA[f"{name}/z"], rtol=0, atol=1e-4)
