#!/usr/bin/env bash
# Remake results/learnability-v1 (issue 18's check, docs/plans/learnability-v1.md): one report per task (a report
# never pools runs of different envs), from the runs (runs/ kept locally) or, without them, the committed trials.
#   bash results/learnability-v1/make.sh
set -euo pipefail
out=results/learnability-v1
for task in PickAndPlace-v1 OffCentreLift-v1 PickAndPlace-v2; do
    run=runs/learnability-v1/$task-ebeac-s0
    if [ -d "$run" ]; then
        ebeac-report "$run" --out "$out/$task" --save-trials --include-unfinished > /dev/null
    fi
    ebeac-report "$out/$task/trials" --out "$out/$task" --include-unfinished
    ebeac-plot   "$out/$task/trials" --out "$out/$task" --include-unfinished
done
python -m ebeac.analysis.learnability "$out"/*/trials | tee "$out/learnability.md"
