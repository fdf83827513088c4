"""Where two AsyncVectorEnv workers lose their speed-up: the per-step round trip to a worker process.

    python benchmarks/vector_env_latency.py [--steps 600]

Measures Pick-and-Lift (default heuristics, random actions) steps/s in process, with one AsyncVectorEnv worker and
with two, in one run, plus the main process's CPU seconds. One worker does the same simulation as in process, so
``round_trip_ms = 1000/async1 − 1000/in_process`` is the pipe-and-wake-up cost the lock-step vector env adds to
every step. JSON on the last line.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

from ebeac.envs import env_fn, make_env

ENV, HEURISTICS = "drake_env/PickAndLift-v0", "distance,alignment,grasp"


def in_process(steps: int) -> float:
    env = make_env(ENV, HEURISTICS)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(50):
        env.step(rng.uniform(-1, 1, 4).astype(np.float32))
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
        if term or trunc:
            env.reset()
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return rate


def vector(n: int, steps: int) -> tuple[float, float]:
    fns = [env_fn(ENV, HEURISTICS) for _ in range(n)]
    env = gym.vector.AsyncVectorEnv(fns, autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(50):
        env.step(rng.uniform(-1, 1, (n, 4)).astype(np.float32))
    c0, t0 = time.process_time(), time.perf_counter()
    for _ in range(steps):
        env.step(rng.uniform(-1, 1, (n, 4)).astype(np.float32))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    env.close()
    return n * steps / wall, cpu / (n * steps)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=600, help="vector steps per measurement")
    args = parser.parse_args()
    local = in_process(args.steps)
    one, cpu1 = vector(1, args.steps)
    two, cpu2 = vector(2, args.steps)
    out = {
        "in_process_steps_per_s": round(local, 1),
        "async1_steps_per_s": round(one, 1),
        "async2_steps_per_s": round(two, 1),
        "async2_over_in_process": round(two / local, 3),
        "async2_over_async1": round(two / one, 3),
        "round_trip_ms": round(1000 / one - 1000 / local, 3),
        "main_cpu_ms_per_env_step": {"async1": round(1000 * cpu1, 3), "async2": round(1000 * cpu2, 3)},
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
