"""``table.md``/``table.csv``: per group of runs, final success and return and the episodes to Range 2 and 3."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ebeac.analysis.curves import episodes_to_reach, episodes_to_reach_training
from ebeac.analysis.output import markdown, write_csv, write_text_atomically
from ebeac.analysis.runs import HEADLINE_RETURN, HEADLINE_SUCCESS, PI_Z_RETURN, RANGE2_RETURN, RANGE3_RETURN, Run
from ebeac.analysis.stats import bootstrap_ci, iqm


def fmt_ci(values: np.ndarray, digits: int = 2, one: str = " (1 run)") -> str:
    """``IQM [95% CI]``; one value has no interval: ``value`` + ``one`` (empty where a count follows anyway)."""
    values = values[np.isfinite(values)]
    if values.size == 0:
        return "n/a"
    if values.size == 1:
        return f"{values[0]:.{digits}f}{one}"
    lo, hi = bootstrap_ci(values)
    return f"{iqm(values):.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def train_episodes_to(runs: list[Run], threshold: float) -> str:
    """Training episodes to a return threshold on the training curve, ``IQM [CI] (reached/n)``; "-" without
    training returns."""
    if not all(r.train is not None for r in runs):
        return "-"
    eps = np.array([episodes_to_reach_training(r.train[1], threshold) for r in runs])
    reached = int(np.isfinite(eps).sum())
    return f"{fmt_ci(eps, 0, one='') if reached else 'not reached'} ({reached}/{len(runs)})"


def table_rows(groups) -> list[dict]:
    rows = []
    for (label, hset), runs in groups.items():
        final_success = np.array([r.metrics.get(HEADLINE_SUCCESS, [math.nan])[-1] for r in runs], float)
        final_return = np.array([r.metrics.get(HEADLINE_RETURN, [math.nan])[-1] for r in runs], float)
        row = {
            "algorithm": label,
            "heuristics": hset,
            "seeds": len(runs),
            "env_steps": int(min(r.metrics["env_steps"][-1] for r in runs)),
            "final_success_iqm_ci95": fmt_ci(final_success),
            "final_return_iqm_ci95": fmt_ci(final_return, 1),
        }
        for name, threshold in (("range2", RANGE2_RETURN), ("range3", RANGE3_RETURN)):
            eps = np.array([episodes_to_reach(r, threshold) for r in runs])
            reached = int(np.isfinite(eps).sum())
            row[f"episodes_to_{name}_iqm_ci95"] = fmt_ci(eps, 0) if reached else "not reached"
            row[f"{name}_reached"] = f"{reached}/{len(runs)}"
        for name, threshold in (("range2", RANGE2_RETURN), ("range3", RANGE3_RETURN)):
            row[f"train_episodes_to_{name}"] = train_episodes_to(runs, threshold)
        # π_z, EBE-AC's heuristic policy, is evaluated too: its figures sit beside the headline (π_s) ones.
        if all(PI_Z_RETURN in r.metrics for r in runs):
            final_z = np.array([r.metrics[PI_Z_RETURN][-1] for r in runs], float)
            eps = np.array([episodes_to_reach(r, RANGE2_RETURN, PI_Z_RETURN) for r in runs])
            reached = int(np.isfinite(eps).sum())
            row["pi_z_final_return_iqm_ci95"] = fmt_ci(final_z, 1)
            reach_text = fmt_ci(eps, 0, one="") if reached else "not reached"
            row["pi_z_episodes_to_range2"] = f"{reach_text} ({reached}/{len(runs)})"
        else:
            row["pi_z_final_return_iqm_ci95"] = row["pi_z_episodes_to_range2"] = "-"
        rows.append(row)
    return rows


def write_table(rows: list[dict], out: Path) -> str:
    keys = list(rows[0]) if rows else []
    write_csv(out / "table.csv", keys, ([r[k] for k in keys] for r in rows))
    md = "\n".join(markdown(rows)) + "\n" if rows else ""
    write_text_atomically(out / "table.md", md)
    return md
