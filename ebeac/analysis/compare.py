"""Comparing two groups of runs seed against seed: per-run metrics, P(A better than B) and permutation p-values."""

from __future__ import annotations

import math

import numpy as np

from ebeac.analysis.curves import TRAIN_WINDOW, episodes_to_reach, episodes_to_reach_training
from ebeac.analysis.runs import HEADLINE_RETURN, HEADLINE_SUCCESS, PI_Z_RETURN, RANGE2_RETURN, RANGE3_RETURN, Run
from ebeac.analysis.stats import iqm, permutation_p_value, probability_of_improvement, two_sample_bootstrap_ci


def per_run(runs: list[Run], metric: str) -> np.ndarray:
    """One value per run, oriented so that larger is better: ``-episodes`` to Range 2/3 (``-inf``: never
    reached, i.e. later than any run that did), the final success, or the mean success or return over all
    evaluations."""
    if metric in ("range2", "range3", "range2_train", "range3_train"):
        threshold = RANGE2_RETURN if metric.startswith("range2") else RANGE3_RETURN
        if metric.endswith("_train"):
            eps = np.array([episodes_to_reach_training(r.train[1], threshold) for r in runs])
        else:
            eps = np.array([episodes_to_reach(r, threshold) for r in runs])
        return np.where(np.isfinite(eps), -eps, -np.inf)
    keys = {"final_success": HEADLINE_SUCCESS, "mean_success": HEADLINE_SUCCESS, "mean_return": HEADLINE_RETURN,
            "pi_z_mean_success": "eval_pi_z_success", "pi_z_mean_return": PI_Z_RETURN}  # fmt: skip
    values = [r.metrics.get(keys[metric], np.array([math.nan])) for r in runs]
    if metric == "final_success":
        return np.array([v[-1] for v in values], float)
    return np.array([v[np.isfinite(v)].mean() if np.isfinite(v).any() else math.nan for v in values], float)


METRIC_TEXT = {
    "range2": "episodes to Range 2, evaluation (fewer is better)",
    "range3": "episodes to Range 3, evaluation (fewer is better)",
    "range2_train": f"episodes to Range 2, training return ({TRAIN_WINDOW}-episode mean; fewer is better)",
    "range3_train": f"episodes to Range 3, training return ({TRAIN_WINDOW}-episode mean; fewer is better)",
    "final_success": "final success",
    "mean_success": "mean success over all evaluations",
    "mean_return": "mean return over all evaluations",
    "pi_z_mean_success": "π_z's mean success over all evaluations",
    "pi_z_mean_return": "π_z's mean return over all evaluations",
}


def _summary(values: np.ndarray, metric: str) -> str:
    if metric.startswith("range"):
        reached = values[np.isfinite(values)]
        text = f"{iqm(-reached):.0f}" if reached.size else "never"
        return f"{text} ({reached.size}/{values.size} reached)"
    return f"{iqm(values):.2f}"


def compare(a_runs: list[Run], b_runs: list[Run], metric: str) -> dict:
    """A against B on ``metric``: each side's IQM, P(A better than B) with a 95% two-sample bootstrap CI, and the
    one-sided permutation p-value of "A better" (:func:`ebeac.analysis.stats.permutation_p_value`)."""
    a, b = per_run(a_runs, metric), per_run(b_runs, metric)
    lo, hi = two_sample_bootstrap_ci(a, b, probability_of_improvement)
    return {
        "metric": METRIC_TEXT[metric],
        "a_value": _summary(a, metric),
        "b_value": _summary(b, metric),
        "p_a_better_ci95": f"{probability_of_improvement(a, b):.2f} [{lo:.2f}, {hi:.2f}]",
        "p_value_a_better": PValue(permutation_p_value(a, b)),
        "p_value_b_better": PValue(permutation_p_value(b, a)),
    }


class PValue(float):
    """A p-value shown rounded to 3 decimals (its float value, in tables) that keeps the unrounded one in
    :attr:`exact`, on which every decision is taken (36/715 = 0.0503 shows as 0.05 but is not <= 0.05)."""

    exact: float

    def __new__(cls, p: float) -> PValue:
        obj = super().__new__(cls, round(p, 3))
        obj.exact = float(p)
        return obj


def exact_p(p: float) -> float:
    return getattr(p, "exact", p)


def p_text(p: float) -> str:
    """The unrounded p to 6 decimals: every step of 1/184,756 (10 runs against 10) shows, so no p above 0.05 prints
    as 0.05."""
    return f"{exact_p(p):.6f}"
