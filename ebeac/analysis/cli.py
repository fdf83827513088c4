"""``ebeac-plot`` and ``ebeac-report``: figures and tables across seeds from run directories.

Both take run directories, sweep directories or any folder holding them (searched recursively for
``config.json`` + ``metrics.csv``); runs whose metrics stop short of their ``total_steps`` (in progress,
or killed) are skipped unless ``--include-unfinished``. Runs are grouped by algorithm label (``SAC``, ``DIAYN``,
``EBE-AC(ε)``, ``EBE-AC(ε)+DIAYN``) and heuristic set; each group aggregates its seeds by the
interquartile mean with 95% percentile-bootstrap bands (:mod:`ebeac.analysis.stats`).

* ``ebeac-plot RUNS... --out DIR`` writes ``fig2.png`` (Figure 2 style: evaluation return and success
  rate of the headline policy against training episodes), ``fig3.png`` (Figure 3 style: w_s, w_z and
  w_z − w_s against episodes) and ``curves.csv``.
* ``ebeac-report RUNS... --out DIR`` writes ``table.md`` and ``table.csv``: per group, the final success
  (IQM, 95% CI), the final return, and the episodes to reach Range 2 (evaluation return > 0: the cube is
  grasped) and Range 3 (return > 100: the cube reaches the target), the paper's reward ranges. When the runs
  hold the paper's algorithms it also writes ``claims.md``/``claims.csv``: the paper's three claims tested
  pairwise (:func:`claim_rows`); and when an EBE-AC label has runs with several heuristic sets, ``ablation.md``
  with ``ablation.csv`` and ``ablation_families.csv`` (:func:`ablation_rows`), which ``ebeac-plot`` draws as
  ``ablation.png``, and ``families.md``/``families.csv`` (:mod:`ebeac.analysis.families`: each family's effect by
  OLS and Shapley values, every ablation run pooled per env id). Every report writes the performance profiles
  (``profiles.csv``/``.md``, drawn by ``ebeac-plot`` as ``profiles.png``) and the probability of improvement of
  every pair of arms (``improvement.csv``/``.md``): :mod:`ebeac.analysis.profiles`.

Curves are linearly interpolated onto a common episode grid that every run of the group covers. Both commands
print ``wrote PATH`` on stdout for each file they write (``ebeac-report`` after its tables).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ebeac.analysis import output
from ebeac.analysis.ablation import write_ablation
from ebeac.analysis.families import write_families
from ebeac.analysis.figures import plot
from ebeac.analysis.machines import write_machines
from ebeac.analysis.output import replace_atomically, write_csv
from ebeac.analysis.paper import require_training_returns, write_claims
from ebeac.analysis.profiles import write_improvement, write_profiles
from ebeac.analysis.runs import EPISODES_FILE, find_runs, finished, group_runs, load_run
from ebeac.analysis.tables import table_rows, write_table
from ebeac.errors import OneLineParser
from ebeac.machine import MACHINES_FILE


def _load(paths, include_unfinished: bool = False, prog: str = "ebeac-report") -> dict:
    runs = [load_run(d) for d in find_runs(paths)]
    if not runs:
        raise FileNotFoundError(f"no run directories (config.json + metrics.csv) under {', '.join(map(str, paths))}")
    if not include_unfinished:
        left = [r for r in runs if not finished(r)]
        if left:
            names = ", ".join(Path(r.dir).name for r in left)
            print(f"{prog}: skipping {len(left)} unfinished run(s) (--include-unfinished keeps them): {names}",
                  file=sys.stderr)  # fmt: skip
            runs = [r for r in runs if finished(r)]
        if not runs:
            raise FileNotFoundError("every run found is unfinished (--include-unfinished reports them anyway)")
    return group_runs(runs)


def _main(argv, prog: str, action, configure=None, check=None) -> int:
    parser = OneLineParser(prog=prog, description=__doc__.splitlines()[0])
    if configure is not None:
        configure(parser)
    parser.add_argument("runs", nargs="+", help="run directories, sweep directories, or folders holding them")
    parser.add_argument("--out", default="report", help="output folder (default: report)")
    parser.add_argument(
        "--save-trials",
        action="store_true",
        help="also copy each run's metrics (config.json, metrics.csv, trial.json, machines.csv, and episodes.csv: "
        "every training episode's return) to OUT/trials/NAME: small files to commit, from which the report can be "
        "made again",
    )
    parser.add_argument(
        "--include-unfinished",
        action="store_true",
        help="also use runs whose metrics stop short of their total_steps (in progress or killed); by default they "
        "are skipped, so that every figure compares whole runs",
    )
    parser.add_argument(
        "--trials-only",
        action="store_true",
        help="only copy the runs' metrics to OUT/trials (as --save-trials), writing no table or figure: with "
        "--include-unfinished, how a session keeps its trials, finished or not, before the analysis is due",
    )
    args = parser.parse_args(argv)
    out = Path(args.out)
    try:
        if out.exists() and not out.is_dir():
            raise ValueError(f"--out {out} is a file; give a folder")
        groups = _load(args.runs, args.include_unfinished, prog)
        if not args.trials_only and not any(r.metrics.get("env_steps", np.zeros(0)).size for g in groups.values()
                                            for r in g):  # fmt: skip
            raise ValueError("no run has an evaluation row yet (metrics.csv holds only its header): nothing to show")
        if check is not None and not args.trials_only:
            check(groups, args)  # bad input is refused before anything is written
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ValueError(
                f"--out {out}: cannot create it ({exc.strerror}); give a folder that can be written"
            ) from None
    except (FileNotFoundError, KeyError, ValueError) as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    output._written = written = []
    try:
        if args.save_trials or args.trials_only:
            save_trials(groups, Path(args.out) / "trials")
        if not args.trials_only:
            action(groups, Path(args.out), args)
    finally:
        output._written = None
    for path in written:
        print(f"wrote {path}")
    return 0


def save_trials(groups, folder: Path) -> None:
    """Copy every run's small metric files to ``folder/<run name>``, each written whole (:func:`replace_atomically`).
    A copy there is never replaced by a run that is unfinished while it is finished, or less far on (a machine's
    stale ``runs/``, a trial started again from step 0): that run is left out, with a line on stderr."""
    for runs in groups.values():
        for run in runs:
            src, dst = Path(run.dir), folder / Path(run.dir).name
            if src.resolve() == dst.resolve():
                continue
            kept = _kept_instead(run, dst)
            if kept:
                print(f"kept {dst}: {kept}", file=sys.stderr)
                continue
            for name in ("config.json", "metrics.csv", "trial.json", MACHINES_FILE):
                if (src / name).is_file():
                    data = (src / name).read_bytes()
                    replace_atomically(dst / name, lambda tmp, data=data: tmp.write_bytes(data))
            if run.train is not None:
                steps, returns = run.train
                rows = ((int(s), f"{r:.6g}") for s, r in zip(steps, returns, strict=True))
                write_csv(dst / EPISODES_FILE, ["env_steps", "return"], rows)


def _kept_instead(run, dst: Path) -> str:
    """Why the copy at ``dst`` must not be replaced by ``run`` (it is finished and the run is not, or it is further
    on), or '' if it may be."""
    try:
        copy = load_run(dst)
    except (OSError, ValueError, KeyError):
        return ""  # nothing readable there

    def last(r) -> float:
        steps = r.metrics.get("env_steps")
        return float(np.nanmax(steps)) if steps is not None and steps.size else 0.0

    if finished(copy) and not finished(run):
        return f"it is finished, and {run.dir} is not"
    if last(copy) > last(run):
        return f"it is further on ({last(copy):.0f} env steps) than {run.dir} ({last(run):.0f})"
    return ""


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
        parser.add_argument(
            "--partial-claims",
            action="store_true",
            help="write claims.md even when only some of the paper's four algorithms are present, each claim over "
            "the comparisons its present arms give (default: only with all four)",
        )

    def action(groups, out, args):
        print(write_table(table_rows(groups), out), end="")
        claims = write_claims(groups, out, args.diayn_lambda, args.partial_claims)
        extras = (claims, write_ablation(groups, out), write_families(groups, out))
        extras += (write_profiles(groups, out), write_improvement(groups, out), write_machines(groups, out))
        for extra in extras:
            if extra:
                print("\n" + extra, end="")

    def check(groups, args):
        if args.partial_claims:
            require_training_returns(groups, args.diayn_lambda)

    return _main(argv, "ebeac-report", action, configure, check)
