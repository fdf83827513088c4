"""The comparison's primary reading, fixed in RESULTS.md ("Seeds 3–4 of the comparison") before seeds 3-4 ran:
EBE-AC(0.1)'s π_s against SAC in mean success over all evaluations, and in final success; IQM [95% bootstrap CI],
P(EBE-AC better) [95% CI], one-sided exact permutation p. Seeds 0-2 (results/paper-100k/trials) and seeds 0-4
(with results/paper-100k-5seeds/trials); refuses the 5-seed figures until seeds 3-4 of both have finished.
Writes results/paper-100k-5seeds/primary.txt:
    python results/paper-100k-5seeds/primary.py"""

import csv
import json
import sys
from pathlib import Path

import numpy as np

from ebeac.analysis.stats import (
    bootstrap_ci,
    iqm,
    permutation_p_value,
    probability_of_improvement,
    two_sample_bootstrap_ci,
)
from ebeac.files import write_text_atomically

TOTAL = 100000
FOLDERS = [Path("results/paper-100k/trials"), Path("results/paper-100k-5seeds/trials")]
RUNS = {"EBE-AC(0.1)": "ebeac-eps0.1-distance+alignment+grasp-s{}", "SAC": "sac-s{}"}


def finished_run(name: str) -> tuple[Path, list[dict]] | None:
    """The run's folder and its metrics rows, if it has reached TOTAL env steps in one of FOLDERS."""
    for folder in FOLDERS:
        d = folder / name
        if (d / "metrics.csv").exists():
            rows = list(csv.DictReader(open(d / "metrics.csv")))
            if rows and int(rows[-1]["env_steps"]) >= TOTAL:
                return d, rows
    return None


def per_seed(label: str, seeds: range) -> tuple[np.ndarray, np.ndarray] | None:
    means, finals = [], []
    for seed in seeds:
        run = finished_run(RUNS[label].format(seed))
        if run is None:
            return None
        d, rows = run
        cfg = json.loads((d / "config.json").read_text())
        assert cfg["seed"] == seed and cfg["total_steps"] == TOTAL, d
        success = [float(r["eval_pi_s_success"]) for r in rows]
        means.append(np.mean(success))
        finals.append(success[-1])
    return np.array(means), np.array(finals)


def fmt(x: np.ndarray) -> str:
    lo, hi = bootstrap_ci(x)
    return f"{iqm(x):.2f} [{lo:.2f}, {hi:.2f}] ({', '.join(f'{v:.2f}' for v in x)})"


lines = []
for seeds in (range(3), range(5)):
    e, s = per_seed("EBE-AC(0.1)", seeds), per_seed("SAC", seeds)
    if e is None or s is None:
        lines.append(f"seeds 0-{seeds[-1]}: not all runs have finished")
        continue
    lines.append(f"seeds 0-{seeds[-1]} ({len(seeds)} against {len(seeds)}), pi_s evaluation success:")
    for k, metric in enumerate(("mean success over all evaluations", "final success")):
        lo, hi = two_sample_bootstrap_ci(e[k], s[k], probability_of_improvement)
        lines += [
            f"  {metric}: EBE-AC(0.1) {fmt(e[k])}; SAC {fmt(s[k])}",
            f"    P(EBE-AC better) {probability_of_improvement(e[k], s[k]):.2f} [{lo:.2f}, {hi:.2f}], "
            f"one-sided exact permutation p = {permutation_p_value(e[k], s[k]):.4f}",
        ]
text = "\n".join(lines) + "\n"
print(text, end="")
if any("not all" in line for line in lines):
    sys.exit(1)
write_text_atomically(Path("results/paper-100k-5seeds/primary.txt"), text)
