"""End-to-end training speed (env steps and gradient steps per second) by way of collecting.

    python benchmarks/train_throughput.py [--algo ebeac] [--utd 1,0.5] [--steps 1500] [--rounds 2]
        [--precision highest] [--modes sequential,overlap] [--env drake_env/PickAndLift-v0]

Modes: ``sequential`` (the default loop), ``overlap`` (``--overlap``), ``collectorsN`` (``--collectors N``). For
each setting (mode × UTD × matmul precision) a ``Trainer`` collects ``--warmup`` random steps
(``learning_starts``; the buffer fills, nothing is timed) and then ``--steps`` steps with policy actions and
``utd`` updates per step; the figure is that second segment's ``env_steps_per_s`` and ``updates_per_s`` from
``metrics.csv`` (collection + updates; no evaluation). Settings are run in turns, ``--rounds`` times, and the
median counts (the CPUs are shared). JSON on the last line: per setting the rates, and ``speedup`` of each mode
over ``sequential`` per UTD and precision (same run).
"""

from __future__ import annotations

import argparse
import json
import logging
import statistics
import tempfile
from pathlib import Path

from ebeac.machine import cpu_model


def one(
    algo: str, env: str, utd: float, mode: str, precision: str, warmup: int, steps: int, out: Path, threads: int = 1
) -> dict:
    from ebeac.config import TrainConfig
    from ebeac.run.trainer import Trainer

    config = TrainConfig(
        algo=algo, env_id=env, utd=utd, overlap=mode == "overlap", matmul_precision=precision, learning_starts=warmup,
        collectors=int(mode[len("collectors"):]) if mode.startswith("collectors") else 0,
        eval_every=warmup, total_steps=warmup + steps, eval_episodes=0, replays=False, tensorboard=False,
        progress=False, seed=0, run_dir=str(out), torch_threads=threads,
    )  # fmt: skip
    row = Trainer(config).train()
    return {"env_steps_per_s": row["env_steps_per_s"], "updates_per_s": row["updates_per_s"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algo", default="ebeac")
    parser.add_argument("--env", default="drake_env/PickAndLift-v0")
    parser.add_argument("--utd", default="1,0.5", help="comma-separated update-to-data ratios")
    parser.add_argument("--precision", default="highest", help="comma-separated matmul precisions")
    parser.add_argument("--modes", default="sequential,overlap", help="sequential, overlap, collectors1, ...")
    parser.add_argument("--warmup", type=int, default=1000, help="random steps first (not timed)")
    parser.add_argument("--steps", type=int, default=1500, help="timed steps per setting")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--threads", default="1", help="comma-separated learner torch thread counts (torch_threads)")
    args = parser.parse_args()
    logging.basicConfig(level=logging.WARNING)
    modes = args.modes.split(",")
    for mode in modes:
        if mode not in ("sequential", "overlap") and not (mode.startswith("collectors") and mode[10:].isdigit()):
            parser.error(f"unknown mode {mode!r}; valid: sequential, overlap, collectorsN (N >= 1)")
    threads = [int(x) for x in args.threads.split(",")]
    settings = [
        (float(u), m, p, k)
        for p in args.precision.split(",")
        for u in args.utd.split(",")
        for k in threads
        for m in modes
    ]
    rates: dict[str, list[dict]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.rounds):
            for utd, mode, precision, k in settings:
                name = _name(utd, mode, precision, k)
                out = Path(tmp) / f"{name}-{r}"
                result = one(args.algo, args.env, utd, mode, precision, args.warmup, args.steps, out, k)
                rates.setdefault(name, []).append(result)
                print(name, json.dumps({k: round(v, 1) for k, v in result.items()}), flush=True)
    summary: dict = {"algo": args.algo, "env": args.env, "steps": args.steps, "rounds": args.rounds, "cpu": cpu_model(),
                     "settings": {}}  # fmt: skip
    for name, rs in rates.items():
        summary["settings"][name] = {
            key: round(statistics.median(r[key] for r in rs), 1) for key in ("env_steps_per_s", "updates_per_s")
        }
    speedups = {}
    if "sequential" in modes:  # over sequential collection with 1 learner thread (the default), same UTD and precision
        for utd, mode, precision, k in settings:
            base = _name(utd, "sequential", precision, threads[0])
            if (mode, k) != ("sequential", threads[0]):
                on = summary["settings"][_name(utd, mode, precision, k)]["env_steps_per_s"]
                speedups[_name(utd, mode, precision, k)] = round(on / summary["settings"][base]["env_steps_per_s"], 3)
    summary["speedup"] = speedups
    print(json.dumps(summary))


def _name(utd: float, mode: str, precision: str, threads: int) -> str:
    """``utd0.5-collectors1-highest`` (1 learner thread, the default), ``...-t2`` for 2 threads."""
    return f"utd{utd:g}-{mode}-{precision}" + (f"-t{threads}" if threads != 1 else "")


if __name__ == "__main__":
    main()
