"""Record the v0 replay fixture: ``python tests/data/record_v0.py`` writes ``tests/data/v0_replay.npz``.

Recorded once from the code before the v1 tasks were added (issue 18); ``tests/test_versions.py`` replays it and
requires identical observations, rewards, flags and heuristic features. Do not re-record unless v0 is meant to change
(it is not: a change to v0's behaviour is a new version).
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

import drake_env  # noqa: F401
from drake_env.scripted import Expert
from heuristics import HeuristicSet

OUT = Path(__file__).with_name("v0_replay.npz")
SEED = 3
STEPS = {"drake_env/PickAndLift-v0": 100, "drake_env/Reach-v0": 50}


def record(env_id: str, steps: int) -> dict[str, np.ndarray]:
    """Pick-and-Lift: the scripted expert with seeded action noise (it grasps, lifts, succeeds); Reach: random."""
    env = gym.make(env_id)
    expert = Expert(env)
    rng = np.random.default_rng(SEED)
    obs, _ = env.reset(seed=SEED)
    observations, actions, rewards, flags = [obs], [], [], []
    for _ in range(steps):
        if env_id.startswith("drake_env/Reach"):
            action = rng.uniform(-1, 1, 4).astype(np.float32)  # random: the expert would end it in 2 steps
        else:
            action = np.clip(expert(obs) + rng.normal(0.0, 0.2, 4), -1, 1).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        actions.append(action)
        rewards.append(reward)
        flags.append((terminated, truncated, info.get("is_grasped", False)))
        if terminated or truncated:
            break
    env.close()
    obs = np.stack(observations)
    z = HeuristicSet.parse("all")(obs)
    return {"obs": obs, "actions": np.stack(actions), "rewards": np.array(rewards), "flags": np.array(flags), "z": z}


def main() -> None:
    data = {}
    for env_id, steps in STEPS.items():
        name = env_id.split("/")[1].replace("-", "_")
        for key, value in record(env_id, steps).items():
            data[f"{name}/{key}"] = value
    np.savez_compressed(OUT, **data)


if __name__ == "__main__":
    main()
