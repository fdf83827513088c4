"""Cost of the heuristic features z = f(s): microseconds per observation, per family and for sets.

Compared with the cost of one Pick-and-Lift step measured in the same run (targets: the default set
``distance,alignment,grasp`` at most 10% of a step, ``all`` at most 30%). Observations come from seeded
episodes (scripted expert, then random actions), evaluated in episode order as an env wrapper would see
them; each measurement starts from an empty IK cache and is the best of ``--repeats``.

    python benchmarks/heuristics_cost.py [--episodes 4] [--repeats 3]

The last line of the output is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import drake_env  # noqa: F401  (registers the envs)
import heuristics
from drake_env.scripted import Expert

DEFAULT_SET = "distance,alignment,grasp"


def collect(episodes: int, seed: int) -> tuple[np.ndarray, float]:
    """Observations in episode order, and the mean wall time of one env step (s)."""
    env = gym.make("drake_env/PickAndLift-v0")
    env.action_space.seed(seed)
    expert = Expert(env)
    observations, step_time, steps = [], 0.0, 0
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        for t in range(100):
            observations.append(obs)
            action = expert(obs) if (i % 2 == 0 and t < 40) else env.action_space.sample()
            start = time.perf_counter()
            obs, _, terminated, truncated, _ = env.step(action)
            step_time += time.perf_counter() - start
            steps += 1
            if terminated or truncated:
                break
    env.close()
    return np.stack(observations), step_time / steps


def cost_us(hs: heuristics.HeuristicSet, observations: np.ndarray, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        hs.kin.ik_cache.clear()
        start = time.perf_counter()
        for obs in observations:
            hs(obs)
        best = min(best, (time.perf_counter() - start) / len(observations))
    return best * 1e6


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=4)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    observations, step_s = collect(args.episodes, args.seed)
    kin = heuristics.Kinematics()
    sets = {name: name for name in heuristics.available()}
    sets["default"] = DEFAULT_SET
    sets["all"] = "all"
    per_obs_us = {}
    for label, spec in sets.items():
        hs = heuristics.HeuristicSet.parse(spec, kin)
        per_obs_us[label] = round(cost_us(hs, observations, args.repeats), 2)
        print(f"{label:>14}: {per_obs_us[label]:8.1f} us/obs  (dim {hs.dim})")
    step_us = step_s * 1e6
    print(f"{'env step':>14}: {step_us:8.1f} us  (drake_env/PickAndLift-v0, {len(observations)} steps)")
    result = {
        "benchmark": "heuristics_cost",
        "observations": len(observations),
        "step_us": round(step_us, 1),
        "per_obs_us": per_obs_us,
        "default_set": DEFAULT_SET,
        "ratio_default_to_step": round(per_obs_us["default"] / step_us, 4),
        "ratio_all_to_step": round(per_obs_us["all"] / step_us, 4),
        "target_default_max": 0.10,
        "target_all_max": 0.30,
    }
    result["meets_targets"] = bool(result["ratio_default_to_step"] <= 0.10 and result["ratio_all_to_step"] <= 0.30)
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
