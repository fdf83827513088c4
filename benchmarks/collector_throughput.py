"""Collection over collector processes (``--collectors``): steps/s with 1 and 2 collectors, in one run.

    python benchmarks/collector_throughput.py [--steps 3000] [--chunk 50] [--algo ebeac]

Each collector runs its own Pick-and-Lift env (default heuristics) and a copy of the policies (untrained, default
sizes, one torch thread) and is asked for chunks of ``--chunk`` steps, with the actor weights sent along every
chunk, as in training (``ebeac.rollout.collectors.CollectorPool``). Baseline: the same collection in
process (``ebeac.rollout.collectors`` code, no pipe). The learner is idle here: this is collection's own scaling,
the issue's "2 worker processes at least 1.7x one". JSON on the last line.
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from ebeac.algos.agent import Agent
from ebeac.config import TrainConfig
from ebeac.rollout.collectors import CollectorPool, _Collector


def _config(algo: str) -> TrainConfig:
    config = TrainConfig(algo=algo, env_id="drake_env/PickAndLift-v0", progress=False, tensorboard=False)
    config.validate()
    return config


def in_process(config: TrainConfig, steps: int, chunk: int) -> float:
    collector = _Collector(config)
    weights = collector.learner.acting_state()
    collector.reset(0)
    collector.collect(chunk, 0, weights)  # warm-up
    t0 = time.perf_counter()
    for _ in range(steps // chunk):
        collector.collect(chunk, 0, collector.learner.acting_state())
    rate = (steps // chunk) * chunk / (time.perf_counter() - t0)
    collector.close()
    return rate


def pooled(config: TrainConfig, steps: int, chunk: int, n: int) -> float:
    pool = CollectorPool(config, n)
    try:
        learner = Agent(config, *pool_dims(config))  # the learner's side: whose weights are sent
        weights = learner.acting_state()
        pool.reset(list(range(n)))
        pool.send(chunk, 0, weights)
        pool.receive()  # warm-up
        rounds = max(1, steps // (chunk * n))
        t0 = time.perf_counter()
        for _ in range(rounds):
            pool.send(chunk, 0, learner.acting_state())
            pool.receive()
        return rounds * chunk * n / (time.perf_counter() - t0)
    finally:
        pool.close()


def pool_dims(config: TrainConfig):
    from ebeac.rollout.envs import make_env, obs_dims

    env = make_env(config.env_id, config.effective_heuristics)
    ds, dz = obs_dims(env.observation_space)
    low, high = env.action_space.low, env.action_space.high
    env.close()
    return ds, dz, low, high


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000, help="env steps per measurement (summed over collectors)")
    parser.add_argument("--chunk", type=int, default=50, help="steps per collector per round (collect_chunk)")
    parser.add_argument("--algo", default="ebeac", help="whose policies act (sac, ebeac, ...)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = _config(args.algo)
    local = in_process(config, args.steps, args.chunk)
    one = pooled(config, args.steps, args.chunk, 1)
    two = pooled(config, args.steps, args.chunk, 2)
    out = {
        "algo": args.algo,
        "chunk": args.chunk,
        "in_process_steps_per_s": round(local, 1),
        "collectors1_steps_per_s": round(one, 1),
        "collectors2_steps_per_s": round(two, 1),
        "collectors2_over_collectors1": round(two / one, 3),
        "collectors2_over_in_process": round(two / local, 3),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
