"""Learnability check: did any run of a task reach a success threshold within a step budget?

``python -m ebeac.analysis.learnability RUN_DIR... [--threshold 0.5] [--budget 200000]`` prints, per run, its task,
algorithm, seed, best π_s evaluation success at or before the budget and the first evaluation step that reached the
threshold, then one verdict line per task: *learnable* if at least one run reached the threshold within the budget.
This is the analysis named by ``docs/plans/learnability-v1.md``; nothing here imports torch.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass

import numpy as np

from ebeac.analysis.runs import find_runs, load_run

SUCCESS = "eval_pi_s_success"


@dataclass(frozen=True)
class Check:
    env_id: str
    algo: str
    seed: int
    last_step: int
    best_success: float
    first_step_at_threshold: int | None

    def reached(self) -> bool:
        return self.first_step_at_threshold is not None


def check_run(metrics: dict[str, np.ndarray], config: dict, threshold: float, budget: int) -> Check:
    """The check of one run: only evaluations at ``env_steps <= budget`` count."""
    missing = [k for k in ("env_steps", SUCCESS) if k not in metrics]
    if missing:
        raise ValueError(f"{config.get('run_dir', 'a run')}: metrics.csv has no column {missing[0]}")
    steps = np.asarray(metrics["env_steps"], dtype=float)
    success = np.asarray(metrics[SUCCESS], dtype=float)
    keep = (steps <= budget) & np.isfinite(success)
    steps, success = steps[keep], success[keep]
    hit = np.flatnonzero(success >= threshold)
    return Check(
        env_id=config["env_id"],
        algo=config["algo"],
        seed=int(config["seed"]),
        last_step=int(steps.max()) if steps.size else 0,
        best_success=float(success.max()) if success.size else math.nan,
        first_step_at_threshold=int(steps[hit[0]]) if hit.size else None,
    )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m ebeac.analysis.learnability", description=__doc__.split("\n")[0])
    p.add_argument("runs", nargs="+", help="run directories, or folders holding them")
    p.add_argument("--threshold", type=float, default=0.5, help="success rate to reach (default 0.5)")
    p.add_argument("--budget", type=int, default=200_000, help="env steps within which to reach it (default 200000)")
    a = p.parse_args(argv)
    try:
        dirs = find_runs(a.runs)
    except FileNotFoundError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    checks = []
    try:
        for d in dirs:
            r = load_run(d)
            checks.append(check_run(r.metrics, {**r.config, "run_dir": str(d)}, a.threshold, a.budget))
    except (KeyError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print("| task | algorithm | seed | evaluated to | best π_s success | first step ≥ threshold |")
    print("|---|---|---|---|---|---|")
    for c in sorted(checks, key=lambda c: (c.env_id, c.algo, c.seed)):
        first = c.first_step_at_threshold if c.reached() else "not reached"
        print(f"| {c.env_id} | {c.algo} | {c.seed} | {c.last_step} | {c.best_success:.2f} | {first} |")
    print()
    for env in sorted({c.env_id for c in checks}):
        mine = [c for c in checks if c.env_id == env]
        ok = [c for c in mine if c.reached()]
        complete = all(c.last_step >= a.budget for c in mine)
        verdict = "learnable" if ok else ("NOT reached" if complete else "not reached yet (runs incomplete)")
        print(f"{env}: {verdict}: {len(ok)}/{len(mine)} runs reached {a.threshold:g} within {a.budget} steps")
    return 0


if __name__ == "__main__":
    sys.exit(main())
