"""Env steps per second: each env and action mode, one process and an AsyncVectorEnv over 2 workers.

    python benchmarks/env_throughput.py [--steps 2000] [--panda] [--case PickAndLift-v0_ee_delta_heuristics]

Random actions (uniform in the action box), episodes auto-reset. ``PickAndLift-v0_ee_delta_heuristics`` is
the target case of the fast-env issue: Pick-and-Lift in ``ee_delta`` mode wrapped in the default heuristic
set (``distance,alignment,grasp``), as training runs it. With ``--panda`` (needs the ``bench``
extra: ``pip install -c constraints.txt -e ".[bench]"``) it also measures panda-gym's
``PandaPickAndPlace-v3`` in the same run; all are also given as simulated seconds per wall-clock second.
Prints one line per measurement and a JSON object on the last line.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym

DEFAULT_HEURISTICS = "distance,alignment,grasp"
"""The ``*_heuristics`` case wraps the env in ``heuristics.HeuristicObservation(env, DEFAULT_HEURISTICS)``."""


def _make(env_id, heuristics=None, **kwargs):
    def thunk():
        import drake_env  # noqa: F401

        if env_id.startswith("Panda"):
            import panda_gym  # noqa: F401
        env = gym.make(env_id, **kwargs)
        if heuristics is not None:
            from heuristics import HeuristicObservation

            env = HeuristicObservation(env, heuristics)
        return env

    return thunk


def single(env_id, steps, heuristics=None, **kwargs) -> float:
    env = _make(env_id, heuristics, **kwargs)()
    env.reset(seed=0)
    env.action_space.seed(0)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return rate


def vector(env_id, steps, workers=2, heuristics=None, **kwargs) -> float:
    envs = gym.vector.AsyncVectorEnv([_make(env_id, heuristics, **kwargs) for _ in range(workers)])
    envs.reset(seed=0)
    envs.action_space.seed(0)
    for _ in range(10):
        envs.step(envs.action_space.sample())
    n = steps // workers
    t0 = time.perf_counter()
    for _ in range(n):
        envs.step(envs.action_space.sample())
    rate = n * workers / (time.perf_counter() - t0)
    envs.close()
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--panda", action="store_true", help="also measure panda-gym's PandaPickAndPlace-v3")
    parser.add_argument("--case", action="append", help="measure only this case (a key of the JSON); repeatable")
    args = parser.parse_args()
    from drake_env.scene import PhysicsConfig

    control_dt = PhysicsConfig().control_dt
    out: dict = {}
    # The target case first: Pick-and-Lift, ee_delta, with the default heuristic wrapper.
    cases = [("drake_env/PickAndLift-v0", "ee_delta", DEFAULT_HEURISTICS)]
    cases += [("drake_env/PickAndLift-v0", "ee_delta", None), ("drake_env/PickAndLift-v0", "joint_delta", None)]
    cases += [("drake_env/Reach-v0", "ee_delta", None), ("drake_env/Reach-v0", "joint_delta", None)]
    for env_id, mode, heuristics in cases:
        key = f"{env_id.split('/')[1]}_{mode}" + ("_heuristics" if heuristics else "")
        if args.case and key not in args.case:
            continue
        one = single(env_id, args.steps, heuristics, action_mode=mode)
        two = vector(env_id, args.steps, heuristics=heuristics, action_mode=mode)
        out[key] = {
            "steps_per_s": round(one, 1),
            "async2_steps_per_s": round(two, 1),
            "async2_speedup": round(two / one, 3),
            "sim_s_per_wall_s": round(one * control_dt, 2),
        }
        print(key, out[key], flush=True)
    if args.panda:
        one = single("PandaPickAndPlace-v3", args.steps)
        dt = 0.04  # panda-gym: 20 PyBullet substeps of 2 ms per env step
        out["PandaPickAndPlace-v3"] = {"steps_per_s": round(one, 1), "sim_s_per_wall_s": round(one * dt, 2)}
        print("PandaPickAndPlace-v3", out["PandaPickAndPlace-v3"], flush=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
