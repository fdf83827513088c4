"""Gradient updates per second of our SAC and EBE-AC learners against Stable-Baselines3's SAC, in one run.

    python benchmarks/learner_throughput.py [--threads 1,2] [--updates 300] [--rounds 3] [--precision highest,medium]

Sizes are Pick-and-Lift's (s: 39, z: 15 for ``distance,alignment,grasp``, a: 4) at the default network sizes
(hidden 256, depth 2, batch 256). Each learner gets a replay buffer filled with ``--rows`` random transitions and
is timed on whole gradient steps, minibatch sampling included: ``agent.update(buffer.sample(256))`` for ours (one
EBE-AC update trains both learners, π_s and π_z with their critics and temperatures) and
``model.train(gradient_steps=N, batch_size=256)`` for SB3's SAC (``MlpPolicy``, ``net_arch=[256, 256]``,
automatic entropy coefficient, target update every step). After ``--warmup`` updates each, the learners are timed
in turns, ``--rounds`` times (the CPUs are shared: the median round counts), for each torch thread count in
``--threads`` (a round stops early after ``--max-seconds``: with 2 threads on 2 busy shared cores an update can
take 100× longer, one thread waiting for the other to be scheduled). SB3 comes from the optional ``bench``
extra (``pip install -c constraints.txt -e ".[bench]"``); without it only our learners are measured and the
script says so.

``--precision highest,medium`` also measures every learner (SB3's too, so the ratios stay like for like) with
``torch.set_float32_matmul_precision("medium")``: float32 matmuls with bfloat16 inputs and float32 accumulation
(oneDNN on AMX), our ``matmul_precision`` option.

Prints one line per measurement and a JSON object on the last line: ``sac_updates_per_s``, ``ebeac_updates_per_s``,
``sb3_sac_updates_per_s``, ``sac_over_sb3``, ``ebeac_over_sb3`` at the best thread setting of the first precision
(``precision_medium`` holds the same keys for the second), ``by_threads`` with the same keys per thread count
(``"1"``, ``"2"``, ``"1-medium"``, ...), and the settings.
"""

from __future__ import annotations

import argparse
import json
import logging
import statistics
import time

import numpy as np
import torch

STATE_DIM, HEURISTIC_DIM, ACTION_DIM = 39, 15, 4
BATCH, HIDDEN, DEPTH = 256, 256, 2


def _random_rows(n: int, dz: int, seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return dict(
        m=rng.integers(0, 2, n),
        s=rng.normal(size=(n, STATE_DIM)).astype(np.float32),
        z=rng.uniform(-1, 1, size=(n, dz)).astype(np.float32),
        a=rng.uniform(-1, 1, size=(n, ACTION_DIM)).astype(np.float32),
        r=rng.normal(size=n).astype(np.float32),
        next_s=rng.normal(size=(n, STATE_DIM)).astype(np.float32),
        next_z=rng.uniform(-1, 1, size=(n, dz)).astype(np.float32),
        terminated=(rng.random(n) < 0.05).astype(np.float32),
        skill=np.zeros(n, np.int64),
    )


def ours(algo: str, rows: int, overrides: dict):
    """A ``steps(n)`` closure doing ``n`` of our gradient updates on a filled buffer."""
    from ebeac.algos import registry
    from ebeac.algos.agent import Agent
    from ebeac.config import TrainConfig
    from ebeac.rollout.buffer import ReplayBuffer

    dz = HEURISTIC_DIM if registry.get(algo).needs_z else 0
    config = TrainConfig(
        algo=algo, heuristics="distance,alignment,grasp", hidden=HIDDEN, depth=DEPTH, batch_size=BATCH, **overrides
    )
    buf = ReplayBuffer(rows, STATE_DIM, dz, ACTION_DIM, seed=0)
    buf.add(**_random_rows(rows, dz))
    torch.manual_seed(0)
    agent = Agent(config, STATE_DIM, dz, -np.ones(ACTION_DIM, np.float32), np.ones(ACTION_DIM, np.float32))

    def steps(n: int) -> None:
        for _ in range(n):
            agent.update(buf.sample(BATCH))

    return steps


def sb3_sac(rows: int):
    """A ``steps(n)`` closure doing ``n`` SB3 SAC gradient updates; None when stable-baselines3 is missing."""
    try:
        import gymnasium as gym
        from stable_baselines3 import SAC
        from stable_baselines3.common.logger import configure
    except ImportError:
        return None

    class Spaces(gym.Env):
        observation_space = gym.spaces.Box(-10.0, 10.0, (STATE_DIM,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (ACTION_DIM,), np.float32)

    model = SAC(
        "MlpPolicy", Spaces(), buffer_size=rows, batch_size=BATCH, policy_kwargs=dict(net_arch=[HIDDEN] * DEPTH),
        device="cpu", seed=0,
    )  # fmt: skip
    model.set_logger(configure(None, []))
    data = _random_rows(rows, 0)
    rb = model.replay_buffer
    rb.observations[:, 0] = data["s"]
    rb.next_observations[:, 0] = data["next_s"]
    rb.actions[:, 0] = data["a"]
    rb.rewards[:, 0] = data["r"]
    rb.dones[:, 0] = data["terminated"]
    rb.full, rb.pos = True, 0

    def steps(n: int) -> None:
        model.train(gradient_steps=n, batch_size=BATCH)

    return steps


def _rate(steps, n: int, max_s: float) -> float:
    """Updates/s over ``n`` updates, or over as many chunks of 10 as fit in ``max_s`` seconds."""
    done, t0 = 0, time.perf_counter()
    while done < n and (done == 0 or time.perf_counter() - t0 < max_s):
        steps(min(10, n - done))
        done += min(10, n - done)
    return done / (time.perf_counter() - t0)


def _parse_overrides(items: list[str]) -> dict:
    out = {}
    for item in items:
        key, _, value = item.partition("=")
        out[key] = json.loads(value) if value not in ("true", "false") else value == "true"
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--threads", default="1,2", help="comma-separated torch thread counts to measure")
    parser.add_argument(
        "--precision",
        default="highest",
        help="comma-separated torch.set_float32_matmul_precision values to measure (applied to every learner, "
        "SB3 included): highest (fp32, the default maths) | medium (bf16 matmul inputs, fp32 accumulation)",
    )
    parser.add_argument("--updates", type=int, default=300, help="timed updates per learner per round")
    parser.add_argument("--rounds", type=int, default=3, help="timed rounds (the median counts)")
    parser.add_argument("--warmup", type=int, default=50, help="untimed updates per learner first")
    parser.add_argument("--max-seconds", type=float, default=20.0, help="time limit of one learner's round")
    parser.add_argument("--rows", type=int, default=100_000, help="replay buffer rows")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="TrainConfig override")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    overrides = _parse_overrides(args.set)
    learners = {"sac": ours("sac", args.rows, overrides), "ebeac": ours("ebeac", args.rows, overrides)}
    sb3 = sb3_sac(args.rows)
    if sb3 is None:
        print("stable-baselines3 is not installed (optional `bench` extra): measuring our learners only", flush=True)
    else:
        learners["sb3_sac"] = sb3
    by_threads = {}
    settings = [(p, int(t)) for p in args.precision.split(",") for t in args.threads.split(",")]
    for precision, threads in settings:
        torch.set_float32_matmul_precision(precision)
        torch.set_num_threads(threads)
        for steps in learners.values():
            _rate(steps, args.warmup, args.max_seconds)
        rates: dict[str, list[float]] = {name: [] for name in learners}
        for _ in range(args.rounds):
            for name, steps in learners.items():
                rates[name].append(_rate(steps, args.updates, args.max_seconds))
        result = {f"{name}_updates_per_s": round(statistics.median(r), 1) for name, r in rates.items()}
        if sb3 is not None:
            for name in ("sac", "ebeac"):
                result[f"{name}_over_sb3"] = round(
                    statistics.median(rates[name]) / statistics.median(rates["sb3_sac"]), 3
                )
        result["rounds"] = {name: [round(x, 1) for x in r] for name, r in rates.items()}
        key = str(threads) if precision == "highest" else f"{threads}-{precision}"
        by_threads[key] = result
        print(f"threads={threads} precision={precision}", json.dumps(result), flush=True)
    out: dict = {}
    for precision in args.precision.split(","):
        keys = [str(t) if precision == "highest" else f"{t}-{precision}" for t in args.threads.split(",")]
        best = max(keys, key=lambda k: by_threads[k]["sac_updates_per_s"])
        headline = {k: v for k, v in by_threads[best].items() if k != "rounds"}
        headline["best_threads"] = int(best.split("-")[0])
        if precision == "highest" or not out:
            out.update(headline, precision=precision)
        else:
            out[f"precision_{precision}"] = headline
    out.update(
        by_threads=by_threads, overrides=overrides, torch=str(torch.__version__),
        batch_size=BATCH, hidden=HIDDEN, depth=DEPTH, state_dim=STATE_DIM, heuristic_dim=HEURISTIC_DIM,
        action_dim=ACTION_DIM, updates=args.updates, rounds=args.rounds,
    )  # fmt: skip
    print(json.dumps(out))


if __name__ == "__main__":
    main()
