"""Pre-registered endpoints: named comparisons of two arms on one metric, each with its exact test.

``python -m ebeac.analysis.endpoints RUNS... --compare A B METRIC [--compare ...] [--out FILE.md]``

An arm is a group of :func:`ebeac.analysis.runs.group_runs`, named as the report names it: its algorithm label
(``SAC``, ``CrossQ``, ``EBE-AC(0.1)``, ``DIAYN[λ=0.1]``, ...), for an algorithm with heuristics followed by ``" with
"`` and the heuristic set (``"EBE-AC(0.1) with distance,alignment,grasp"``). METRIC is one of
:data:`ebeac.analysis.compare.METRIC_TEXT` (``mean_success``: mean headline (π_s) success over every evaluation at
or before ``--budget``; ``final_success``; ``range2_train``/``range3_train``: episodes to Range 2/3 on the training
return, fewer is better). Each row gives both arms' run counts and IQMs, the probability of improvement with its 95%
bootstrap CI, and the one-sided permutation p-value of "A better than B" (exact: every relabelling, up to 10 runs
against 10), printed to 6 decimals (every step of 1/184,756 shows, so no p above 0.05 prints as 0.0500). Runs
short of their ``total_steps`` (with ``--budget``: short of it) are left out unless ``--include-unfinished``; every
arm's seeds are listed.

``--verdict CLAIM`` adds the plans' verdict on CLAIM over the call's comparisons, taken on the unrounded p-values
(:func:`ebeac.analysis.paper.verdict`, the rule ``ebeac-report``'s claims use).

The plans in ``docs/plans/`` name their primary and secondary endpoints as such commands. Nothing here imports
torch.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ebeac.analysis.compare import METRIC_TEXT, compare, exact_p, p_text
from ebeac.analysis.paper import SIGNIFICANCE, verdict
from ebeac.analysis.runs import HEADLINE_SUCCESS, Run, find_runs, finished, group_runs, load_run


def arm_name(label: str, hset: str, env: str | None = None) -> str:
    name = label if hset == "-" else f"{label} with {hset}"
    return name if env is None else f"{name} on {env.split('/')[-1]}"


def arms_of(runs: list[Run]) -> dict[str, list[Run]]:
    """The runs grouped into arms; when they span several environments each name ends in ``" on <Task-vN>"``."""
    envs = sorted({str(r.config.get("env_id")) for r in runs})
    arms = {}
    for env in envs:
        groups = group_runs([r for r in runs if str(r.config.get("env_id")) == env])
        for (label, hset), members in groups.items():
            arms[arm_name(label, hset, env if len(envs) > 1 else None)] = members
    return arms


def holm(p_values: list[float]) -> list[float]:
    """Holm's step-down adjustment of ``p_values`` (family-wise error), in their order: the k-th smallest p is
    multiplied by ``m - k`` (k from 0), made non-decreasing in that order, and capped at 1."""
    m = len(p_values)
    order = sorted(range(m), key=lambda i: p_values[i])
    adjusted, running = [0.0] * m, 0.0
    for k, i in enumerate(order):
        running = max(running, min(1.0, (m - k) * p_values[i]))
        adjusted[i] = running
    return adjusted


def truncate(run: Run, budget: int | None) -> Run:
    """The run with only its evaluations at ``env_steps <= budget`` (and training episodes up to it)."""
    if budget is None:
        return run
    steps = run.metrics["env_steps"]
    keep = steps <= budget
    metrics = {k: v[keep] for k, v in run.metrics.items()}
    train = None
    if run.train is not None:
        s, r = run.train
        train = (s[s <= budget], r[s <= budget])
    return Run(run.dir, run.config, metrics, train)


def reached(run: Run, budget: int | None) -> bool:
    """Whether an unfinished run has evaluations up to ``budget`` (it then counts for an analysis cut there)."""
    steps = run.metrics.get("env_steps")
    return budget is not None and steps is not None and steps.size > 0 and float(np.nanmax(steps)) >= budget


def endpoint_rows(arms: dict[str, list[Run]], comparisons: list[tuple[str, str, str]]) -> list[dict]:
    """One row per (A, B, metric); ``ValueError`` naming the arms present when one is missing."""
    rows = []
    for a, b, metric in comparisons:
        for name in (a, b):
            if name not in arms:
                raise ValueError(f"no runs of arm {name!r}; arms present: {', '.join(sorted(arms)) or 'none'}")
        if metric not in METRIC_TEXT:
            raise ValueError(f"unknown metric {metric!r}; valid: {', '.join(METRIC_TEXT)}")
        if metric in ("mean_success", "final_success"):  # else a run without it would count as NaN, silently
            for run in arms[a] + arms[b]:
                if HEADLINE_SUCCESS not in run.metrics:
                    raise ValueError(f"{run.dir}: its metrics.csv has no {HEADLINE_SUCCESS} column, which {metric} "
                                     "reads")  # fmt: skip
        row = compare(arms[a], arms[b], metric)
        rows.append({"a": a, "b": b, "n_a": len(arms[a]), "n_b": len(arms[b]), **row})
    return rows


def verdict_text(claim: str, rows: list[dict]) -> str:
    a = sum(exact_p(r["p_value_a_better"]) <= SIGNIFICANCE for r in rows)
    b = sum(exact_p(r["p_value_b_better"]) <= SIGNIFICANCE for r in rows)
    return (f"Verdict on {claim}: **{verdict(rows)}** ({a} of {len(rows)} comparisons have p (A better) <= "
            f"{SIGNIFICANCE}, {b} have p (B better) <= {SIGNIFICANCE}; supported: all A better; contradicted: not "
            "that, and any B better; else not established).")  # fmt: skip


def markdown(rows: list[dict], arms: dict[str, list[Run]], with_holm: bool = False) -> str:
    head = "| A | B | metric | runs A / B | A | B | P(A better) [95% CI] | p (A better) | p (B better) |"
    adjusted = holm([r["p_value_a_better"].exact for r in rows]) if with_holm else []
    if with_holm:
        head += " Holm p (A better) |"
    lines = [head, "|" + "---|" * (10 if with_holm else 9)]
    for i, r in enumerate(rows):
        line = (f"| {r['a']} | {r['b']} | {r['metric']} | {r['n_a']} / {r['n_b']} | {r['a_value']} | "
                f"{r['b_value']} | {r['p_a_better_ci95']} | {p_text(r['p_value_a_better'])} | "
                f"{p_text(r['p_value_b_better'])} |")  # fmt: skip
        lines.append(line + (f" {p_text(adjusted[i])} |" if with_holm else ""))
    if with_holm:
        lines += ["", f"Holm: adjusted over the {len(rows)} comparisons of this table (family-wise error)."]
    lines += ["", "Runs:"]
    for name, runs in sorted(arms.items()):
        seeds = sorted(int(r.config.get("seed", -1)) for r in runs)
        lines.append(f"- {name}: {len(runs)} runs, seeds {seeds}")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m ebeac.analysis.endpoints", description=__doc__.split("\n")[0])
    p.add_argument("runs", nargs="+", help="run directories, or folders holding them")
    p.add_argument("--compare", nargs=3, action="append", metavar=("A", "B", "METRIC"), required=True,
                   help="a comparison: arm A better than arm B on METRIC (repeat for each endpoint)")  # fmt: skip
    p.add_argument("--budget", type=int, default=None, help="only evaluations/episodes at env_steps <= BUDGET")
    p.add_argument("--include-unfinished", action="store_true", help="also use runs short of their total_steps")
    p.add_argument("--out", default=None, help="also write the table to this .md file")
    p.add_argument("--holm", action="store_true", help="add Holm-adjusted p-values over this call's comparisons")
    p.add_argument("--verdict", default=None, metavar="CLAIM",
                   help="add the verdict on CLAIM over this call's comparisons: supported if every p (A better) <= "
                   "0.05, else contradicted if any p (B better) <= 0.05, else not established")  # fmt: skip
    a = p.parse_args(argv)
    try:
        runs = [load_run(d) for d in find_runs(a.runs)]
        # with --budget every run must reach it (a shorter run, finished or not, would be compared over less)
        whole = (lambda r: reached(r, a.budget)) if a.budget is not None else finished
        kept = [r for r in runs if a.include_unfinished or whole(r)]
        arms = arms_of([truncate(r, a.budget) for r in kept])
        rows = endpoint_rows(arms, [tuple(c) for c in a.compare])
    except (FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyError as exc:  # a metrics.csv without a column the metric needs
        print(f"error: a run's metrics.csv has no column {exc}; is every run from ebeac-train?", file=sys.stderr)
        return 2
    md = markdown(rows, {k: v for k, v in arms.items() if any(k in (r["a"], r["b"]) for r in rows)}, a.holm)
    if a.verdict:
        md += "\n" + verdict_text(a.verdict, rows) + "\n"
    left = len(runs) - len(kept)
    if left:
        short = f"short of --budget {a.budget}" if a.budget is not None else "unfinished"
        md += f"\n{left} runs {short} left out (--include-unfinished uses them).\n"
    print(md, end="")
    if a.out:
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(md, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
