"""Registered ids never change behaviour: a recorded episode of every registered id replays (issue 18).

``tests/data/v0_replay.npz`` was recorded by ``tests/data/record_v0.py`` from the code before the v1 tasks existed:
per env the actions, and the observations, rewards, (terminated, truncated, is_grasped) flags and the ``all``
heuristic features they produced. ``tests/data/tasks_replay.npz`` (``tests/data/record_tasks.py``, recorded from
the code issue 20's v1 trials run) holds the same for every id after v0, plus ``is_success``, in three segments: an
expert episode with action noise that succeeds on every task, random actions, and a held object pressed onto the
table. It is replayed bit for bit on the CPU kind it was recorded on (AMD EPYC family 25 model 1, AVX2), to the
tolerances below elsewhere.

Bit for bit where the CPU's arithmetic is the recording's: the Intel Xeon and the AVX2-only AMD EPYC, where the
first step already matches exactly. Drake's arithmetic is not the same on every CPU type, though: on an AMD EPYC
with AVX-512 (family 25, model 17, seen 2026-12-21) the first step's observation differs at float32 rounding, and
contact amplifies that to 5e-6 by step 40. There the first step must match to float32 rounding (4 eps relative,
1e-12 absolute), every step to 1e-4, the rewards to 1e-6 relative (a task's also by :data:`REWARD_SLOPE` times the
largest observation difference), the flags exactly, and the recorded observations' z bit for bit. A 0.1% change of
the first action alone moves the first step's observation by 1e-3 (measured on both envs), so a change of dynamics,
reward or observation still fails it.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import drake_env
from ebeac.machine import cpu_model
from heuristics import HeuristicObservation, HeuristicSet

DATA = np.load(Path(__file__).parent / "data" / "v0_replay.npz")
TASKS = np.load(Path(__file__).parent / "data" / "tasks_replay.npz")
TASK_IDS = [task_id for task_id, _, _ in drake_env.TASKS if not task_id.endswith("-v0")]


REWARD_SLOPE = 25.0
"""A bound on how far a task's per-step reward moves per unit of observation error (the largest difference in any
observed value). Its terms, one branch at a time: v3/v4's ``0.25 (1 - tanh(5 d)) + 0.25 (1 - tanh(20 d))`` moves
6.25 per metre of ``d``, a distance between two observed points each off by at most the error in 3 coordinates, so
6.25 · 2 · √3 < 22; their open fraction, 0.25 per 2 cm of one finger coordinate, 12.5; OffCentreLift's tilt term,
0.4 per 90° of tilt, about 1 per unit of quaternion component, beside its CoM distance (a point within 6 cm of the
box's centre, so its error is within a few times the observation's)."""


def assert_replays(observations, rewards, recorded, recorded_rewards, z, recorded_z, starts, exact=None,
                   reward_slope=0.0):  # fmt: skip
    """Bit for bit where ``exact`` (default: where the first step matches bit for bit, the recording's arithmetic),
    else to the tolerances in the module's docstring, the rewards' widened by ``reward_slope`` times the largest
    observation difference seen (0 where the observations match exactly). ``starts``: the indices of the reset
    observations (no simulation step yet)."""
    assert observations.shape == recorded.shape and observations.dtype == recorded.dtype
    for i in starts:
        np.testing.assert_array_equal(observations[i], recorded[i])
    if exact is None:
        exact = np.array_equal(observations[1], recorded[1])
    if exact:
        np.testing.assert_array_equal(observations, recorded)
        np.testing.assert_array_equal(rewards, recorded_rewards)
        np.testing.assert_array_equal(z, recorded_z)
        return
    eps = float(np.finfo(np.float32).eps)  # first step: float32 rounding (values near 0 differ by < 1e-12)
    np.testing.assert_allclose(observations[1], recorded[1], rtol=4 * eps, atol=1e-12)
    np.testing.assert_allclose(observations, recorded, rtol=0, atol=1e-4)
    drift = float(np.abs(observations.astype(float) - recorded).max())
    np.testing.assert_allclose(rewards, recorded_rewards, rtol=1e-6, atol=1e-6 + reward_slope * drift)
    np.testing.assert_allclose(z, recorded_z, rtol=0, atol=1e-4)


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
    np.testing.assert_array_equal(np.array(flags), DATA[f"{name}/flags"])
    np.testing.assert_array_equal(HeuristicSet.parse("all")(recorded), DATA[f"{name}/z"])
    z = HeuristicSet.parse("all")(observations)
    assert_replays(observations, np.array(got_rewards), recorded, rewards, z, DATA[f"{name}/z"], starts=[0])


def test_every_registered_id_is_pinned():
    """A new id gets its recording (record_tasks.py picks up every id after v0), and the recording covers each."""
    assert {f"{i.split('/')[1].replace('-', '_')}/state" for i in TASK_IDS} <= set(TASKS.files)
    assert {i for i in gym.registry if i.startswith("drake_env/")} == set(TASK_IDS) | {
        "drake_env/PickAndLift-v0",
        "drake_env/Reach-v0",
    }
    # the recording tells the versions apart: PickAndPlace-v2 to -v4 share v1's dynamics but not its reward (the
    # pressed-down segment is the one v4's reward changed from v3's), and v2 adds observed values
    states = {v: TASKS[f"PickAndPlace_v{v}/state"] for v in range(1, 5)}
    rewards = {v: TASKS[f"PickAndPlace_v{v}/rewards"] for v in range(1, 5)}
    np.testing.assert_array_equal(states[2][:, : states[1].shape[1]], states[1])
    assert np.array_equal(states[3], states[2]) and np.array_equal(states[4], states[3])
    assert all(not np.array_equal(rewards[v], rewards[v + 1]) for v in range(1, 4))


@pytest.mark.parametrize("env_id", TASK_IDS)
def test_task_episode_replays(env_id):
    """The three recorded segments, each after its reset: the expert episode (it ends in success: the recording
    passes the grasp, the carry and any release), the random actions, and a held object pressed onto the table; with
    the heuristic wrapper's z."""
    name = env_id.split("/")[1].replace("-", "_")
    rec = {k: TASKS[f"{name}/{k}"] for k in ("state", "z", "actions", "rewards", "flags", "starts", "seeds")}
    starts = [int(i) for i in rec["starts"]]
    assert starts[0] == 0 and len(starts) == len(rec["seeds"]) == 3
    assert rec["flags"][starts[1] - 1, 0] and rec["flags"][starts[1] - 1, 3]  # the expert episode ends in success
    env = HeuristicObservation(gym.make(env_id), "all")
    observations, rewards, flags, reset_rows = [], [], [], []
    for i, action in enumerate(rec["actions"]):
        if i in starts:
            reset_rows.append(len(observations))
            observations.append(env.reset(seed=int(rec["seeds"][starts.index(i)]))[0])
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        rewards.append(reward)
        flags.append((terminated, truncated, info.get("is_grasped", False), info["is_success"]))
    hs = env.heuristic_set
    env.close()
    np.testing.assert_array_equal(np.array(flags), rec["flags"])
    for lo, hi in zip(reset_rows, [*reset_rows[1:], len(observations)]):  # the heuristics on the recorded states,
        hs.kin.ik_cache.clear()  # each segment from a cleared IK warm-start cache, as a seeded reset clears it
        np.testing.assert_array_equal(hs(rec["state"][lo:hi]), rec["z"][lo:hi])  # bit for bit
    state = np.stack([o["state"] for o in observations])
    z = np.stack([o["heuristic"] for o in observations])
    # bit for bit on the recording's CPU kind; elsewhere (the Xeon included: only v0's recording was seen to match
    # there exactly) to the tolerances
    exact = cpu_model() == str(TASKS["cpu"])
    assert_replays(state, np.array(rewards), rec["state"], rec["rewards"], z, rec["z"], reset_rows, exact, REWARD_SLOPE)
