"""Run directories made up for the report tests: ``config.json`` and ``metrics.csv`` as ``ebeac-train`` writes them."""

from __future__ import annotations

import csv
import json


def write_run(root, name, algo, successes, heuristics="distance", env="drake_env/PickAndLift-v0", seed=0, every=1000,
              total_steps=None, epsilon=0.1, return_per_success=0.0):  # fmt: skip
    """A run with one evaluation every ``every`` env steps at the given success rates (headline and π_s); its
    ``total_steps`` defaults to its last evaluation's step (a finished run). Returns its directory."""
    d = root / name
    d.mkdir(parents=True)
    total = every * len(successes) if total_steps is None else total_steps
    cfg = {
        "algo": algo,
        "epsilon": epsilon,
        "heuristics": heuristics,
        "env_id": env,
        "seed": seed,
        "total_steps": total,
    }
    (d / "config.json").write_text(json.dumps(cfg))
    with open(d / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["env_steps", "episodes", "eval_headline_return", "eval_headline_success", "eval_pi_s_success"])
        for i, s in enumerate(successes):
            w.writerow([every * (i + 1), 10 * (i + 1), return_per_success * s, s, s])
    return d
