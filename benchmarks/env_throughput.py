"""Env steps per second: each env and action mode, one process and an AsyncVectorEnv over 2 workers.

    python benchmarks/env_throughput.py [--steps 2000] [--panda] [--case PickAndLift-v0_ee_delta_heuristics]
    python benchmarks/env_throughput.py --v1 --rounds 5 --steps 1000 --no-vector --profile   # issue 18's ratios

``--v1`` adds every v1 task in ``ee_delta`` mode with the default heuristics; ``--rounds N`` measures every case N
times, interleaved (round 1: each case once, then round 2, ...), and reports each case's median, so that the ratios
(``"ratios"`` in the JSON: ``PickAndLift-v1`` over ``PickAndLift-v0`` and ``Stack-v1`` over ``PickAndLift-v1``, both
with the default heuristics; the median over rounds of each round's ratio) compare cases measured side by side on a
shared machine. ``--profile`` adds where a
Pick-and-Lift-v1 step's time goes (``"profile"``). The JSON names the CPU (``"cpu"``).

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

from ebeac.machine import cpu_model

PANDA = "PandaPickAndPlace-v3"
PANDA_DT = 0.04
"""panda-gym's env step: 20 PyBullet substeps of 2 ms."""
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
    parser.add_argument(
        "--panda", action="store_true", help="also measure panda-gym's PandaPickAndPlace-v3, in the same rounds"
    )
    parser.add_argument("--case", action="append", help="measure only this case (a key of the JSON); repeatable")
    parser.add_argument("--v1", action="store_true", help="also every v1 task, ee_delta, default heuristics")
    parser.add_argument("--rounds", type=int, default=1, help="interleaved rounds per case; the median is reported")
    parser.add_argument("--no-vector", action="store_true", help="skip the 2-worker AsyncVectorEnv measurements")
    parser.add_argument("--profile", action="store_true", help="also profile a PickAndLift-v1 step (step_profile)")
    args = parser.parse_args()
    import statistics

    import drake_env
    from drake_env.scene import PhysicsConfig

    control_dt = PhysicsConfig().control_dt
    out: dict = {"cpu": cpu_model()}
    # The target case first: Pick-and-Lift, ee_delta, with the default heuristic wrapper.
    cases = [("drake_env/PickAndLift-v0", "ee_delta", DEFAULT_HEURISTICS)]
    if args.v1:
        cases += [(t, "ee_delta", DEFAULT_HEURISTICS) for t, _, _ in drake_env.TASKS if t.endswith("-v1")]
    cases += [("drake_env/PickAndLift-v0", "ee_delta", None), ("drake_env/PickAndLift-v0", "joint_delta", None)]
    cases += [("drake_env/Reach-v0", "ee_delta", None), ("drake_env/Reach-v0", "joint_delta", None)]
    keyed = {}
    for env_id, mode, heuristics in cases:
        key = f"{env_id.split('/')[1]}_{mode}" + ("_heuristics" if heuristics else "")
        if not args.case or key in args.case:
            keyed[key] = (env_id, mode, heuristics)
    if args.panda:  # measured in the same interleaved rounds as the others, for paired ratios
        keyed[PANDA] = (PANDA, None, None)
    rates: dict[str, list[float]] = {key: [] for key in keyed}
    for _ in range(args.rounds):
        for key, (env_id, mode, heuristics) in keyed.items():
            kwargs = {} if mode is None else {"action_mode": mode}
            rates[key].append(single(env_id, args.steps, heuristics, **kwargs))
    for key, (env_id, mode, heuristics) in keyed.items():
        one = statistics.median(rates[key])
        dt = PANDA_DT if key == PANDA else control_dt
        out[key] = {"steps_per_s": round(one, 1), "sim_s_per_wall_s": round(one * dt, 2)}
        if key == PANDA:
            if args.rounds > 1:
                out[key]["rounds_steps_per_s"] = [round(r, 1) for r in rates[key]]
            print(key, out[key], flush=True)
            continue
        if args.rounds > 1:
            out[key]["rounds_steps_per_s"] = [round(r, 1) for r in rates[key]]
        if not args.no_vector:
            two = vector(env_id, args.steps, heuristics=heuristics, action_mode=mode)
            out[key].update(async2_steps_per_s=round(two, 1), async2_speedup=round(two / one, 3))
        print(key, out[key], flush=True)
    ratios = {}
    for name, (num, den) in {
        "PickAndLift-v1_over_v0": ("PickAndLift-v1_ee_delta_heuristics", "PickAndLift-v0_ee_delta_heuristics"),
        "Stack-v1_over_PickAndLift-v1": ("Stack-v1_ee_delta_heuristics", "PickAndLift-v1_ee_delta_heuristics"),
        "PickAndLift-v1_over_panda": ("PickAndLift-v1_ee_delta_heuristics", PANDA),
        "PickAndLift-v0_over_panda": ("PickAndLift-v0_ee_delta_heuristics", PANDA),
    }.items():
        if num in rates and den in rates:
            # Paired: round by round (the two cases measured seconds apart), then the median over rounds; also the
            # ratio of the two cases' medians (less robust to the machine's load changing between rounds).
            per_round = [a / b for a, b in zip(rates[num], rates[den], strict=True)]
            ratios[name] = round(statistics.median(per_round), 3)
            ratios[name + "_of_medians"] = round(statistics.median(rates[num]) / statistics.median(rates[den]), 3)
            ratios[name + "_per_round"] = [round(r, 3) for r in per_round]
    if ratios:
        out["ratios"] = ratios
        print("ratios", ratios, flush=True)
    if args.profile:
        from step_profile import profile

        out["profile"] = profile("drake_env/PickAndLift-v1", min(args.steps, 1000), DEFAULT_HEURISTICS)
        print("profile", out["profile"], flush=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
