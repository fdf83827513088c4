"""Refuse an analysis until every planned trial has finished (a pre-registered plan's analysis waits for its trials).

``python -m ebeac.analysis.planned TRIAL_DIR...`` exits 0 when every named trial directory holds a finished run,
else exits 1 naming those that do not. The ``results/v1-*/make.sh`` scripts call it before any analysis.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

from ebeac.analysis.runs import finished, load_run


def unfinished(trials: Sequence[Path]) -> list[Path]:
    """The trials that have no metrics yet or have not reached their budget, in the order given."""
    return [p for p in trials if not ((p / "metrics.csv").is_file() and finished(load_run(p)))]


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args:
        sys.exit("usage: python -m ebeac.analysis.planned TRIAL_DIR...  (the plan's trials, each a run directory)")
    left = unfinished([Path(a) for a in args])
    if left:
        sys.exit(
            f"the plan's analysis waits for all {len(args)} trials; not finished yet: {', '.join(p.name for p in left)}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
