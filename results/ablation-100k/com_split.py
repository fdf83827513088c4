"""Post-hoc (exploratory) split of every EBE-AC(0.1) 100k-step run by whether z contains the `com` family: π_z's and
π_s's mean success over all evaluations, IQM with 95% bootstrap CI per side, and the one-sided exact permutation
p-value of "with com is better"; then the same among the five-family (leave-one-out) sets only, which all have the
same size of z but one. Only the runs that formed the hypothesis: the ablation's seeds 0 and 1 and the comparison's
three default-set runs (seed 2 of the ablation tests it: com_confirm.py). Reads the committed trials; writes
results/ablation-100k/com_split.txt:
    python results/ablation-100k/com_split.py"""

import csv
import glob
import json
from pathlib import Path

import numpy as np

from ebeac.analysis.stats import bootstrap_ci, iqm, permutation_p_value

ALL = "distance,alignment,grasp,com,reachability,plan"
runs = sorted(glob.glob("results/ablation-100k/trials/*-s[01]")) + sorted(
    glob.glob("results/paper-100k/trials/ebeac-eps0.1-*")
)
lines = []
for title, keep in (("all sets", lambda n: True), ("five-family sets only", lambda n: n == 5)):
    sides: dict[bool, dict[str, list]] = {
        True: {"pi_z": [], "pi_s": [], "names": []},
        False: {"pi_z": [], "pi_s": [], "names": []},
    }
    for d in runs:
        cfg = json.loads(Path(d, "config.json").read_text())
        hset = ALL if cfg["heuristics"] == "all" else cfg["heuristics"]
        if not keep(len(hset.split(","))):
            continue
        rows = list(csv.DictReader(open(Path(d, "metrics.csv"))))
        side = sides["com" in hset.split(",")]
        side["pi_z"].append(np.mean([float(r["eval_pi_z_success"]) for r in rows]))
        side["pi_s"].append(np.mean([float(r["eval_headline_success"]) for r in rows]))
        side["names"].append(Path(d).name)
    lines.append(f"== {title}")
    for policy in ("pi_z", "pi_s"):
        w, wo = np.array(sides[True][policy]), np.array(sides[False][policy])
        (lo1, hi1), (lo0, hi0) = bootstrap_ci(w), bootstrap_ci(wo)
        lines.append(
            f"{policy} mean success: with com {iqm(w):.2f} [{lo1:.2f}, {hi1:.2f}] ({w.size} runs), without com "
            f"{iqm(wo):.2f} [{lo0:.2f}, {hi0:.2f}] ({wo.size} runs); "
            f"p(with com better) = {permutation_p_value(w, wo):.4f}"
        )
        lines.append(f"  with com:    {', '.join(f'{v:.2f}' for v in sorted(w))}")
        lines.append(f"  without com: {', '.join(f'{v:.2f}' for v in sorted(wo))}")
    lines.append("runs with com: " + ", ".join(sides[True]["names"]))
    lines.append("runs without com: " + ", ".join(sides[False]["names"]))
text = "\n".join(lines) + "\n"
Path("results/ablation-100k/com_split.txt").write_text(text)
print(text, end="")
