"""OffCentreLift-v1: the scripted expert grasping at the box's geometric centre against grasping at its CoM.

    python benchmarks/off_centre_grasp.py [--episodes 100] [--seed 0]

Per grasp point: the success rate, how often the box was held and lifted (stage 2), the largest tilt of the box
while held (median and 10th percentile over episodes), and how often it was dropped (held and lifted, then not held
at the episode's end). Prints one line per grasp point and a JSON object on the last line.
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import numpy as np


def run(grasp_at: str, episodes: int, seed: int) -> dict:
    import drake_env  # noqa: F401
    from drake_env.scripted import Expert

    env = gym.make("drake_env/OffCentreLift-v1")
    expert = Expert(env, grasp_at=grasp_at)
    success, lifted, dropped, max_tilt = [], [], [], []
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        worst, was_lifted, done = 0.0, False, False
        while not done:
            obs, _, terminated, truncated, info = env.step(expert(obs))
            if info["stage"] == 2:
                was_lifted = True
                worst = max(worst, info["tilt_rad"])
            done = terminated or truncated
        success.append(info["is_success"])
        lifted.append(was_lifted)
        dropped.append(was_lifted and not info["is_grasped"])
        max_tilt.append(np.degrees(worst))
    env.close()
    held = [t for t, ok in zip(max_tilt, lifted, strict=True) if ok]
    return {
        "success_rate": float(np.mean(success)),
        "lifted_rate": float(np.mean(lifted)),
        "dropped_rate": float(np.mean(dropped)),
        "max_tilt_deg_median": round(float(np.median(held)), 1) if held else None,
        "max_tilt_deg_p10": round(float(np.percentile(held, 10)), 1) if held else None,
        "max_tilt_deg_p90": round(float(np.percentile(held, 90)), 1) if held else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    out = {"episodes": args.episodes, "seed": args.seed}
    for grasp_at in ("centre", "com"):
        out[grasp_at] = run(grasp_at, args.episodes, args.seed)
        print(grasp_at, out[grasp_at], flush=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
