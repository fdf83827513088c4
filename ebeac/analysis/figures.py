"""Figures: ``fig2.png`` (return and success against episodes), ``fig3.png`` (temperatures), ``curves.csv`` and
``ablation.png`` (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ebeac.analysis.ablation import ablation_sets
from ebeac.analysis.compare import METRIC_TEXT, per_run
from ebeac.analysis.curves import TRAIN_WINDOW, curves, training_curves
from ebeac.analysis.output import remove_stale, replace_atomically, write_csv
from ebeac.analysis.paper import DEFAULT_HEURISTICS
from ebeac.analysis.profiles import plot_profiles
from ebeac.analysis.runs import HEADLINE_RETURN, HEADLINE_SUCCESS, PI_Z_RETURN, RANGE2_RETURN, RANGE3_RETURN, has_pi_z
from ebeac.analysis.stats import bootstrap_ci, iqm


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
    with_train = any(r.train is not None for runs in groups.values() for r in runs)
    fig, axes = plt.subplots(1, 3 if with_train else 2, figsize=(18 if with_train else 12, 4.5))
    for (label, hset), runs in groups.items():
        name = label if hset in ("-", DEFAULT_HEURISTICS) else f"{label} [{hset}]"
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
        if has_pi_z(runs):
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
        if not has_pi_z(runs):
            continue
        name = label if hset == DEFAULT_HEURISTICS else f"{label} [{hset}]"
        for r in runs:
            r.metrics["w_z_minus_w_s"] = r.metrics.get("w_z", np.nan) - r.metrics.get("w_s", np.nan)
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
    profiles = plot_profiles(groups, out, plt)
    if profiles is not None:
        paths.append(profiles)
    write_csv(out / "curves.csv", ["algorithm", "heuristics", "metric", "episodes", "iqm"], rows_csv)
    return paths


def plot_ablation(groups, out: Path, plt) -> Path | None:
    """``ablation.png``: per heuristic set of each EBE-AC label with an ablation (:func:`ablation_sets`), the mean
    and the final success of every seed (dots), their IQM and 95% CI (bar); SAC's IQM and CI as a band."""
    rows = [(label, name, kind, runs) for label, sets in ablation_sets(groups).items() for name, kind, runs in sets]
    if not rows:
        remove_stale(out, ("ablation.png",))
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
        stats = centre_ci(per_run(sac, metric)) if sac is not None else None
        if stats is not None:
            ax.axvspan(stats[1], stats[2], color="grey", alpha=0.2, linewidth=0)
            ax.axvline(stats[0], color="grey", lw=1.0, label=f"SAC (n={len(sac)})")
            _legend(ax, loc="lower right")
        for yi, (_, _, _, runs) in zip(y, rows, strict=True):
            values = per_run(runs, metric)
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
