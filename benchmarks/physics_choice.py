"""How the physics settings were chosen: does a scripted grasp hold the cube while lifting, and how fast?

    python benchmarks/physics_choice.py [--episodes 10]

For each (time step, SAP approximation): the cube's height drift after resting 2 s on the table, the
scripted expert's success rate on Pick-and-Lift, the fraction of its grasped steps with the cube lifted,
and env steps per second. JSON on the last line.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import drake_env  # noqa: F401
from drake_env.scene import PhysicsConfig
from drake_env.scripted import Expert
from models.observation import OBSERVATION_LAYOUT as L


def measure(physics: PhysicsConfig, episodes: int) -> dict:
    env = gym.make("drake_env/PickAndLift-v0", physics=physics)
    obs, _ = env.reset(seed=0)
    for _ in range(40):  # 2 s of doing nothing
        obs, *_ = env.step(np.array([0, 0, 0, -1], np.float32))
    drift = abs(float(obs[L["cube_pos"]][2]) - 0.02)
    expert = Expert(env)
    successes, steps, lifted, grasped, failures = 0, 0, 0, 0, 0
    t0 = time.perf_counter()
    for ep in range(episodes):
        obs, info = env.reset(seed=1000 + ep)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(expert(obs))
            steps += 1
            grasped += info["is_grasped"]
            lifted += info["stage"] == 2
            failures += info["sim_failure"]
            done = terminated or truncated
        successes += info["is_success"]
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return {
        "time_step": round(physics.time_step, 5),
        "approximation": physics.discrete_contact_approximation,
        "rest_drift_m": round(drift, 5),
        "expert_success": successes / episodes,
        "lifted_while_grasped": round(lifted / max(grasped, 1), 3),
        "sim_failures": failures,
        "steps_per_s": round(rate, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument(
        "--time-steps",
        type=float,
        nargs="+",
        default=[0.002, 0.005, 0.01, 0.0125, 0.05 / 3, 0.025],
        help="physics time steps to try, s (each should divide the 50 ms control period)",
    )
    args = parser.parse_args()
    rows = []
    for dt in args.time_steps:
        for approx in ("lagged", "similar"):
            row = measure(PhysicsConfig(time_step=dt, discrete_contact_approximation=approx), args.episodes)
            print(row, flush=True)
            rows.append(row)
    # Output ports computed on demand instead of sampled each physics step (no change to the dynamics).
    row = measure(PhysicsConfig(use_sampled_output_ports=False), args.episodes)
    row["use_sampled_output_ports"] = False
    print(row, flush=True)
    rows.append(row)
    print(json.dumps({"rows": rows}))


if __name__ == "__main__":
    main()
