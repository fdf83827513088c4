"""The confirmatory test of the `com` hypothesis, fixed in RESULTS.md before any seed-2 ablation run had finished
(commit message "pre-register ..."): on the 13 seed-2 ablation runs only, which formed no part of the hypothesis,
π_z's mean success over all evaluations with `com` in z (7 sets: all, the five leave-one-out sets that keep it, com
alone) against without it (6 sets: without com and the five other single families); one-sided exact permutation
p-value of "with com is better", decided at 0.05 (the smallest possible is 1 / C(13, 6) = 1/1716). Refuses to
decide until all 13 runs have finished. Writes results/ablation-100k/com_confirm.txt:
    python results/ablation-100k/com_confirm.py"""

import csv
import json
import sys
from pathlib import Path

import numpy as np

from ebeac.analysis.stats import bootstrap_ci, iqm, permutation_p_value

FAMILIES = ["distance", "alignment", "grasp", "com", "reachability", "plan"]
SETS = [",".join(FAMILIES)] + [",".join(f for f in FAMILIES if f != g) for g in FAMILIES] + FAMILIES
SEED, TOTAL = 2, 100000
trials = Path("results/ablation-100k/trials")

sides: dict[bool, list[tuple[str, float]]] = {True: [], False: []}
missing = []
for hset in SETS:
    name = "all" if hset == ",".join(FAMILIES) else hset.replace(",", "+")
    d = trials / f"ebeac-eps0.1-{name}-s{SEED}"
    rows = list(csv.DictReader(open(d / "metrics.csv"))) if (d / "metrics.csv").exists() else []
    if not rows or int(rows[-1]["env_steps"]) < TOTAL:
        missing.append(d.name)
        continue
    cfg = json.loads((d / "config.json").read_text())
    assert cfg["seed"] == SEED and cfg["total_steps"] == TOTAL and cfg["epsilon"] == 0.1, d
    pi_z = float(np.mean([float(r["eval_pi_z_success"]) for r in rows]))
    sides["com" in hset.split(",")].append((d.name, pi_z))
if missing:
    sys.exit(f"not all 13 seed-{SEED} runs have finished; missing or unfinished: {', '.join(missing)}")
w = np.array([v for _, v in sides[True]])
wo = np.array([v for _, v in sides[False]])
p = permutation_p_value(w, wo)
(lo1, hi1), (lo0, hi0) = bootstrap_ci(w), bootstrap_ci(wo)
lines = [
    f"seed {SEED} only, pi_z mean success over all evaluations:",
    f"  with com    {iqm(w):.2f} [{lo1:.2f}, {hi1:.2f}] IQM ({w.size} runs): "
    + ", ".join(f"{n.removeprefix('ebeac-eps0.1-')} {v:.2f}" for n, v in sides[True]),
    f"  without com {iqm(wo):.2f} [{lo0:.2f}, {hi0:.2f}] IQM ({wo.size} runs): "
    + ", ".join(f"{n.removeprefix('ebeac-eps0.1-')} {v:.2f}" for n, v in sides[False]),
    f"  one-sided exact permutation p(with com better) = {p:.4f}",
    "  decision at 0.05: " + ("supported" if p < 0.05 else "not supported"),
]
text = "\n".join(lines) + "\n"
Path("results/ablation-100k/com_confirm.txt").write_text(text)
print(text, end="")
