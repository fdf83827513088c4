"""Does ``torch.compile`` pay for our learners on this CPU? Updates/s eager vs compiled, in one run.

    python benchmarks/compile_throughput.py [--algos sac,ebeac] [--precision highest] [--updates 100] [--rounds 3]

Modes, each on a fresh ``Agent`` at Pick-and-Lift's sizes (default networks, batch 256, one torch thread) with a
filled replay buffer (``learner_throughput.ours``' data):

* ``eager``: ``Agent.update`` as trained (fused Adam, stacked networks);
* ``modules``: ``torch.compile`` (inductor) on the critics', targets' and actors' forward passes, the rest eager;
* ``update``: ``torch.compile`` on the whole ``Agent.update`` (graph breaks at the backward calls), with stock
  ``torch.optim.Adam(foreach=True)``: our ``FusedAdam`` calls ``torch._fused_adam_`` directly, which inductor's
  functionalisation rejects.

Compilation happens in ``--warmup`` updates (timed separately, ``compile_s``); then the modes are timed in turns,
``--rounds`` times, and the median counts. JSON on the last line: per algorithm and mode ``updates_per_s`` and
``over_eager``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import warnings

import numpy as np
import torch
from learner_throughput import ACTION_DIM, HEURISTIC_DIM, STATE_DIM, _random_rows

MODES = ("eager", "modules", "update")


def build(algo: str, mode: str, rows: int = 20_000):
    from ebeac.algos import registry
    from ebeac.algos.agent import Agent
    from ebeac.config import TrainConfig
    from ebeac.rollout.buffer import ReplayBuffer

    dz = HEURISTIC_DIM if registry.get(algo).needs_z else 0
    config = TrainConfig(algo=algo, heuristics="distance,alignment,grasp")
    buf = ReplayBuffer(rows, STATE_DIM, dz, ACTION_DIM, seed=0)
    buf.add(**_random_rows(rows, dz))
    torch.manual_seed(0)
    agent = Agent(config, STATE_DIM, dz, -np.ones(ACTION_DIM, np.float32), np.ones(ACTION_DIM, np.float32))
    update = agent.update
    if mode == "modules":
        for module in (agent.critics, agent.targets):
            module.forward = torch.compile(module.forward, dynamic=False)
        agent.actors.sample = torch.compile(agent.actors.sample, dynamic=False)
    elif mode == "update":
        for name in ("actor_opt", "critic_opt", "temp_opt"):
            group = getattr(agent, name).param_groups[0]
            setattr(agent, name, torch.optim.Adam(group["params"], lr=group["lr"], foreach=True))
        update = torch.compile(agent.update, dynamic=False)

    def steps(n: int) -> None:
        for _ in range(n):
            update(buf.sample(256))

    return steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algos", default="sac,ebeac")
    parser.add_argument("--precision", default="highest", help="torch.set_float32_matmul_precision")
    parser.add_argument("--updates", type=int, default=100, help="timed updates per round")
    parser.add_argument("--warmup", type=int, default=20, help="updates before timing (compilation happens here)")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    warnings.filterwarnings("ignore")
    torch.set_num_threads(1)
    torch.set_float32_matmul_precision(args.precision)
    learners, compile_s = {}, {}
    for algo in args.algos.split(","):
        for mode in MODES:
            steps = build(algo, mode)
            t0 = time.perf_counter()
            steps(args.warmup)
            compile_s[(algo, mode)] = time.perf_counter() - t0
            learners[(algo, mode)] = steps
    rates: dict[tuple[str, str], list[float]] = {key: [] for key in learners}
    for _ in range(args.rounds):
        for key, steps in learners.items():
            t0 = time.perf_counter()
            steps(args.updates)
            rates[key].append(args.updates / (time.perf_counter() - t0))
            print(*key, f"{rates[key][-1]:.1f} updates/s", flush=True)
    out: dict = {"precision": args.precision, "threads": 1, "updates": args.updates, "rounds": args.rounds}
    for algo in args.algos.split(","):
        eager = statistics.median(rates[(algo, "eager")])
        out[algo] = {
            mode: {
                "updates_per_s": round(statistics.median(rates[(algo, mode)]), 1),
                "over_eager": round(statistics.median(rates[(algo, mode)]) / eager, 3),
                "compile_s": round(compile_s[(algo, mode)], 1),
            }
            for mode in MODES
        }
    out["torch"] = str(torch.__version__)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
