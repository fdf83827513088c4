"""Record the task-layer replay fixture: ``python tests/data/record_tasks.py`` writes ``tests/data/tasks_replay.npz``.

Recorded once (2026-12-23, at commit ee574b5, on the AVX2-only AMD EPYC, family 25 model 1) from the code the v1
experiments of issue 20 run, for every registered id after v0 (``PickAndLift-v1`` ... ``PickAndPlace-v4``).
``tests/test_versions.py`` replays it as it replays ``v0_replay.npz``. Do not re-record unless an id is meant to
change (it is not: a change to an id's dynamics, reward or observation is a new version).

Each env: three segments (:func:`record`), each after a reset: an expert episode with action noise, through the
approach, the grasp, the carry and any release, to success; random actions (arm motion and contact the expert never
makes); a held object pressed onto the table. Stored per env: the actions, the observations (each reset's
included), the rewards, the (terminated, truncated, is_grasped, is_success) flags, the ``all`` heuristic features z
of every observation, and each segment's first action index and reset seed; and the recording CPU
(``ebeac.machine.cpu_model()``).
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

import drake_env
from drake_env.scripted import Expert
from ebeac.machine import cpu_model
from heuristics import HeuristicObservation

OUT = Path(__file__).with_name("tasks_replay.npz")
NOISE = 0.1
RANDOM_STEPS = 30
PRESS_STEPS = 8
SEEDS = (3, 4, 5)
"""The reset seeds of the three segments: the expert episode, the random actions, the set-down."""
IDS = [task_id for task_id, _, _ in drake_env.TASKS if not task_id.endswith("-v0")]


def record(env_id: str) -> dict[str, np.ndarray]:
    """Three segments, each after a reset: the expert with action noise to the episode's end (it succeeds on every
    task); ``RANDOM_STEPS`` uniform random actions; the noiseless expert until it holds the object 3 cm above its
    start, then ``PRESS_STEPS`` steps straight down with the gripper closed, pressing the held object onto the table
    (the case ``PickAndPlace-v4``'s reward changed from v3's)."""
    env = HeuristicObservation(gym.make(env_id), "all")
    base = env.unwrapped
    obj_z = base.observation_layout[f"{base.binding.object}_pos"].start + 2
    expert, rng = Expert(env), np.random.default_rng(SEEDS[0])
    observations, actions, rewards, flags, starts = [], [], [], [], []

    def step(action) -> tuple:
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs), actions.append(action), rewards.append(reward)
        flags.append((terminated, truncated, bool(info.get("is_grasped", False)), bool(info["is_success"])))
        return obs, terminated or truncated, flags[-1][2]

    def reset(seed: int):
        obs, _ = env.reset(seed=seed)
        observations.append(obs)
        starts.append(len(actions))
        return obs

    obs, done = reset(SEEDS[0]), False
    while not done:
        obs, done, _ = step(np.clip(expert(obs["state"]) + rng.normal(0.0, NOISE, 4), -1, 1).astype(np.float32))
    reset(SEEDS[1])
    for _ in range(RANDOM_STEPS):
        if step(rng.uniform(-1, 1, 4).astype(np.float32))[1]:
            break
    obs = reset(SEEDS[2])
    z0, done, held = float(obs["state"][obj_z]), False, False
    while not done and not (held and obs["state"][obj_z] > z0 + 0.03):
        obs, done, held = step(expert(obs["state"]).astype(np.float32))
    assert held and not done, f"{env_id}: the expert did not lift the object"
    for _ in range(PRESS_STEPS):
        if step(np.array([0.0, 0.0, -1.0, 1.0], np.float32))[1]:
            break
    env.close()
    return {
        "state": np.stack([o["state"] for o in observations]),
        "z": np.stack([o["heuristic"] for o in observations]),
        "actions": np.stack(actions),
        "rewards": np.array(rewards),
        "flags": np.array(flags),
        "starts": np.array(starts),
        "seeds": np.array(SEEDS),
    }


def main() -> None:
    data = {"cpu": np.array(cpu_model())}  # the recording's CPU: bit for bit there (tests/test_versions.py)
    for env_id in IDS:
        name = env_id.split("/")[1].replace("-", "_")
        for key, value in record(env_id).items():
            data[f"{name}/{key}"] = value
    np.savez_compressed(OUT, **data)


if __name__ == "__main__":
    main()
