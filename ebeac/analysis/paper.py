"""Everything specific to the paper (Kim et al.): its four algorithms, its default heuristic set, and its three
claims with the rule that tests them (``claims.md``/``claims.csv``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ebeac.analysis.compare import compare, exact_p, p_text, per_run
from ebeac.analysis.output import markdown, remove_stale, write_rows, write_text_atomically
from ebeac.analysis.runs import algo_label
from ebeac.config import TrainConfig

DEFAULT_HEURISTICS = TrainConfig.heuristics
"""The paper's heuristic set (the default of ``--heuristics``): EBE-AC runs with it are "EBE-AC" in the claims."""
PAPER_RUNS: tuple[tuple[str, float], ...] = (("sac", 0.0), ("diayn", 0.0), ("ebeac", 0.1), ("ebeac-diayn", 0.2))
"""The paper's four algorithms as (``--algo``, ε): SAC, DIAYN, EBE-AC(0.1), EBE-AC(0.2)+DIAYN (footnote 6's ε)."""
PAPER_ALGOS = tuple(algo_label({"algo": algo, "epsilon": eps}) for algo, eps in PAPER_RUNS)
"""Their labels: ``("SAC", "DIAYN", "EBE-AC(0.1)", "EBE-AC(0.2)+DIAYN")``."""
SIGNIFICANCE = 0.05
"""A comparison counts when its one-sided permutation p-value is at most this (the rule fixed before the runs)."""


def verdict(rows: list[dict], contradicted: bool = False) -> str:
    """The rule over a claim's comparisons (also the plans', ``ebeac.analysis.endpoints --verdict``): *contradicted*
    if ``contradicted`` or any "B better" p <= :data:`SIGNIFICANCE`; else *supported* if every "A better" p is; else
    *not established*. On the unrounded p-values."""
    if contradicted or any(exact_p(r["p_value_b_better"]) <= SIGNIFICANCE for r in rows):
        return "contradicted"
    if rows and all(exact_p(r["p_value_a_better"]) <= SIGNIFICANCE for r in rows):
        return "supported"
    return "not established"


def paper_labels(diayn_lambda: float | None = None) -> tuple[str, ...]:
    """:data:`PAPER_ALGOS`, with the two DIAYN algorithms' labels at skill-bonus weight ``diayn_lambda`` (their
    :func:`algo_label`, e.g. ``DIAYN[λ=0.1]``); None or the default weight gives the default labels."""
    if diayn_lambda is None:
        return PAPER_ALGOS
    return tuple(algo_label({"algo": algo, "epsilon": eps, "diayn_lambda": diayn_lambda}) for algo, eps in PAPER_RUNS)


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

    train = all(r.train is not None for runs in by_label.values() for r in runs)
    m2, m3 = ("range2_train", "range3_train") if train else ("range2", "range3")
    text1 = "1. EBE-AC reaches Range 2 faster than SAC and DIAYN"
    c1 = [add(text1, a, b, m2) for a in (ebeac, combo) for b in (sac, diayn)]
    c1 = [r for r in c1 if r is not None]
    if c1:
        verdicts.append({"claim": text1, "verdict": verdict(c1), "comparisons": len(c1)})
    text2 = "2. SAC stalls in Range 2 (reaches it, never Range 3)"
    if sac in by_label:
        c2 = [r for r in (add(text2, ebeac, sac, m3), add(text2, ebeac, sac, "final_success")) if r]
        sac_r2, sac_r3 = per_run(by_label[sac], m2), per_run(by_label[sac], m3)
        v2 = verdict(c2, contradicted=bool(np.isfinite(sac_r3).any()))
        if v2 == "supported" and not np.isfinite(sac_r2).all():
            v2 = "not established"
        verdicts.append({
            "claim": text2,
            "verdict": v2,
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
            verdicts.append({"claim": text3, "verdict": verdict(c3), "comparisons": len(c3)})
    return rows, verdicts


def require_training_returns(groups, diayn_lambda: float | None = None) -> None:
    """``ValueError`` naming the paper-algorithm runs without training returns (``episodes.csv``): the partial claims
    read the ranges on the training return only."""
    labels = paper_labels(diayn_lambda)
    missing = [str(r.dir) for (label, hset), runs in groups.items() for r in runs
               if label in labels and hset in ("-", DEFAULT_HEURISTICS) and r.train is None]  # fmt: skip
    if missing:
        raise ValueError(f"--partial-claims reads the ranges on the training return; no episodes.csv in "
                         f"{', '.join(missing)}")  # fmt: skip


def write_claims(groups, out: Path, diayn_lambda: float | None = None, partial: bool = False) -> str:
    """``claims.md``/``.csv`` when the groups hold all four of the paper's algorithms; with ``partial`` (issue 20's
    v1 parts each run some of them) whenever a claim has a comparison, each claim over the comparisons its present
    arms give (:func:`claim_rows`), the pairs compared named beside its verdict, the p-values to 6 decimals, and the
    ranges read on the training return only (``ValueError`` when a run has none). Else it removes stale ones and
    returns ''."""
    if partial:
        require_training_returns(groups, diayn_lambda)
    rows, verdicts = claim_rows(groups, diayn_lambda)
    present = {label for (label, hset) in groups if hset in ("-", DEFAULT_HEURISTICS)}
    if not rows or not (partial or set(paper_labels(diayn_lambda)) <= present):
        remove_stale(out, ("claims.md", "claims.csv"))
        return ""
    if partial:
        rows = [{**r, **{k: p_text(r[k]) for k in ("p_value_a_better", "p_value_b_better")}} for r in rows]
        for v in verdicts:
            pairs = sorted({f"{r['a']} vs {r['b']}" for r in rows if r["claim"] == v["claim"]})
            v["detail"] = "; ".join(
                [f"compared: {', '.join(pairs)} (the arms present)", *filter(None, [v.get("detail")])]
            )
    write_rows(rows, out, "claims")
    lines = markdown(rows)
    lines += ["", "| claim | verdict | comparisons | detail |", "|---|---|---|---|"]
    lines += [f"| {v['claim']} | **{v['verdict']}** | {v['comparisons']} | {v.get('detail', '')} |" for v in verdicts]
    md = "\n".join(lines) + "\n"
    write_text_atomically(out / "claims.md", md)
    return md
