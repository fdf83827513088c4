"""Wall-clock time and env steps until the evaluation success rate first reaches a threshold.

    python benchmarks/time_to_success.py [--algos sac,ebeac] [--seeds 0,1,2] [--cap-minutes 30]
        [--threshold 0.8] [--env drake_env/PickAndLift-v0] [--out runs/tts] [-- EXTRA ebeac-train FLAGS]

Each (algo, seed) runs ``ebeac-train`` in a subprocess (one at a time, so timings are not shared between
runs) and is stopped at the first evaluation whose headline success rate (π_s; see
``ebeac.config.HEADLINE_POLICY``) reaches the threshold, or at the cap. The first time π_z reaches it is
reported too for EBE-AC. ``wall_s`` is the run's own training wall clock from ``metrics.csv``
(collection, updates and evaluation; process start-up excluded). JSON on the last line.

``--from-runs DIR`` runs nothing: it reads finished run directories under DIR (e.g. a sweep's trials
``sac-s0``, ``ebeac-eps0.1-...-s0``) and reports the same figures from their ``metrics.csv``.

``sb3-sac`` in ``--algos`` runs Stable-Baselines3's SAC (the peer a user would pick instead) on the same env, budget
and evaluation (every ``--eval-every`` steps, ``--eval-episodes`` deterministic episodes seeded as ours: seed +
10**6 + k; success is the env's ``is_success``), in a subprocess of its own, with our defaults where the two
share a setting (batch 256, 256x256 networks, gamma 0.98, tau 0.005, lr 3e-4, 5,000 random steps first, initial
entropy coefficient 0.1 tuned to -dim(A), buffer 10**6) and ``--sb3-utd`` gradient steps per env step (0.5 as
``--preset fast``: one gradient step every 2 env steps). Everything else is SB3's default, as a user would run it:
no observation normalisation, and torch's default thread count (all cores). Its ``wall_s`` is measured the same way
(training and evaluation, from the first step).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import shutil
import subprocess
import sys
import time
from pathlib import Path

from ebeac.machine import cpu_model


def _rows(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _first(rows: list[dict], key: str, threshold: float) -> dict | None:
    for r in rows:
        value = float(r.get(key) or "nan")
        if not math.isnan(value) and value >= threshold:
            return {"env_steps": int(float(r["env_steps"])), "wall_s": round(float(r["wall_s"]), 1)}
    return None


def run_one(algo, seed, args, extra) -> dict:
    run_dir = Path(args.out) / f"{algo}-s{seed}"
    if run_dir.exists():
        shutil.rmtree(run_dir)
    if algo == "sb3-sac":
        cmd = [sys.executable, __file__, "--sb3-worker", "--seed", str(seed), "--env", args.env, "--out", str(run_dir)]
        cmd += ["--max-steps", str(args.max_steps), "--sb3-utd", str(args.sb3_utd)]
        cmd += ["--eval-every", str(args.eval_every), "--eval-episodes", str(args.eval_episodes)]
    else:
        cmd = [sys.executable, "-m", "ebeac.run.cli", "--algo", algo, "--seed", str(seed), "--env", args.env]
        cmd += ["--eval-every", str(args.eval_every), "--eval-episodes", str(args.eval_episodes)]
        cmd += ["--total-steps", str(args.max_steps), "--run-dir", str(run_dir), "--no-progress", *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60 * args.cap_minutes + 120  # start-up allowance; the cap itself is on wall_s
    hit = None
    try:
        while proc.poll() is None and time.time() < deadline:
            time.sleep(2.0)
            rows = _rows(run_dir / "metrics.csv")
            hit = _first(rows, "eval_headline_success", args.threshold)
            if hit or (rows and float(rows[-1]["wall_s"]) > 60 * args.cap_minutes):
                break
    finally:
        proc.terminate()
        proc.wait()
    return _summarise(algo, seed, _rows(run_dir / "metrics.csv"), args.threshold)


def _summarise(algo, seed, rows, threshold) -> dict:
    hit = _first(rows, "eval_headline_success", threshold)
    last = rows[-1] if rows else {}
    out = {
        "algo": algo,
        "seed": seed,
        "reached": hit is not None,
        "env_steps": hit["env_steps"] if hit else None,
        "wall_s": hit["wall_s"] if hit else None,
        "evaluated_env_steps": int(float(last.get("env_steps", 0))),
        "evaluated_wall_s": round(float(last.get("wall_s", 0.0)), 1),
        "best_headline_success": max((float(r["eval_headline_success"]) for r in rows), default=math.nan),
    }
    if algo in ("ebeac", "ebeac-diayn"):
        out["pi_z_first"] = _first(rows, "eval_pi_z_success", threshold)
        out["best_pi_z_success"] = max((float(r["eval_pi_z_success"]) for r in rows), default=math.nan)
    return out


def from_run(algo, seed, args) -> dict:
    import json as _json

    for cfg_path in sorted(Path(args.from_runs).rglob("config.json")):
        cfg = _json.loads(cfg_path.read_text())
        if cfg.get("algo") == algo and cfg.get("seed") == seed and cfg.get("env_id") == args.env:
            out = _summarise(algo, seed, _rows(cfg_path.parent / "metrics.csv"), args.threshold)
            out["run_dir"] = str(cfg_path.parent)
            return out
    return {"algo": algo, "seed": seed, "reached": False, "missing": True}


def sb3_worker(args) -> None:
    """Train SB3's SAC, evaluating like ``ebeac-train``; one ``metrics.csv`` row per evaluation (written whole each
    time, so the poller never reads a torn row)."""
    import gymnasium as gym
    import numpy as np
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    import drake_env  # noqa: F401  (registers the ids)

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env, eval_env = gym.make(args.env), gym.make(args.env)
    every = 1 if args.sb3_utd >= 1 else round(1 / args.sb3_utd)
    model = SAC(
        "MlpPolicy", env, learning_rate=3e-4, buffer_size=1_000_000, learning_starts=5000, batch_size=256, tau=0.005,
        gamma=0.98, train_freq=every, gradient_steps=max(1, round(args.sb3_utd * every)), ent_coef="auto_0.1",
        policy_kwargs={"net_arch": [256, 256]}, seed=args.seed, device="cpu",
    )  # fmt: skip
    rows: list[dict] = []
    t0 = time.perf_counter()

    class Evaluate(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % args.eval_every:
                return True
            successes, returns = [], []
            for k in range(args.eval_episodes):
                obs, _ = eval_env.reset(seed=args.seed + 10**6 + k)
                done, total, info = False, 0.0, {}
                while not done:
                    action, _ = model.predict(obs, deterministic=True)
                    obs, reward, terminated, truncated, info = eval_env.step(action)
                    total += float(reward)
                    done = terminated or truncated
                successes.append(float(bool(info.get("is_success", False))))
                returns.append(total)
            rows.append({"env_steps": self.num_timesteps, "wall_s": time.perf_counter() - t0,
                         "eval_headline_success": float(np.mean(successes)),
                         "eval_headline_return": float(np.mean(returns))})  # fmt: skip
            tmp = out / "metrics.csv.tmp"
            with open(tmp, "w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=list(rows[0]))
                writer.writeheader()
                writer.writerows(rows)
            tmp.replace(out / "metrics.csv")
            return True

    model.learn(total_timesteps=args.max_steps, callback=Evaluate())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algos", default="sac,ebeac")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--env", default="drake_env/PickAndLift-v0")
    parser.add_argument("--threshold", type=float, default=0.8)
    parser.add_argument("--cap-minutes", type=float, default=30.0)
    parser.add_argument("--max-steps", type=int, default=1_000_000, help="env-step budget if the cap is not hit")
    parser.add_argument("--out", default="runs/time_to_success")
    parser.add_argument("--from-runs", metavar="DIR", help="read existing run directories instead of training")
    parser.add_argument("--eval-every", type=int, default=5000, help="env steps between evaluations")
    parser.add_argument("--eval-episodes", type=int, default=10, help="deterministic episodes per evaluation")
    parser.add_argument("--sb3-utd", type=float, default=0.5, help="sb3-sac: gradient steps per env step")
    parser.add_argument("--sb3-worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--seed", type=int, default=0, help=argparse.SUPPRESS)
    args, extra = parser.parse_known_args()
    if args.sb3_worker:
        sb3_worker(args)
        return
    extra = [x for x in extra if x != "--"]
    results = []
    for algo in args.algos.split(","):
        for seed in (int(s) for s in args.seeds.split(",")):
            r = from_run(algo, seed, args) if args.from_runs else run_one(algo, seed, args, extra)
            print(r, flush=True)
            results.append(r)
    summary = {
        "cpu": cpu_model(),
        "env": args.env,
        "threshold": args.threshold,
        "cap_minutes": args.cap_minutes,
        "extra_flags": extra,
        "runs": results,
    }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
