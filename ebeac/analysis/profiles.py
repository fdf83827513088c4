"""Reporting as Agarwal et al. 2021 ask (the ``rliable`` package's definitions, computed here without it):
performance profiles (``profiles.csv`` / ``profiles.md``, drawn as ``profiles.png``) and the probability of
improvement of every pair of arms (``improvement.csv`` / ``improvement.md``).

An arm is a group of runs (algorithm label and heuristic set, :func:`ebeac.analysis.runs.group_runs`); a run's
score is the headline policy's final success or its mean success over the evaluations
(:func:`ebeac.analysis.compare.per_run`); runs without a finite score are left out.

* **Performance profile** (rliable's run-score distribution, one task): for each threshold τ of :data:`TAUS`, the
  fraction of the arm's runs whose score exceeds τ (strictly: score > τ + :data:`TIE`, so that a score equal to τ
  up to float rounding, 0.1 + 0.2 against 0.3, does not count), with a 95% percentile-bootstrap interval over
  resampled runs (with one task the stratified bootstrap is the plain one).
* **Probability of improvement** P(X > Y) of arm X over arm Y: a random run of X scores higher than a random run of
  Y, ties counting ½ (Mann–Whitney U / (n·m)), with a 95% bootstrap interval resampling each arm's runs
  independently (rliable's ``StratifiedIndependentBootstrap``). Each unordered pair once (P(Y > X) = 1 − P(X > Y)),
  only between arms of the same env id. The intervals are not adjusted for the number of pairs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ebeac.analysis.compare import METRIC_TEXT, per_run
from ebeac.analysis.output import markdown, remove_stale, replace_atomically, write_rows, write_text_atomically
from ebeac.analysis.stats import bootstrap_ci, probability_of_improvement, two_sample_bootstrap_ci

TAUS = np.round(np.linspace(0.0, 1.0, 101), 10)
"""The profiles' thresholds: 0, 0.01, ..., 1."""
TIE = 1e-9
"""A score exceeds τ when it is above τ + TIE (success rates are multiples of 1/1000 at most: nothing real is lost)."""
METRICS = ("final_success", "mean_success")
MD_TAUS = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)


def profile(scores, taus=TAUS, axis: int = 0) -> np.ndarray:
    """Fraction of ``scores`` (along ``axis``) above each τ: shape ``taus.shape`` (``axis`` replaced by τ's)."""
    x = np.moveaxis(np.asarray(scores, dtype=float), axis, -1)
    return (x[..., None, :] > np.asarray(taus)[:, None] + TIE).mean(axis=-1)


def profile_ci(scores, taus=TAUS, n_boot: int = 2000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """95% percentile-bootstrap interval of :func:`profile` at each τ, resampling the runs."""
    return bootstrap_ci(scores, statistic=lambda x, axis=0: profile(x, taus, axis), n_boot=n_boot, seed=seed)


def arms(groups) -> list[tuple[str, str, list]]:
    """(name, env id, runs) of every group, in the report's order; a name is the label with its heuristic set."""
    out = []
    for (label, hset), runs in groups.items():
        envs = sorted({str(r.config.get("env_id", "?")) for r in runs})
        out.append((label if hset == "-" else f"{label} [{hset}]", envs[0], runs))
    return out


def _scores(runs, metric: str) -> np.ndarray:
    values = per_run(runs, metric)
    return values[np.isfinite(values)]


def profile_rows(groups, taus=TAUS) -> list[dict]:
    rows = []
    for name, env, runs in arms(groups):
        for metric in METRICS:
            scores = _scores(runs, metric)
            if scores.size == 0:
                continue
            centre = profile(scores, taus)
            lo, hi = profile_ci(scores, taus) if scores.size > 1 else (centre, centre)
            for t, c, a, b in zip(taus, centre, lo, hi, strict=True):
                row = {"arm": name, "env_id": env, "metric": metric, "runs": scores.size, "tau": f"{t:.2f}"}
                rows.append(row | {"fraction_above": f"{c:.4f}", "ci95_low": f"{a:.4f}", "ci95_high": f"{b:.4f}"})
    return rows


def improvement_rows(groups) -> list[dict]:
    rows = []
    every = arms(groups)
    for metric in METRICS:
        for i, (xname, xenv, xruns) in enumerate(every):
            for yname, yenv, yruns in every[i + 1 :]:
                x, y = _scores(xruns, metric), _scores(yruns, metric)
                if xenv != yenv or x.size == 0 or y.size == 0:
                    continue
                lo, hi = two_sample_bootstrap_ci(x, y, probability_of_improvement)
                rows.append({"metric": metric, "env_id": xenv, "x": xname, "y": yname, "n_x": x.size, "n_y": y.size,
                             "p_x_better": f"{probability_of_improvement(x, y):.4f}", "ci95_low": f"{lo:.4f}",
                             "ci95_high": f"{hi:.4f}"})  # fmt: skip
    return rows


def write_profiles(groups, out: Path) -> str:
    """``profiles.csv`` (every τ of :data:`TAUS`) and ``profiles.md`` (τ = 0, 0.1, ..., 0.9)."""
    rows = profile_rows(groups)
    if not rows:
        remove_stale(out, ("profiles.csv", "profiles.md"))
        return ""
    write_rows(rows, out, "profiles")
    lines = [
        "# Performance profiles",
        "",
        "Fraction of runs whose score exceeds τ, with a 95% percentile-bootstrap interval over runs (2000 resamples, "
        "seed 0; an arm of one run has none); every τ from 0 to 1 in steps of 0.01 in `profiles.csv`.",
        "",
    ]
    at = {(r["arm"], r["metric"], r["tau"]): r for r in rows}
    for metric in METRICS:
        names = [(name, env) for name, env, _ in arms(groups) if (name, metric, "0.00") in at]
        table = []
        for name, env in names:
            row = {"arm": name, "env_id": env, "runs": at[name, metric, "0.00"]["runs"]}
            for t in MD_TAUS:
                r = at[name, metric, f"{t:.2f}"]
                row[f"τ={t:.1f}"] = f"{float(r['fraction_above']):.2f} [{float(r['ci95_low']):.2f}, " \
                                    f"{float(r['ci95_high']):.2f}]"  # fmt: skip
            table.append(row)
        if table:
            lines += [f"## {METRIC_TEXT[metric]}", ""] + markdown(table) + [""]
    md = "\n".join(lines)
    write_text_atomically(out / "profiles.md", md)
    return md


def write_improvement(groups, out: Path) -> str:
    """``improvement.csv`` / ``improvement.md``: P(X > Y) for every pair of arms (of one env id); "" if none."""
    rows = improvement_rows(groups)
    if not rows:
        remove_stale(out, ("improvement.csv", "improvement.md"))
        return ""
    write_rows(rows, out, "improvement")
    lines = ["# Probability of improvement", "",
             "P(X > Y): the probability that a random run of X scores higher than a random run of Y, ties counting "
             "½ (Mann–Whitney U / (n·m)), with a 95% bootstrap interval resampling each arm's runs independently "
             f"(2000 resamples, seed 0). {len(rows)} comparisons ({len(rows) // max(1, len(METRICS))} pair(s) × "
             f"{len(METRICS)} scores); the intervals are **not adjusted for multiplicity**. P(Y > X) = 1 − P(X > Y).",
             ""]  # fmt: skip
    for metric in METRICS:
        table = [{"env_id": r["env_id"], "X": r["x"], "Y": r["y"], "runs": f"{r['n_x']} / {r['n_y']}",
                  "P(X > Y) [95% CI]": f"{float(r['p_x_better']):.2f} [{float(r['ci95_low']):.2f}, "
                  f"{float(r['ci95_high']):.2f}]"} for r in rows if r["metric"] == metric]  # fmt: skip
        if table:
            lines += [f"## {METRIC_TEXT[metric]}", ""] + markdown(table) + [""]
    md = "\n".join(lines)
    write_text_atomically(out / "improvement.md", md)
    return md


OVERLAY_MAX = 6
"""Up to this many arms share one panel per score; more get a panel each (their bands would cover one another)."""


def _draw(ax, scores: np.ndarray, colour, label: str) -> None:
    ax.step(TAUS, profile(scores), where="post", color=colour, lw=1.4, label=label)
    if scores.size > 1:
        lo, hi = profile_ci(scores)
        ax.fill_between(TAUS, lo, hi, step="post", color=colour, alpha=0.18, linewidth=0)


def plot_profiles(groups, out: Path, plt) -> Path | None:
    """``profiles.png``: each arm's performance profile (step line) with its 95% bootstrap band: one panel per score
    with every arm when there are at most :data:`OVERLAY_MAX` arms, else one panel per arm and score (a row of
    panels per score and up to five arms)."""
    every = arms(groups)
    if not every:
        remove_stale(out, ("profiles.png",))
        return None
    overlay = len(every) <= OVERLAY_MAX
    cols = len(METRICS) if overlay else min(5, len(every))
    per_metric = 1 if overlay else -(-len(every) // cols)
    rows = per_metric if overlay else per_metric * len(METRICS)
    fig, axes = plt.subplots(rows, cols, figsize=(6.5 * cols if overlay else 3.4 * cols, 5 if overlay else 2.9 * rows),
                             sharex=True, sharey=True, squeeze=False)  # fmt: skip
    colours = plt.get_cmap("tab10")
    for m, metric in enumerate(METRICS):
        for k, (name, _, runs) in enumerate(every):
            scores = _scores(runs, metric)
            ax = axes[0, m] if overlay else axes[m * per_metric + k // cols, k % cols]
            if scores.size:
                _draw(ax, scores, colours(k % 10) if overlay else "C0", f"{name} (n={scores.size})")
            if not overlay:
                ax.set_title(f"{name} (n={scores.size})", fontsize=7)
                ax.text(0.97, 0.92, METRIC_TEXT[metric], transform=ax.transAxes, ha="right", fontsize=6)
        if overlay:
            axes[0, m].set_title(f"Performance profile: {METRIC_TEXT[metric]}")
            axes[0, m].set_xlabel(f"τ ({METRIC_TEXT[metric]})")
            _legend_of(axes[0, m])
    for ax in axes.flat:
        ax.set(xlim=(0, 1), ylim=(-0.02, 1.02))
        ax.grid(alpha=0.3)
        if not overlay and not ax.has_data():  # the empty places of a score's last row
            ax.set_visible(False)
    axes[0, 0].set_ylabel("fraction of runs with score > τ\n(95% bootstrap band)")
    if not overlay:
        fig.suptitle("Performance profiles (fraction of runs with score > τ, 95% bootstrap band)", fontsize=10)
    fig.tight_layout()
    path = out / "profiles.png"
    replace_atomically(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    return path


def _legend_of(ax) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="upper right")
