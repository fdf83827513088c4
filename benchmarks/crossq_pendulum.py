"""Cross-check of ``--algo crossq`` against sb3-contrib's CrossQ on Pendulum-v1: same settings, 3 seeds each.

    python benchmarks/crossq_pendulum.py [--seeds 0,1,2] [--steps 6000] [--hidden 64] [--out FILE.json]
    python benchmarks/crossq_pendulum.py --seeds 1 --out s1.json ...     # one seed per process, side by side
    python benchmarks/crossq_pendulum.py --merge s0.json s1.json s2.json --out results/crossq_pendulum.json

Both learners get the same budget and hyperparameters (the paper's learning rate 1e-3, Adam β1 0.5, policy delay 3,
batch 256, γ 0.99, 1,000 warm-up steps, α starting at 1 with target entropy −dim(A), actor and twin critic of two
``--hidden``-unit layers: far narrower critics than the paper's 2048, for CPU time), one torch thread, and are
evaluated alike:
10 deterministic episodes reset with seeds ``seed + 10**6 + k`` (this project's evaluation seeds), at every quarter
of the budget. sb3-contrib's CrossQ also batch-normalises its actor; ours renormalises the actor's input only.

Verdict, with the band fixed before the runs: both *learn* when every run's final return exceeds −400 (a random
policy scores about −1,200) and the two *agree* when their mean final returns over the seeds differ by at most 150.
JSON on the last line (also written to ``--out``); human-readable lines before it.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ebeac.machine import cpu_model

LEARNED = -400.0
"""A final mean return above this counts as learned (Pendulum-v1: a random policy scores about −1,200)."""
AGREE = 150.0
"""The largest difference of the two implementations' mean final returns that counts as agreement."""
EVAL_EPISODES = 10
EVAL_SEED_OFFSET = 10**6
COMMON = dict(lr=1e-3, batch_size=256, gamma=0.99, learning_starts=1000, hidden=64, depth=2)


def ours(seed: int, steps: int) -> tuple[list[tuple[int, float]], float]:
    """``([(env_steps, eval return)], wall_s)`` of this project's CrossQ."""
    from ebeac.config import TrainConfig
    from ebeac.files import read_metrics
    from ebeac.run.trainer import Trainer

    with tempfile.TemporaryDirectory() as tmp:
        config = TrainConfig(
            algo="crossq", env_id="Pendulum-v1", heuristics="", seed=seed, total_steps=steps, eval_every=steps // 4,
            eval_episodes=EVAL_EPISODES, eval_seed_offset=EVAL_SEED_OFFSET, learning_starts=COMMON["learning_starts"],
            batch_size=COMMON["batch_size"], hidden=COMMON["hidden"], depth=COMMON["depth"], gamma=COMMON["gamma"],
            actor_lr=COMMON["lr"], critic_lr=COMMON["lr"], temperature_lr=COMMON["lr"], init_temperature=1.0,
            buffer_size=steps, torch_threads=1, run_dir=f"{tmp}/run", progress=False, tensorboard=False,
            replays=False,
        )  # fmt: skip
        t0 = time.perf_counter()
        Trainer(config).train()
        wall = time.perf_counter() - t0
        rows = read_metrics(Path(tmp) / "run" / "metrics.csv")
    return [(int(r["env_steps"]), float(r["eval_headline_return"])) for r in rows], wall


def sb3(seed: int, steps: int) -> tuple[list[tuple[int, float]], float]:
    """The same with sb3-contrib's CrossQ (evaluated by hand, on the same episode seeds)."""
    import gymnasium as gym
    import torch
    from sb3_contrib import CrossQ
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    eval_env = gym.make("Pendulum-v1")
    curve: list[tuple[int, float]] = []

    def evaluate(model) -> float:
        returns = []
        for k in range(EVAL_EPISODES):
            obs, _ = eval_env.reset(seed=seed + EVAL_SEED_OFFSET + k)
            total, done = 0.0, False
            while not done:
                action, _ = model.predict(obs, deterministic=True)
                obs, reward, terminated, truncated, _ = eval_env.step(action)
                total += float(reward)
                done = terminated or truncated
            returns.append(total)
        return float(np.mean(returns))

    class EveryQuarter(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % (steps // 4) == 0:
                curve.append((self.num_timesteps, evaluate(self.model)))
            return True

    width = [COMMON["hidden"]] * COMMON["depth"]
    model = CrossQ(
        "MlpPolicy", gym.make("Pendulum-v1"), learning_rate=COMMON["lr"], batch_size=COMMON["batch_size"],
        gamma=COMMON["gamma"], learning_starts=COMMON["learning_starts"], buffer_size=steps, seed=seed, device="cpu",
        policy_kwargs=dict(net_arch=dict(pi=width, qf=width)),
    )  # fmt: skip
    t0 = time.perf_counter()
    model.learn(steps, callback=EveryQuarter())
    return curve, time.perf_counter() - t0


def verdict(out: dict) -> None:
    """Fill ``out["verdict"]`` from the final returns of both implementations, and print it."""
    seeds = out["seeds"]
    finals = {name: [out[name][str(s)]["final"] for s in seeds] for name in ("ours", "sb3")}
    learned = all(f > LEARNED for f in finals["ours"] + finals["sb3"])
    gap = abs(float(np.mean(finals["ours"])) - float(np.mean(finals["sb3"])))
    out["verdict"] = {"both_learn": learned, "mean_final_gap": round(gap, 1), "agree": learned and gap <= AGREE}
    for name in ("ours", "sb3"):
        seeds_text = ", ".join(f"{f:.1f}" for f in finals[name])
        print(f"{name:4s} final mean {np.mean(finals[name]):8.1f}  (seeds: {seeds_text})")
    print(f"both learn: {learned}; gap of the means {gap:.1f} (band {AGREE:g}): agree = {out['verdict']['agree']}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--steps", type=int, default=6_000)
    parser.add_argument("--hidden", type=int, default=COMMON["hidden"], help="width of every layer of both learners")
    parser.add_argument("--which", default="ours,sb3", help="ours, sb3 or both")
    parser.add_argument("--merge", nargs="+", metavar="JSON", help="combine the outputs of one-seed runs")
    parser.add_argument("--out", default=None, help="also write the JSON here")
    args = parser.parse_args(argv)
    if args.merge:
        parts = [json.loads(Path(f).read_text()) for f in args.merge]
        out = {k: v for k, v in parts[0].items() if k not in ("ours", "sb3", "verdict")}
        out["seeds"] = [s for part in parts for s in part["seeds"]]
        for name in ("ours", "sb3"):
            out[name] = {k: v for part in parts for k, v in part.get(name, {}).items()}
    else:
        COMMON["hidden"] = args.hidden
        seeds = [int(s) for s in args.seeds.split(",")]
        runners = {"ours": ours, "sb3": sb3}
        out = {"steps": args.steps, "seeds": seeds, "settings": COMMON, "band": {"learned": LEARNED, "agree": AGREE}}
        out["cpu"] = cpu_model()
        out["python"] = platform.python_version()
        for name in args.which.split(","):
            out[name] = {}
            for seed in seeds:
                curve, wall = runners[name](seed, args.steps)
                out[name][str(seed)] = {"curve": curve, "final": curve[-1][1], "wall_s": round(wall, 1)}
                print(f"{name:4s} seed {seed}: " + "  ".join(f"{s}: {r:8.1f}" for s, r in curve) + f"  ({wall:.0f} s)")
                sys.stdout.flush()
    if "ours" in out and "sb3" in out:
        verdict(out)
    if args.out:
        Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
