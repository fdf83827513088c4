#!/usr/bin/env bash
# Remake results/learnability-v1 (issue 18's check, docs/plans/learnability-v1.md): one report per task (a report
# never pools runs of different envs), from the runs (runs/ kept locally) or, without them, the committed trials.
#   bash results/learnability-v1/make.sh
set -euo pipefail
out=results/learnability-v1
for task in PickAndPlace-v1 OffCentreLift-v1 PickAndPlace-v2 PickAndPlace-v3 PickAndPlace-v4; do
    runs=(runs/learnability-v1/$task-*-s0)   # v3, v4: EBE-AC and SAC (the plan's addenda)
    if [ -d "${runs[0]}" ]; then
        ebeac-report "${runs[@]}" --out "$out/$task" --save-trials --include-unfinished > /dev/null
    fi
    [ -d "$out/$task/trials" ] || continue   # a task whose runs are neither here nor committed yet
    ebeac-report "$out/$task/trials" --out "$out/$task" --include-unfinished
    ebeac-plot   "$out/$task/trials" --out "$out/$task" --include-unfinished
done
python -m ebeac.analysis.learnability "$out"/*/trials | tee "$out/learnability.md"
