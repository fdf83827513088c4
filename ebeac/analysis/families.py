"""Which heuristic families matter (``families.md``, ``families.csv``): every heuristic-ablation run pooled, and each
family's effect on the headline policy's (π_s's) mean success estimated two ways.

Runs and outcome. Every run of every heuristic set of an EBE-AC label with two or more sets
(:func:`ebeac.analysis.ablation.ablation_sets`), one outcome per run: π_s's success averaged over the run's
evaluations (:func:`ebeac.analysis.compare.per_run` ``"mean_success"``, the ablation's metric). Runs are split by
env id (``config.json``'s ``env_id``): runs of two env ids are never pooled into one estimate.

Estimators, per (label, env id), for every registered family f (``heuristics.available()``; ``all`` is every one):

1. **OLS**: outcome = b_0 + Σ_f b_f·[f in the run's set] + error, one row per run; b_f is the change in mean success
   from adding f with the other families held fixed, if the effects add up.
2. **Shapley values** of the game v(S) = mean outcome of the runs with set S. A set needs at least one family, so
   v(∅) is never observed (unless families are held fixed, below), and an ablation observes few of the 2^F
   coalitions: a missing v(S) is imputed by the OLS fit, b_0 + Σ_{f in S} b_f (the additive model). On an additive
   game the Shapley value of f is b_f; the two estimators differ only where observed coalitions depart from
   additivity. ``shapley_weight_observed`` is the share of f's Shapley weight on marginal contributions
   v(S ∪ f) − v(S) whose two coalitions are both observed.

Families held fixed. A family present in every run of a pool (or in none) has a column equal to the intercept (or
zero), so its effect is not identified. It is held fixed: both estimators run over the families that vary, the game
being v(T) = mean outcome of the runs with set T ∪ P (P: the families in every run), and the fixed ones are reported
as not identified. A pool of two sets that differ by one family f (OffCentreLift-v1's default set and default +
``com``) thus gives b_f = φ_f = the difference of the two sets' mean outcomes. Families that vary but always together
(collinear) still leave the design rank-deficient: then neither estimator is computed; so does a pool where no family
varies (one set).

Bootstrap. Percentile intervals over :data:`N_BOOT` resamples (seed :data:`SEED`) of the runs **within each
heuristic set** (stratified by set; "by run", not "by set"). Why: the sets are the experiment's design, chosen, not
drawn from a population of sets; the variation to capture is between seeds of a set. Resampling whole sets would
drop coalitions from most resamples (with 14 sets, about 5 are left out of each), leaving families unidentified
and v(S) undefined. Stratifying keeps every set's run count, so the design matrix is the same in every resample.
A set with n runs understates its seed variance by the factor (n − 1)/n (2/3 at 3 seeds), and a set of one run
adds none. Intervals are given at 95% and Bonferroni-adjusted for the F × 2 estimates of one (label, env id), F
being the number of families that vary there.
"""

from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from ebeac.analysis.ablation import ABLATION_METRIC, ablation_sets
from ebeac.analysis.compare import METRIC_TEXT, per_run
from ebeac.analysis.output import markdown, remove_stale, write_rows, write_text_atomically

N_BOOT = 10_000
SEED = 0
CONFIDENCE = 0.95
ESTIMATORS = ("ols", "shapley")


def design_matrix(masks: np.ndarray, n_families: int) -> np.ndarray:
    """``(n_runs, 1 + F)``: an intercept column, then one 0/1 column per family (bit k of a run's mask: family k)."""
    masks = np.asarray(masks, dtype=np.int64)
    bits = (masks[:, None] >> np.arange(n_families)[None, :]) & 1
    return np.column_stack([np.ones(masks.size), bits.astype(float)])


def ols_operator(x: np.ndarray) -> np.ndarray | None:
    """``(X'X)⁻¹X'`` (so that b = operator @ y), or None when X has not full column rank (an effect not identified)."""
    if np.linalg.matrix_rank(x) < x.shape[1]:
        return None
    return np.linalg.solve(x.T @ x, x.T)


def shapley_matrix(n_players: int) -> np.ndarray:
    """``W`` of shape ``(n, 2^n)`` with φ = W @ v for any game v indexed by coalition bitmask (v[0] = v(∅)):
    φ_i = Σ_{S ∌ i} |S|! (n − |S| − 1)! / n! · (v(S ∪ {i}) − v(S))."""
    w = np.zeros((n_players, 1 << n_players))
    for i in range(n_players):
        for s in range(1 << n_players):
            if s >> i & 1:
                continue
            k = bin(s).count("1")
            weight = math.factorial(k) * math.factorial(n_players - k - 1) / math.factorial(n_players)
            w[i, s | 1 << i] += weight
            w[i, s] -= weight
    return w


def observed_weight(n_players: int, observed: set[int]) -> np.ndarray:
    """Per player, the total Shapley weight on marginal contributions whose two coalitions are both in ``observed``."""
    w = shapley_matrix(n_players)
    out = np.zeros(n_players)
    for i in range(n_players):
        for s in range(1 << n_players):
            if not s >> i & 1 and s in observed and s | 1 << i in observed:
                out[i] += w[i, s | 1 << i]
    return out


class FamilyModel:
    """The two estimators on one pool of runs: ``masks`` (each run's families as a bitmask) and ``y`` (outcomes)."""

    def __init__(self, masks, y, n_families: int):
        self.masks, self.y, self.n = np.asarray(masks, dtype=np.int64), np.asarray(y, dtype=float), n_families
        self.sets = sorted(set(self.masks.tolist()))
        self.rows = [np.flatnonzero(self.masks == s) for s in self.sets]
        self.x = design_matrix(self.masks, n_families)
        self.op = ols_operator(self.x)
        self.w = shapley_matrix(n_families)

    def estimate(self, ys: np.ndarray) -> dict[str, np.ndarray]:
        """``ys``: ``(B, n_runs)`` outcome vectors over the same runs -> ``ols`` ``(B, 1 + F)`` (b_0 first), and
        ``shapley`` ``(B, F)`` and ``values`` ``(B, 2^F)`` (observed v(S), else imputed) when the OLS fit exists."""
        if self.op is None:
            return {}
        beta = ys @ self.op.T
        values = beta @ design_matrix(np.arange(1 << self.n), self.n).T  # the additive model's v(S), every S
        for s, rows in zip(self.sets, self.rows, strict=True):
            values[:, s] = ys[:, rows].mean(axis=1)
        return {"ols": beta, "shapley": values @ self.w.T, "values": values}

    def resample(self, n_boot: int = N_BOOT, seed: int = SEED) -> np.ndarray:
        """``(n_boot, n_runs)``: each set's outcomes resampled with replacement within the set (stratified)."""
        rng = np.random.default_rng(seed)
        ys = np.empty((n_boot, self.y.size))
        for rows in self.rows:
            ys[:, rows] = self.y[rows][rng.integers(0, rows.size, size=(n_boot, rows.size))]
        return ys


def _interval(stats: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    return np.quantile(stats, alpha / 2, axis=0), np.quantile(stats, 1 - alpha / 2, axis=0)


def _pools(groups) -> list[tuple[str, str, list[str], list[tuple[frozenset, float]]]]:
    """Per (EBE-AC label, env id): (label, env id, families, [(run's families, outcome)]); runs without a finite
    outcome are left out."""
    import heuristics

    valid = heuristics.available()
    out = []
    for label, sets in ablation_sets(groups).items():
        by_env = defaultdict(list)
        for name, _, runs in sets:
            fams = frozenset(valid if name == "all" else name.split(","))  # "all": the families registered now
            if fams - set(valid):
                unknown = ", ".join(sorted(fams - set(valid)))
                raise ValueError(f"heuristic set {name!r}: unknown families {unknown}; valid: {', '.join(valid)}")
            for run, value in zip(runs, per_run(runs, ABLATION_METRIC), strict=True):
                if np.isfinite(value):
                    by_env[str(run.config.get("env_id", "?"))].append((fams, float(value)))
        out += [(label, env, valid, by_env[env]) for env in sorted(by_env)]
    return out


def held_fixed(masks: np.ndarray, n_families: int) -> dict[int, str]:
    """The families whose effect a pool cannot identify: ``{k: "in every run" | "in no run"}``."""
    every, some = np.bitwise_and.reduce(masks), np.bitwise_or.reduce(masks)
    out = {}
    for k in range(n_families):
        if every >> k & 1:
            out[k] = "in every run"
        elif not some >> k & 1:
            out[k] = "in no run"
    return out


def family_rows(groups, n_boot: int = N_BOOT, seed: int = SEED) -> tuple[list[dict], list[dict]]:
    """(one row per label, env id, family and estimator; one summary per label and env id, for the md)."""
    rows, summaries = [], []
    for label, env, valid, pool in _pools(groups):
        masks = np.array([sum(1 << k for k, name in enumerate(valid) if name in fams) for fams, _ in pool])
        fixed = held_fixed(masks, len(valid))
        varying = [k for k in range(len(valid)) if k not in fixed]
        reduced = np.array([sum(1 << j for j, k in enumerate(varying) if m >> k & 1) for m in masks], dtype=np.int64)
        model = FamilyModel(reduced, [v for _, v in pool], len(varying))
        point = model.estimate(model.y[None, :]) if varying else {}  # one set only: nothing to estimate
        boot = model.estimate(model.resample(n_boot, seed)) if point else {}
        m = len(varying) * len(ESTIMATORS)
        full = sorted(set(masks.tolist()))  # the sets observed, as masks over every family
        shares = observed_weight(len(varying), set(model.sets))
        for k, family in enumerate(valid):
            with_f = (masks >> k & 1).astype(bool)
            j = varying.index(k) if k in varying else None
            for est in ESTIMATORS:
                row = {"algorithm": label, "env_id": env, "family": family, "estimator": est}
                col = None if j is None else j + 1 if est == "ols" else j
                if point and col is not None:
                    lo, hi = _interval(boot[est][:, col], 1 - CONFIDENCE)
                    blo, bhi = _interval(boot[est][:, col], (1 - CONFIDENCE) / m)
                    row.update(estimate=f"{point[est][0, col]:.4f}", ci95_low=f"{lo:.4f}", ci95_high=f"{hi:.4f}",
                               bonferroni_low=f"{blo:.4f}", bonferroni_high=f"{bhi:.4f}")  # fmt: skip
                else:
                    row.update(estimate="", ci95_low="", ci95_high="", bonferroni_low="", bonferroni_high="")
                row.update({
                    "runs_with": int(with_f.sum()),
                    "runs_without": int((~with_f).sum()),
                    "sets_with": sum(1 for s in full if s >> k & 1),
                    "sets_without": sum(1 for s in full if not s >> k & 1),
                    "shapley_weight_observed": f"{shares[j]:.4f}" if est == "shapley" and j is not None else "",
                    "held_fixed": fixed.get(k, ""),
                })  # fmt: skip
                rows.append(row)
        summaries.append({"label": label, "env": env, "valid": valid, "model": model, "point": point, "m": m,
                          "fixed": fixed, "varying": varying})  # fmt: skip
    return rows, summaries


def _fmt(row: dict, adjusted: bool) -> str:
    if row["held_fixed"]:
        return f"not identified ({row['held_fixed']})"
    if not row["estimate"]:
        return "not estimable"
    lo, hi = ("bonferroni_low", "bonferroni_high") if adjusted else ("ci95_low", "ci95_high")
    return f"{float(row['estimate']):+.3f} [{float(row[lo]):+.3f}, {float(row[hi]):+.3f}]"


def _set_name(mask: int, valid: list[str], fixed: dict[int, str], varying: list[int]) -> str:
    """The heuristic set of a coalition of the families that vary (bit j: ``valid[varying[j]]``)."""
    names = [name for k, name in enumerate(valid) if fixed.get(k) == "in every run" or
             (k in varying and mask >> varying.index(k) & 1)]  # fmt: skip
    return "all" if len(names) == len(valid) else ",".join(names) or "∅"


def _section(summary: dict, rows: list[dict]) -> list[str]:
    label, env, valid, model, point, m = (summary[k] for k in ("label", "env", "valid", "model", "point", "m"))
    fixed, varying = summary["fixed"], summary["varying"]
    f = len(varying)
    lines = [f"## {label} on {env}", "",
             f"{model.y.size} runs in {len(model.sets)} heuristic sets; outcome: {METRIC_TEXT[ABLATION_METRIC]} of "
             "π_s, one value per run.", ""]  # fmt: skip
    if not varying:
        return lines + ["No family varies in this pool (every run has the same heuristic set): nothing to estimate.",
                        ""]  # fmt: skip
    if fixed:
        held = [f"{', '.join(valid[k] for k in sorted(fixed) if fixed[k] == where)} {where}"
                for where in ("in every run", "in no run") if where in fixed.values()]  # fmt: skip
        these = "the family that varies" if f == 1 else f"the {f} families that vary"
        lines += [f"**Held fixed**, their effects not identified: {'; '.join(held)}. The estimates below are those of "
                  f"{these}, with the fixed ones as they are; the coalitions are those of the families that vary.",
                  ""]  # fmt: skip
    observed = set(model.sets)
    missing = [(k, sum(1 for s in range(1 << f) if bin(s).count("1") == k and s not in observed)) for k in range(f + 1)]
    lines.append(f"Coalitions observed: {len(observed)} of {1 << f}; missing by size: "
                 + ", ".join(f"{k}: {n} of {math.comb(f, k)}" for k, n in missing) + ".")  # fmt: skip
    if not point:
        lines += ["", "**The design is rank-deficient** (families that vary always appear together, or their sets "
                  "are too few for their number, in these runs): neither estimator is computed.", ""]  # fmt: skip
        return lines
    v = point["values"][0]
    b = point["ols"][0]
    empty = (f"v(∅) is observed (the set {_set_name(0, valid, fixed, varying)})" if 0 in observed else
             f"v(∅) is never observed (a set needs a family) and is the intercept b_0 = {b[0]:.3f}")  # fmt: skip
    lines += [f"Missing coalitions are imputed by the OLS (additive) fit; {empty}. Efficiency check: Σ Shapley = "
              f"{point['shapley'][0].sum():.3f} = v({_set_name((1 << f) - 1, valid, fixed, varying)}) − v(∅) = "
              f"{v[-1]:.3f} − {v[0]:.3f}.", ""]  # fmt: skip
    by = {(r["family"], r["estimator"]): r for r in rows if r["algorithm"] == label and r["env_id"] == env}
    table = [{
        "family": fam,
        "OLS b_f [95% CI]": _fmt(by[fam, "ols"], False),
        f"OLS Bonferroni ×{m}": _fmt(by[fam, "ols"], True),
        "Shapley [95% CI]": _fmt(by[fam, "shapley"], False),
        f"Shapley Bonferroni ×{m}": _fmt(by[fam, "shapley"], True),
        "Shapley weight observed": by[fam, "shapley"]["shapley_weight_observed"] or "–",
        "runs with / without": f"{by[fam, 'ols']['runs_with']} / {by[fam, 'ols']['runs_without']}",
    } for fam in valid]  # fmt: skip
    lines += markdown(table)
    fitted = design_matrix(np.array(model.sets), f) @ b
    sets = [{"set": _set_name(s, valid, fixed, varying), "runs": rows_.size, "mean outcome v(S)": f"{v[s]:.3f}",
             "OLS fit": f"{fit:.3f}", "residual": f"{v[s] - fit:+.3f}"}
            for s, rows_, fit in zip(model.sets, model.rows, fitted, strict=True)]  # fmt: skip
    lines += ["", "Observed sets (a residual is the set's departure from the additive model):", ""] + markdown(sets)
    return lines + [""]


def write_families(groups, out: Path, n_boot: int = N_BOOT, seed: int = SEED) -> str:
    """``families.md`` and ``families.csv`` when the runs hold a heuristic ablation; "" (and stale files removed)
    otherwise."""
    rows, summaries = family_rows(groups, n_boot, seed)
    if not rows:
        remove_stale(out, ("families.md", "families.csv"))
        return ""
    write_rows(rows, out, "families")
    ms = sorted({s["m"] for s in summaries if s["m"]}) or [0]
    lines = [
        "# Which heuristic families matter",
        "",
        "Each family's effect on π_s's mean success, every ablation run pooled per algorithm and env id, by OLS on "
        "family indicators and by Shapley values over the sets (`ebeac/analysis/families.py` gives the definitions).",
        "",
        f"Bootstrap: {n_boot} resamples (seed {seed}) of the runs within each heuristic set (stratified by set: the "
        "sets are the design, fixed; resampling whole sets would leave coalitions and effects unidentified); with n "
        "seeds per set the intervals understate seed variance by (n − 1)/n.",
        "",
        f"**Comparisons**: {' / '.join(map(str, ms))} per (algorithm, env id) = families that vary × 2 estimators "
        f"({len(summaries)} such pool(s)). The 95% intervals are **not adjusted for multiplicity**; the Bonferroni "
        "columns are the same percentile intervals at level 1 − 0.05 / comparisons.",
        "",
    ]
    for summary in summaries:
        lines += _section(summary, rows)
    md = "\n".join(lines)
    write_text_atomically(out / "families.md", md)
    return md
