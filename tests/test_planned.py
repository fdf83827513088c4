"""`python -m ebeac.analysis.planned`: an analysis waits until every planned trial has finished."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from ebeac.analysis.planned import main, unfinished

FINISHED = Path(__file__).resolve().parents[1] / "results/v1-main/trials/sac-s0"  # a committed, finished 300k trial


def test_finished_trial_passes_and_missing_or_partial_ones_are_named(tmp_path):
    partial = tmp_path / "sac-s9"
    shutil.copytree(FINISHED, partial)
    lines = (partial / "metrics.csv").read_text().splitlines()
    (partial / "metrics.csv").write_text("\n".join(lines[:5]) + "\n")  # evaluated to 40k of 300k only
    missing = tmp_path / "sac-s8"
    assert unfinished([FINISHED]) == []
    assert unfinished([FINISHED, partial, missing]) == [partial, missing]
    assert main([str(FINISHED)]) == 0
    with pytest.raises(SystemExit, match=r"all 3 trials; not finished yet: sac-s9, sac-s8$"):
        main([str(FINISHED), str(partial), str(missing)])
    with pytest.raises(SystemExit, match="usage"):
        main([])
