"""``ebeac-plot`` and ``ebeac-report``: figures and tables across seeds from run directories.

Both take run directories, sweep directories or any folder holding them (searched recursively for
``config.json`` + ``metrics.csv``); runs whose metrics stop short of their ``total_steps`` (in progress,
or killed) are skipped unless ``--include-unfinished``. Runs are grouped by algorithm label (``SAC``, ``DIAYN``,
``EBE-AC(ε)``, ``EBE-AC(ε)+DIAYN``) and heuristic set; each group aggregates its seeds by the
interquartile mean with 95% percentile-bootstrap bands (:mod:`ebeac.stats`).

* ``ebeac-plot RUNS... --out DIR`` writes ``fig2.png`` (Figure 2 style: evaluation return and success
  rate of the headline policy against training episodes), ``fig3.png`` (Figure 3 style: w_s, w_z and
  w_z − w_s against episodes) and ``curves.csv``.
* ``ebeac-report RUNS... --out DIR`` writes ``table.md`` and ``table.csv``: per group, the final success
  (IQM, 95% CI), the final return, and the episodes to reach Range 2 (evaluation return > 0: the cube is
  grasped) and Range 3 (return > 100: the cube reaches the target), the paper's reward ranges. When the runs
  hold the paper's algorithms it also writes ``claims.md``/``claims.csv``: the paper's three claims tested
  pairwise (:func:`claim_rows`); and when an EBE-AC label has runs with several heuristic sets, ``ablation.md``
  with ``ablation.csv`` and ``ablation_families.csv`` (:func:`ablation_rows`), which ``ebeac-plot`` draws as
  ``ablation.png``.

Curves are linearly interpolated onto a common episode grid that every run of the group covers. Both commands
print ``wrote PATH`` on stdout for each file they write (``ebeac-report`` after its tables).
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import logging
import math
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from ebeac import runio
from ebeac.stats import bootstrap_ci, iqm, permutation_p_value, probability_of_improvement, two_sample_bootstrap_ci

log = logging.getLogger(__name__)

_written: list[Path] | None = None
"""The files written so far by the running ``ebeac-report`` / ``ebeac-plot`` (:func:`_main` prints them); None
outside one."""


def replace_atomically(path: Path, write) -> None:
    """:func:`ebeac.runio.replace_atomically`, noting ``path`` among the files this command wrote."""
    runio.replace_atomically(path, write)
    if _written is not None:
        _written.append(Path(path))


def write_text_atomically(path: Path, text: str) -> None:
    """:func:`ebeac.runio.write_text_atomically`, noted likewise."""
    replace_atomically(path, lambda tmp: tmp.write_text(text, encoding="utf-8", newline=""))


RANGE2_RETURN = 0.0
RANGE3_RETURN = 100.0
HEADLINE_RETURN = "eval_headline_return"
HEADLINE_SUCCESS = "eval_headline_success"
PI_Z_RETURN = "eval_pi_z_return"


def find_runs(paths) -> list[Path]:
    """Run directories (``metrics.csv`` + ``config.json``) given or found below ``paths``; folders whose name starts
    with a dot below a given path (a sweep's ``.discarded/``) are skipped."""
    found: set[Path] = set()
    for p in map(Path, paths):
        if not p.exists():
            raise FileNotFoundError(f"{p}: no such file or directory")
        if (p / "metrics.csv").is_file():
            candidates = [p]
        else:
            candidates = [
                m.parent for m in p.rglob("metrics.csv") if not any(s.startswith(".") for s in m.relative_to(p).parts)
            ]
        found.update(c for c in candidates if (c / "config.json").is_file())
    return sorted(found)


def load_run(run_dir: Path) -> dict:
    config = json.loads((run_dir / "config.json").read_text())
    with open(run_dir / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    columns: dict[str, np.ndarray] = {}
    for key in rows[0] if rows else []:
        values = []
        for r in rows:
            try:
                values.append(float(r[key]))
            except (TypeError, ValueError):
                values.append(math.nan)
        columns[key] = np.asarray(values)
    return {"dir": run_dir, "config": config, "metrics": columns, "train": training_returns(run_dir)}


TRAIN_WINDOW = 20
"""Episodes in the moving average of training returns that decides Range 2/3 on the training curve (Choice: the
paper plots smoothed training episode rewards without saying how; 20 episodes = 2,000 Pick-and-Lift steps)."""
EPISODES_FILE = "episodes.csv"


def training_returns(run_dir: Path) -> tuple[np.ndarray, np.ndarray] | None:
    """``(env_steps, return)`` of every training episode in order: from ``episodes.csv`` (written by
    ``--save-trials``) or else the run's TensorBoard events (``charts/episodic_return``); None if neither."""
    path = run_dir / EPISODES_FILE
    if path.is_file():
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        return data[:, 0], data[:, 1]
    if not any(run_dir.glob("events.out.tfevents*")):
        return None
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(run_dir), size_guidance={"scalars": 0})
    events.Reload()
    if "charts/episodic_return" not in events.Tags().get("scalars", []):
        return None
    scalars = sorted(events.Scalars("charts/episodic_return"), key=lambda e: e.step)
    return np.array([e.step for e in scalars], float), np.array([e.value for e in scalars], float)


def episodes_to_reach_training(returns: np.ndarray, threshold: float, window: int = TRAIN_WINDOW) -> float:
    """The first episode count k >= ``window`` at which the mean return of episodes k − window + 1 .. k exceeds
    ``threshold`` (nan: never)."""
    if returns.size < window:
        return math.nan
    means = np.convolve(returns, np.ones(window) / window, mode="valid")  # means[i]: episodes i+1 .. i+window
    hits = np.flatnonzero(means > threshold)
    return float(hits[0] + window) if hits.size else math.nan


def algo_label(config: dict) -> str:
    """``SAC``, ``DIAYN``, ``EBE-AC(ε)``, ``EBE-AC(ε)+DIAYN``; DIAYN labels carry λ when it is not the default
    (``DIAYN[λ=0.1]``), so that runs with different skill-bonus weights are never pooled."""
    from ebeac.config import TrainConfig

    algo, eps = config["algo"], config.get("epsilon") or 0.0
    label = {"sac": "SAC", "diayn": "DIAYN", "ebeac": f"EBE-AC({eps:g})", "ebeac-diayn": f"EBE-AC({eps:g})+DIAYN"}[algo]
    lam = config.get("diayn_lambda", TrainConfig.diayn_lambda)
    if algo in ("diayn", "ebeac-diayn") and lam != TrainConfig.diayn_lambda:
        label += f"[λ={lam:g}]"
    return label


def group_runs(runs: list[dict]) -> dict[tuple[str, str], list[dict]]:
    """Runs pooled as seeds of one (algorithm label, heuristic set).

    ``ValueError`` when a group holds the same seed twice (one run given twice, e.g. a sweep and its ``--save-trials``
    copy, would count as two seeds) or runs of different environments; a warning when its runs have different
    budgets (``total_steps``)."""
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for run in runs:
        cfg = run["config"]
        hset = cfg.get("heuristics", "") if cfg["algo"] in ("ebeac", "ebeac-diayn") else "-"
        if run["metrics"].get("episodes") is not None and len(run["metrics"]["episodes"]):
            groups[(algo_label(cfg), hset)].append(run)
    for (label, hset), members in groups.items():
        name = label if hset == "-" else f"{label} with {hset}"
        seeds = [r["config"].get("seed") for r in members]
        twice = sorted({s for s in seeds if s is not None and seeds.count(s) > 1})
        if twice:
            dirs = [str(r["dir"]) for r in members if r["config"].get("seed") == twice[0]]
            raise ValueError(f"{name}: seed {twice[0]} given twice ({', '.join(dirs)}); give each run once")
        envs = sorted({str(r["config"].get("env_id")) for r in members})
        if len(envs) > 1:
            raise ValueError(f"{name}: runs of different environments ({', '.join(envs)}) cannot be pooled")
        budgets = sorted({int(r["config"].get("total_steps", 0)) for r in members})
        if len(budgets) > 1:
            log.warning("%s: pooling runs with different total_steps %s", name, budgets)
    return dict(sorted(groups.items()))


def curves(runs: list[dict], key: str, n_points: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """``(grid (P,), values (n_runs, P))``: ``key`` against episodes, on a grid every run covers."""
    usable = [r for r in runs if key in r["metrics"] and np.isfinite(r["metrics"][key]).any()]
    if not usable:
        return np.zeros(0), np.zeros((0, 0))
    # Only where every run has evaluations: from the latest first evaluation to the earliest last one.
    low = max(float(np.nanmin(r["metrics"]["episodes"])) for r in usable)
    top = min(float(np.nanmax(r["metrics"]["episodes"])) for r in usable)
    grid = np.linspace(low, max(low, top), n_points)
    values = []
    for r in usable:
        x, y = r["metrics"]["episodes"], r["metrics"][key]
        ok = np.isfinite(y)
        values.append(np.interp(grid, x[ok], y[ok]))
    return grid, np.stack(values)


def training_curves(runs: list[dict], n_points: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """``(grid, values (n_runs, P))``: the :data:`TRAIN_WINDOW`-episode mean training return against episodes,
    over the episodes every run with training returns covers."""
    series = [r["train"][1] for r in runs if r["train"] is not None and r["train"][1].size >= TRAIN_WINDOW]
    if not series:
        return np.zeros(0), np.zeros((0, 0))
    top = min(s.size for s in series)
    grid = np.unique(np.linspace(TRAIN_WINDOW, top, n_points).round().astype(int))
    kernel = np.ones(TRAIN_WINDOW) / TRAIN_WINDOW
    values = np.stack([np.convolve(s[:top], kernel, mode="valid")[grid - TRAIN_WINDOW] for s in series])
    return grid.astype(float), values


def episodes_to_reach(run: dict, threshold: float, key: str = HEADLINE_RETURN) -> float:
    """Training episodes at the first evaluation whose return ``key`` (default: the headline policy's) exceeds
    ``threshold`` (nan: never)."""
    m = run["metrics"]
    ret = m.get(key)
    if ret is None:
        return math.nan
    hits = np.flatnonzero(ret > threshold)
    return float(m["episodes"][hits[0]]) if hits.size else math.nan


def _fmt_ci(values: np.ndarray, digits: int = 2, one: str = " (1 run)") -> str:
    """``IQM [95% CI]``; one value has no interval: ``value`` + ``one`` (empty where a count follows anyway)."""
    values = values[np.isfinite(values)]
    if values.size == 0:
        return "n/a"
    if values.size == 1:
        return f"{values[0]:.{digits}f}{one}"
    lo, hi = bootstrap_ci(values)
    return f"{iqm(values):.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _train_episodes_to(runs: list[dict], threshold: float) -> str:
    """Training episodes to a return threshold on the training curve, ``IQM [CI] (reached/n)``; "-" without
    training returns."""
    if not all(r["train"] is not None for r in runs):
        return "-"
    eps = np.array([episodes_to_reach_training(r["train"][1], threshold) for r in runs])
    reached = int(np.isfinite(eps).sum())
    return f"{_fmt_ci(eps, 0, one='') if reached else 'not reached'} ({reached}/{len(runs)})"


def table_rows(groups) -> list[dict]:
    rows = []
    for (label, hset), runs in groups.items():
        final_success = np.array([r["metrics"].get(HEADLINE_SUCCESS, [math.nan])[-1] for r in runs], float)
        final_return = np.array([r["metrics"].get(HEADLINE_RETURN, [math.nan])[-1] for r in runs], float)
        row = {
            "algorithm": label,
            "heuristics": hset,
            "seeds": len(runs),
            "env_steps": int(min(r["metrics"]["env_steps"][-1] for r in runs)),
            "final_success_iqm_ci95": _fmt_ci(final_success),
            "final_return_iqm_ci95": _fmt_ci(final_return, 1),
        }
        for name, threshold in (("range2", RANGE2_RETURN), ("range3", RANGE3_RETURN)):
            eps = np.array([episodes_to_reach(r, threshold) for r in runs])
            reached = int(np.isfinite(eps).sum())
            row[f"episodes_to_{name}_iqm_ci95"] = _fmt_ci(eps, 0) if reached else "not reached"
            row[f"{name}_reached"] = f"{reached}/{len(runs)}"
        for name, threshold in (("range2", RANGE2_RETURN), ("range3", RANGE3_RETURN)):
            row[f"train_episodes_to_{name}"] = _train_episodes_to(runs, threshold)
        # π_z, EBE-AC's heuristic policy, is evaluated too: its figures sit beside the headline (π_s) ones.
        if all(PI_Z_RETURN in r["metrics"] for r in runs):
            final_z = np.array([r["metrics"][PI_Z_RETURN][-1] for r in runs], float)
            eps = np.array([episodes_to_reach(r, RANGE2_RETURN, PI_Z_RETURN) for r in runs])
            reached = int(np.isfinite(eps).sum())
            row["pi_z_final_return_iqm_ci95"] = _fmt_ci(final_z, 1)
            reach_text = _fmt_ci(eps, 0, one="") if reached else "not reached"
            row["pi_z_episodes_to_range2"] = f"{reach_text} ({reached}/{len(runs)})"
        else:
            row["pi_z_final_return_iqm_ci95"] = row["pi_z_episodes_to_range2"] = "-"
        rows.append(row)
    return rows


DEFAULT_HEURISTICS = "distance,alignment,grasp"
PAPER_ALGOS = ("SAC", "DIAYN", "EBE-AC(0.1)", "EBE-AC(0.2)+DIAYN")
SIGNIFICANCE = 0.05


def _per_run(runs: list[dict], metric: str) -> np.ndarray:
    """One value per run, oriented so that larger is better: ``-episodes`` to Range 2/3 (``-inf``: never
    reached, i.e. later than any run that did), the final success, or the mean success or return over all
    evaluations."""
    if metric in ("range2", "range3", "range2_train", "range3_train"):
        threshold = RANGE2_RETURN if metric.startswith("range2") else RANGE3_RETURN
        if metric.endswith("_train"):
            eps = np.array([episodes_to_reach_training(r["train"][1], threshold) for r in runs])
        else:
            eps = np.array([episodes_to_reach(r, threshold) for r in runs])
        return np.where(np.isfinite(eps), -eps, -np.inf)
    keys = {"final_success": HEADLINE_SUCCESS, "mean_success": HEADLINE_SUCCESS, "mean_return": HEADLINE_RETURN,
            "pi_z_mean_success": "eval_pi_z_success", "pi_z_mean_return": PI_Z_RETURN}  # fmt: skip
    values = [r["metrics"].get(keys[metric], np.array([math.nan])) for r in runs]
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


def compare(a_runs: list[dict], b_runs: list[dict], metric: str) -> dict:
    """A against B on ``metric``: each side's IQM, P(A better than B) with a 95% two-sample bootstrap CI, and the
    one-sided permutation p-value of "A better" (:func:`ebeac.stats.permutation_p_value`)."""
    a, b = _per_run(a_runs, metric), _per_run(b_runs, metric)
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


def _exact(p: float) -> float:
    return getattr(p, "exact", p)


def _verdict(rows: list[dict], contradicted: bool = False) -> str:
    if contradicted or any(_exact(r["p_value_b_better"]) <= SIGNIFICANCE for r in rows):
        return "contradicted"
    if rows and all(_exact(r["p_value_a_better"]) <= SIGNIFICANCE for r in rows):
        return "supported"
    return "not established"


def paper_labels(diayn_lambda: float | None = None) -> tuple[str, ...]:
    """:data:`PAPER_ALGOS`, with the two DIAYN algorithms' labels at skill-bonus weight ``diayn_lambda`` (their
    :func:`algo_label`, e.g. ``DIAYN[λ=0.1]``); None or the default weight gives the default labels."""
    if diayn_lambda is None:
        return PAPER_ALGOS
    return tuple(
        algo_label({"algo": algo, "epsilon": eps, "diayn_lambda": diayn_lambda})
        for algo, eps in (("sac", None), ("diayn", None), ("ebeac", 0.1), ("ebeac-diayn", 0.2))
    )


def claim_rows(groups, diayn_lambda: float | None = None) -> tuple[list[dict], list[dict]]:
    """The paper's claims, tested on the headline policy of the groups labelled as in :data:`PAPER_ALGOS` (with
    the default heuristic set for EBE-AC; the DIAYN algorithms at skill-bonus weight ``diayn_lambda``, by default
    the default weight: :func:`paper_labels`). Returns (comparison rows, one verdict row per claim).

    Rule (fixed before the runs): a comparison "A better than B" counts when its one-sided permutation p-value
    is ≤ 0.05 (with 3 seeds against 3 that needs every A run better than every B run). A claim is *supported*
    when all its comparisons count, *contradicted* when one counts the other way (or, for claim 2, when a SAC
    run reaches Range 3), and *not established* otherwise. Ranges in claims 1 and 2 are read, like the paper's
    Figure 2, on the training episode returns (:data:`TRAIN_WINDOW`-episode mean; per-episode resolution) when
    every run has them, else on the evaluations.
    """
    labels = paper_labels(diayn_lambda)
    by_label = {}
    for (label, hset), runs in groups.items():
        if hset in ("-", DEFAULT_HEURISTICS) and label in labels:
            by_label[label] = runs
    sac, diayn, ebeac, combo = labels
    others: list[str] = []
    rows, verdicts = [], []

    def add(claim: str, a: str, b: str, metric: str) -> dict | None:
        if a not in by_label or b not in by_label:
            return None
        row = {"claim": claim, "a": a, "b": b, **compare(by_label[a], by_label[b], metric)}
        rows.append(row)
        return row

    train = all(r["train"] is not None for runs in by_label.values() for r in runs)
    m2, m3 = ("range2_train", "range3_train") if train else ("range2", "range3")
    text1 = "1. EBE-AC reaches Range 2 faster than SAC and DIAYN"
    c1 = [add(text1, a, b, m2) for a in (ebeac, combo) for b in (sac, diayn)]
    c1 = [r for r in c1 if r is not None]
    if c1:
        verdicts.append({"claim": text1, "verdict": _verdict(c1), "comparisons": len(c1)})
    text2 = "2. SAC stalls in Range 2 (reaches it, never Range 3)"
    if sac in by_label:
        c2 = [r for r in (add(text2, ebeac, sac, m3), add(text2, ebeac, sac, "final_success")) if r]
        sac_r2, sac_r3 = _per_run(by_label[sac], m2), _per_run(by_label[sac], m3)
        verdict = _verdict(c2, contradicted=bool(np.isfinite(sac_r3).any()))
        if verdict == "supported" and not np.isfinite(sac_r2).all():
            verdict = "not established"
        verdicts.append({
            "claim": text2,
            "verdict": verdict,
            "comparisons": len(c2),
            "detail": f"SAC reached Range 2 in {int(np.isfinite(sac_r2).sum())}/{sac_r2.size} seeds, "
            f"Range 3 in {int(np.isfinite(sac_r3).sum())}/{sac_r3.size} ({'training' if train else 'evaluation'})",
        })  # fmt: skip
    text3 = "3. EBE-AC(0.2)+DIAYN does best"
    if combo in by_label:
        others = [label for label in labels if label != combo and label in by_label]
        c3 = [add(text3, combo, b, metric) for b in others for metric in ("final_success", "mean_success")]
        c3 = [r for r in c3 if r is not None]
        if c3:
            verdicts.append({"claim": text3, "verdict": _verdict(c3), "comparisons": len(c3)})
    return rows, verdicts


def write_claims(groups, out: Path, diayn_lambda: float | None = None) -> str:
    rows, verdicts = claim_rows(groups, diayn_lambda)
    present = {label for (label, hset) in groups if hset in ("-", DEFAULT_HEURISTICS)}
    if not rows or not set(paper_labels(diayn_lambda)) <= present:
        _remove_stale(out, ("claims.md", "claims.csv"))
        return ""
    _write_rows(rows, out, "claims")
    lines = _markdown(rows)
    lines += ["", "| claim | verdict | comparisons | detail |", "|---|---|---|---|"]
    lines += [f"| {v['claim']} | **{v['verdict']}** | {v['comparisons']} | {v.get('detail', '')} |" for v in verdicts]
    md = "\n".join(lines) + "\n"
    write_text_atomically(out / "claims.md", md)
    return md


ABLATION_METRIC = "mean_success"
"""The ablation's comparison metric: the headline policy's success averaged over all evaluations (a learning-speed
measure, less noisy than the final evaluation alone)."""


def _families(hset: str, valid: list[str]) -> frozenset[str]:
    names = [n.strip() for n in hset.split(",") if n.strip()]
    return frozenset(valid if names == ["all"] else names)


def _ablation_kind(families: frozenset[str], valid: list[str]) -> str:
    if families == frozenset(valid):
        return "all"
    if len(families) == 1:
        return f"only {next(iter(families))}"
    if len(families) == len(valid) - 1:
        return f"without {next(iter(frozenset(valid) - families))}"
    return "default" if families == frozenset(DEFAULT_HEURISTICS.split(",")) else "subset"


def _vs(a_runs: list[dict], b_runs: list[dict]) -> str:
    a, b = _per_run(a_runs, ABLATION_METRIC), _per_run(b_runs, ABLATION_METRIC)
    if not (np.isfinite(a).any() and np.isfinite(b).any()):
        return "n/a"
    c = compare([r for r, v in zip(a_runs, a) if np.isfinite(v)], [r for r, v in zip(b_runs, b) if np.isfinite(v)],
                ABLATION_METRIC)  # fmt: skip
    return f"{c['p_a_better_ci95']} (p {c['p_value_a_better']:.2f} better, {c['p_value_b_better']:.2f} worse)"


def _budget(runs: list[dict]) -> int:
    return int(min(np.nanmax(r["metrics"]["env_steps"]) for r in runs))


def ablation_sets(groups) -> dict[str, list[tuple[str, str, list[dict]]]]:
    """Per EBE-AC label with runs of two or more heuristic sets: ``(set, kind, runs)`` in the order all, the
    default set, other subsets, leave-one-out, single families. Runs of the same families spelt differently
    (``all`` or the six names, in any order) are one set, named canonically (``all``, else the families in
    registry order)."""
    import heuristics

    valid = heuristics.available()
    order = {"all": 0, "default": 1, "subset": 2, "without": 3, "only": 4}
    out = {}
    for label in sorted({lab for lab, _ in groups if lab.startswith("EBE-AC")}):
        merged: dict[frozenset, list[dict]] = defaultdict(list)
        for (lab, hset), runs in groups.items():
            if lab == label:
                merged[_families(hset, valid)] += runs
        if len(merged) < 2:
            continue
        sets = []
        for families, runs in merged.items():
            kind = _ablation_kind(families, valid)
            name = "all" if kind == "all" else ",".join(f for f in valid if f in families)
            sets.append((name, kind, runs))
        out[label] = sorted(sets, key=lambda t: (order[t[1].split()[0]], t[0]))
    return out


def ablation_rows(groups) -> tuple[list[dict], list[dict]]:
    """The heuristic ablation of every EBE-AC label that has runs with two or more heuristic sets
    (:func:`ablation_sets`).

    Returns (one row per heuristic set, one row per family). A set's row: its kind (``all``, ``default``
    (distance,alignment,grasp), ``without f``, ``only f``, ``subset``), budget, final and mean success and mean
    return (IQM, 95% CI), training episodes to Range 2, π_z's mean success and return (the heuristic policy: the
    one that reads z), and the set compared seed against seed on mean success with
    ``all`` and with SAC (when those runs are there): P(this set better) with a 95% bootstrap CI and the one-sided
    permutation p-values. A family's row: how much mean success (IQM) the family brings, two ways: ``all`` minus
    ``without f`` (what removing it loses) and ``only f`` minus SAC (what it gives alone); blank where a run set is
    missing.
    """
    import heuristics

    sac = groups.get(("SAC", "-"))
    set_rows, family_rows = [], []
    for label, sets in ablation_sets(groups).items():
        by_kind = {kind: runs for _, kind, runs in sets}
        full = by_kind.get("all")
        for name, kind, runs in sets:
            set_rows.append({
                "algorithm": label,
                "heuristics": name,
                "kind": kind,
                "seeds": len(runs),
                "env_steps": _budget(runs),
                "final_success_iqm_ci95": _fmt_ci(_per_run(runs, "final_success")),
                "mean_success_iqm_ci95": _fmt_ci(_per_run(runs, "mean_success")),
                "mean_return_iqm_ci95": _fmt_ci(_per_run(runs, "mean_return"), 1),
                "train_episodes_to_range2": _train_episodes_to(runs, RANGE2_RETURN),
                "pi_z_mean_success_iqm_ci95": _fmt_ci(_per_run(runs, "pi_z_mean_success")),
                "pi_z_mean_return_iqm_ci95": _fmt_ci(_per_run(runs, "pi_z_mean_return"), 1),
                "vs_all_p_better_ci95": _vs(runs, full) if full is not None and kind != "all" else "-",
                "vs_sac_p_better_ci95": _vs(runs, sac) if sac is not None else "-",
            })  # fmt: skip

        def centre(runs):
            values = _per_run(runs, ABLATION_METRIC) if runs is not None else np.zeros(0)
            values = values[np.isfinite(values)]
            return float(iqm(values)) if values.size else math.nan

        for f in heuristics.available():
            without, only = by_kind.get(f"without {f}"), by_kind.get(f"only {f}")
            loss, alone = centre(full) - centre(without), centre(only) - centre(sac)
            if np.isfinite(loss) or np.isfinite(alone):
                family_rows.append({
                    "algorithm": label,
                    "family": f,
                    "all_minus_without": "" if math.isnan(loss) else f"{loss:+.2f}",
                    "only_minus_sac": "" if math.isnan(alone) else f"{alone:+.2f}",
                    "seeds": f"{len(full or [])}/{len(without or [])}/{len(only or [])}/{len(sac or [])}",
                })  # fmt: skip
    return set_rows, family_rows


def _markdown(rows: list[dict]) -> list[str]:
    keys = list(rows[0])
    return ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)] + [
        "| " + " | ".join(str(r[k]) for k in keys) + " |" for r in rows
    ]


def write_ablation(groups, out: Path) -> str:
    """``ablation.md``, ``ablation.csv`` (per set) and ``ablation_families.csv`` (per family); "" if no ablation."""
    set_rows, family_rows = ablation_rows(groups)
    if not set_rows:
        _remove_stale(out, ("ablation.md", "ablation.csv", "ablation_families.csv"))
        return ""
    _write_rows(set_rows, out, "ablation")
    lines = [
        f"Comparison metric: {METRIC_TEXT[ABLATION_METRIC]} of the headline policy (π_s); P(better) is the "
        "probability that a run of this set beats a run of the other, with a 95% bootstrap CI; p: one-sided "
        "exact permutation p-values (with n seeds against m the smallest possible is 1 / C(n+m, n)).",
        "",
    ]
    every = [r for sets in ablation_sets(groups).values() for *_, runs in sets for r in runs]
    budgets = sorted({_budget([r]) for r in every + groups.get(("SAC", "-"), [])})
    if len(budgets) > 1:
        lines += [f"**The runs' budgets differ** (env steps {', '.join(map(str, budgets))}): mean and final success "
                  "of runs of different lengths are not comparable.", ""]  # fmt: skip
    lines += _markdown(set_rows)
    if family_rows:
        _write_rows(family_rows, out, "ablation_families")
        lines += ["", "Per family, difference of IQM mean success (seeds: all / without / only / SAC):", ""]
        lines += _markdown(family_rows)
    else:
        _remove_stale(out, ("ablation_families.csv",))
    md = "\n".join(lines) + "\n"
    write_text_atomically(out / "ablation.md", md)
    return md


def _write_csv(path: Path, header: list[str], rows) -> None:
    buf = io.StringIO(newline="")
    writer = csv.writer(buf)
    writer.writerow(header)
    writer.writerows(rows)
    write_text_atomically(path, buf.getvalue())


def _remove_stale(out: Path, names: tuple[str, ...]) -> None:
    """Delete outputs of an earlier report into ``out`` that this one has nothing to write for (they would be read
    as this report's)."""
    for name in names:
        (out / name).unlink(missing_ok=True)


def _write_rows(rows: list[dict], out: Path, name: str) -> None:
    keys = list(rows[0])
    _write_csv(out / f"{name}.csv", keys, ([r[k] for k in keys] for r in rows))


def write_table(rows: list[dict], out: Path) -> str:
    keys = list(rows[0]) if rows else []
    _write_csv(out / "table.csv", keys, ([r[k] for k in keys] for r in rows))
    md = "\n".join(_markdown(rows)) + "\n" if rows else ""
    write_text_atomically(out / "table.md", md)
    return md


def _band(ax, grid, values, label, linestyle="-"):
    centre = iqm(values, axis=0)
    line = ax.plot(grid, centre, linestyle=linestyle, label=f"{label} (n={len(values)})")[0]
    if len(values) > 1:
        lo, hi = bootstrap_ci(values)
        ax.fill_between(grid, lo, hi, color=line.get_color(), alpha=0.2, linewidth=0)


def _legend(ax, **kwargs) -> None:
    """A legend if ``ax`` has labelled artists (else matplotlib warns "No artists with labels found")."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, **kwargs)


def plot(groups, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    rows_csv = []
    with_train = any(r["train"] is not None for runs in groups.values() for r in runs)
    fig, axes = plt.subplots(1, 3 if with_train else 2, figsize=(18 if with_train else 12, 4.5))
    for (label, hset), runs in groups.items():
        name = label if hset in ("-", "distance,alignment,grasp") else f"{label} [{hset}]"
        if with_train:
            grid, values = training_curves(runs)
            if values.size:
                _band(axes[2], grid, values, name)
                rows_csv += [(label, hset, "train_return_mean20", g, c) for g, c in zip(grid, iqm(values), strict=True)]
        for ax, key in zip(axes[:2], (HEADLINE_RETURN, HEADLINE_SUCCESS), strict=True):
            grid, values = curves(runs, key)
            if values.size:
                _band(ax, grid, values, name)
                centre = iqm(values, axis=0)
                rows_csv += [(label, hset, key, g, c) for g, c in zip(grid, centre, strict=True)]
        if label.startswith("EBE-AC"):
            for ax, key in zip(axes[:2], (PI_Z_RETURN, "eval_pi_z_success"), strict=True):
                grid, values = curves(runs, key)
                if values.size:
                    _band(ax, grid, values, f"{name} π_z", linestyle="--")
                    rows_csv += [(label, hset, key, g, c) for g, c in zip(grid, iqm(values, axis=0), strict=True)]
    axes[0].axhline(RANGE2_RETURN, color="grey", lw=0.8, ls="--")
    axes[0].axhline(RANGE3_RETURN, color="grey", lw=0.8, ls="--")
    axes[0].set(
        xlabel="training episodes",
        ylabel="evaluation return (IQM, 95% CI)",
        title="Episode reward (solid: headline π_s; dashed: EBE-AC's π_z)",
    )
    axes[1].set(xlabel="training episodes", ylabel="evaluation success rate", title="Success rate", ylim=(-0.05, 1.05))
    if with_train:
        axes[2].axhline(RANGE2_RETURN, color="grey", lw=0.8, ls="--")
        axes[2].axhline(RANGE3_RETURN, color="grey", lw=0.8, ls="--")
        axes[2].set(
            xlabel="training episodes",
            ylabel=f"training return, {TRAIN_WINDOW}-episode mean (IQM, 95% CI)",
            title="Training episode reward (behaviour policy)",
        )
    for ax in axes[::2]:  # the third panel has its own colour order
        _legend(ax)
    fig.tight_layout()
    fig2 = out / "fig2.png"
    replace_atomically(fig2, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for (label, hset), runs in groups.items():
        if not label.startswith("EBE-AC"):
            continue
        name = label if hset == "distance,alignment,grasp" else f"{label} [{hset}]"
        for r in runs:
            r["metrics"]["w_z_minus_w_s"] = r["metrics"].get("w_z", np.nan) - r["metrics"].get("w_s", np.nan)
        for ax, key in zip(axes, ("w_s", "w_z", "w_z_minus_w_s"), strict=True):
            grid, values = curves(runs, key)
            if values.size:
                _band(ax, grid, values, name)
                rows_csv += [(label, hset, key, g, c) for g, c in zip(grid, iqm(values, axis=0), strict=True)]
    for ax, title in zip(axes, ("w_s", "w_z", "w_z − w_s"), strict=True):
        ax.set(xlabel="training episodes", title=title)
    axes[2].axhline(0.0, color="grey", lw=0.8, ls="--")
    _legend(axes[0])  # no EBE-AC run: nothing drawn
    fig.tight_layout()
    fig3 = out / "fig3.png"
    replace_atomically(fig3, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    paths = [fig2, fig3, out / "curves.csv"]
    ablation = plot_ablation(groups, out, plt)
    if ablation is not None:
        paths.append(ablation)
    _write_csv(out / "curves.csv", ["algorithm", "heuristics", "metric", "episodes", "iqm"], rows_csv)
    return paths


def plot_ablation(groups, out: Path, plt) -> Path | None:
    """``ablation.png``: per heuristic set of each EBE-AC label with an ablation (:func:`ablation_sets`), the mean
    and the final success of every seed (dots), their IQM and 95% CI (bar); SAC's IQM and CI as a band."""
    rows = [(label, name, kind, runs) for label, sets in ablation_sets(groups).items() for name, kind, runs in sets]
    if not rows:
        _remove_stale(out, ("ablation.png",))
        return None
    fig, axes = plt.subplots(1, 2, figsize=(13, 0.42 * len(rows) + 1.6), sharey=True)
    names = [f"{label} {kind}" + (f" [{name}]" if kind == "subset" else "") for label, name, kind, _ in rows]
    y = np.arange(len(rows))[::-1]
    sac = groups.get(("SAC", "-"))

    def centre_ci(values):
        values = values[np.isfinite(values)]
        if values.size == 0:
            return None
        centre = float(iqm(values))
        lo, hi = bootstrap_ci(values) if values.size > 1 else (centre, centre)
        return centre, float(lo), float(hi)

    for ax, metric in zip(axes, ("mean_success", "final_success"), strict=True):
        stats = centre_ci(_per_run(sac, metric)) if sac is not None else None
        if stats is not None:
            ax.axvspan(stats[1], stats[2], color="grey", alpha=0.2, linewidth=0)
            ax.axvline(stats[0], color="grey", lw=1.0, label=f"SAC (n={len(sac)})")
            _legend(ax, loc="lower right")
        for yi, (_, _, _, runs) in zip(y, rows, strict=True):
            values = _per_run(runs, metric)
            ax.plot(values, np.full(values.size, yi), "o", color="C0", alpha=0.45, ms=4)
            stats = centre_ci(values)
            if stats is not None:
                centre, lo, hi = stats
                ax.errorbar(centre, yi, xerr=[[centre - lo], [hi - centre]], fmt="D", color="C1", capsize=3, ms=5)
        ax.set(xlabel=f"{METRIC_TEXT[metric]} (dots: seeds; diamond: IQM, 95% CI)", xlim=(-0.05, 1.05))
        ax.grid(axis="x", alpha=0.3)
    axes[0].set_yticks(y, names, fontsize=8)
    fig.suptitle("Heuristic ablation: headline policy (π_s) success", fontsize=10)
    fig.tight_layout()
    path = out / "ablation.png"
    replace_atomically(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    return path


def finished(run: dict) -> bool:
    """Whether a run's metrics reach its configured ``total_steps`` (a run whose config does not say counts)."""
    total = run["config"].get("total_steps")
    steps = run["metrics"].get("env_steps")
    return total is None or (steps is not None and steps.size > 0 and float(np.nanmax(steps)) >= float(total))


def _load(paths, include_unfinished: bool = False, prog: str = "ebeac-report") -> dict:
    runs = [load_run(d) for d in find_runs(paths)]
    if not runs:
        raise FileNotFoundError(f"no run directories (config.json + metrics.csv) under {', '.join(map(str, paths))}")
    if not include_unfinished:
        left = [r for r in runs if not finished(r)]
        if left:
            names = ", ".join(Path(r["dir"]).name for r in left)
            print(f"{prog}: skipping {len(left)} unfinished run(s) (--include-unfinished keeps them): {names}",
                  file=sys.stderr)  # fmt: skip
            runs = [r for r in runs if finished(r)]
        if not runs:
            raise FileNotFoundError("every run found is unfinished (--include-unfinished reports them anyway)")
    return group_runs(runs)


def _main(argv, prog: str, action, configure=None) -> int:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    if configure is not None:
        configure(parser)
    parser.add_argument("runs", nargs="+", help="run directories, sweep directories, or folders holding them")
    parser.add_argument("--out", default="report", help="output folder (default: report)")
    parser.add_argument(
        "--save-trials",
        action="store_true",
        help="also copy each run's metrics (config.json, metrics.csv, trial.json, and episodes.csv: every training "
        "episode's return) to OUT/trials/NAME: small files to commit, from which the report can be made again",
    )
    parser.add_argument(
        "--include-unfinished",
        action="store_true",
        help="also use runs whose metrics stop short of their total_steps (in progress or killed); by default they "
        "are skipped, so that every figure compares whole runs",
    )
    args = parser.parse_args(argv)
    try:
        groups = _load(args.runs, args.include_unfinished, prog)
    except (FileNotFoundError, KeyError, ValueError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    global _written
    _written = written = []
    try:
        if args.save_trials:
            save_trials(groups, Path(args.out) / "trials")
        action(groups, Path(args.out), args)
    finally:
        _written = None
    for path in written:
        print(f"wrote {path}")
    return 0


def save_trials(groups, folder: Path) -> None:
    """Copy every run's small metric files to ``folder/<run name>``, each written whole (:func:`replace_atomically`)."""
    for runs in groups.values():
        for run in runs:
            src, dst = Path(run["dir"]), folder / Path(run["dir"]).name
            if src.resolve() == dst.resolve():
                continue
            for name in ("config.json", "metrics.csv", "trial.json"):
                if (src / name).is_file():
                    data = (src / name).read_bytes()
                    replace_atomically(dst / name, lambda tmp, data=data: tmp.write_bytes(data))
            if run["train"] is not None:
                steps, returns = run["train"]
                rows = ((int(s), f"{r:.6g}") for s, r in zip(steps, returns, strict=True))
                _write_csv(dst / EPISODES_FILE, ["env_steps", "return"], rows)


def plot_main(argv: list[str] | None = None) -> int:
    def action(groups, out, args):
        plot(groups, out)

    return _main(argv, "ebeac-plot", action)


def report_main(argv: list[str] | None = None) -> int:
    def configure(parser):
        parser.add_argument(
            "--diayn-lambda",
            type=float,
            default=None,
            metavar="L",
            help="test the paper's claims with the DIAYN and EBE-AC+DIAYN runs at skill-bonus weight L (labelled "
            "DIAYN[λ=L]); default: the default weight",
        )

    def action(groups, out, args):
        print(write_table(table_rows(groups), out), end="")
        for extra in (write_claims(groups, out, args.diayn_lambda), write_ablation(groups, out)):
            if extra:
                print("\n" + extra, end="")

    return _main(argv, "ebeac-report", action, configure)
