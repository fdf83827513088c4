"""The heuristic ablation (``ablation.md``, ``ablation.csv``, ``ablation_families.csv``): every heuristic set of an
algorithm with π_z, against all families and against SAC."""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from ebeac.analysis.compare import METRIC_TEXT, compare, per_run
from ebeac.analysis.output import markdown, remove_stale, write_rows, write_text_atomically
from ebeac.analysis.paper import DEFAULT_HEURISTICS
from ebeac.analysis.runs import RANGE2_RETURN, Run, has_pi_z
from ebeac.analysis.stats import iqm
from ebeac.analysis.tables import fmt_ci, train_episodes_to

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


def _vs(a_runs: list[Run], b_runs: list[Run]) -> str:
    a, b = per_run(a_runs, ABLATION_METRIC), per_run(b_runs, ABLATION_METRIC)
    if not (np.isfinite(a).any() and np.isfinite(b).any()):
        return "n/a"
    c = compare([r for r, v in zip(a_runs, a) if np.isfinite(v)], [r for r, v in zip(b_runs, b) if np.isfinite(v)],
                ABLATION_METRIC)  # fmt: skip
    return f"{c['p_a_better_ci95']} (p {c['p_value_a_better']:.2f} better, {c['p_value_b_better']:.2f} worse)"


def _budget(runs: list[Run]) -> int:
    return int(min(np.nanmax(r.metrics["env_steps"]) for r in runs))


def ablation_sets(groups) -> dict[str, list[tuple[str, str, list[Run]]]]:
    """Per label of an algorithm with π_z (EBE-AC) with runs of two or more heuristic sets: ``(set, kind, runs)`` in
    the order all, the default set, other subsets, leave-one-out, single families. Runs of the same families spelt
    differently (``all`` or the six names, in any order) are one set, named canonically (``all``, else the families
    in registry order)."""
    import heuristics

    valid = heuristics.available()
    order = {"all": 0, "default": 1, "subset": 2, "without": 3, "only": 4}
    out = {}
    for label in sorted({lab for (lab, _), runs in groups.items() if has_pi_z(runs)}):
        merged: dict[frozenset, list[Run]] = defaultdict(list)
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
                "final_success_iqm_ci95": fmt_ci(per_run(runs, "final_success")),
                "mean_success_iqm_ci95": fmt_ci(per_run(runs, "mean_success")),
                "mean_return_iqm_ci95": fmt_ci(per_run(runs, "mean_return"), 1),
                "train_episodes_to_range2": train_episodes_to(runs, RANGE2_RETURN),
                "pi_z_mean_success_iqm_ci95": fmt_ci(per_run(runs, "pi_z_mean_success")),
                "pi_z_mean_return_iqm_ci95": fmt_ci(per_run(runs, "pi_z_mean_return"), 1),
                "vs_all_p_better_ci95": _vs(runs, full) if full is not None and kind != "all" else "-",
                "vs_sac_p_better_ci95": _vs(runs, sac) if sac is not None else "-",
            })  # fmt: skip

        def centre(runs):
            values = per_run(runs, ABLATION_METRIC) if runs is not None else np.zeros(0)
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


def write_ablation(groups, out: Path) -> str:
    """``ablation.md``, ``ablation.csv`` (per set) and ``ablation_families.csv`` (per family); "" if no ablation."""
    set_rows, family_rows = ablation_rows(groups)
    if not set_rows:
        remove_stale(out, ("ablation.md", "ablation.csv", "ablation_families.csv"))
        return ""
    write_rows(set_rows, out, "ablation")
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
    lines += markdown(set_rows)
    if family_rows:
        write_rows(family_rows, out, "ablation_families")
        lines += ["", "Per family, difference of IQM mean success (seeds: all / without / only / SAC):", ""]
        lines += markdown(family_rows)
    else:
        remove_stale(out, ("ablation_families.csv",))
    md = "\n".join(lines) + "\n"
    write_text_atomically(out / "ablation.md", md)
    return md
