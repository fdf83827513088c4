#!/usr/bin/env bash
# Remake results/v1-main (issue 20 part 1, docs/plans/v1-main.md) from the sweeps (runs/ kept locally) or, without
# them, from the committed trials:  bash results/v1-main/make.sh   (--save: only copy the trials' metrics)
set -euo pipefail
out=results/v1-main
sweeps=()   # this machine's sweep folders that hold a run yet (metrics.csv comes with the first evaluation)
for d in runs/sweeps/v1-main runs/sweeps/v1-main-crossq; do
    compgen -G "$d/*/metrics.csv" > /dev/null && sweeps+=("$d")
done
if [ ${#sweeps[@]} -gt 0 ]; then   # copy every trial's metrics here, finished or not
    ebeac-report "${sweeps[@]}" --out "$out" --trials-only --include-unfinished > /dev/null
fi
[ "${1:-}" = --save ] && exit 0   # at a session's end: keep the trials, and analyse nothing before the plan says
# The plan's analysis waits for its trials (docs/plans/v1-main.md and its addendum of 2026-12-23 19:06 UTC): SAC and
# EBE-AC(0.1) seeds 0-9 and CrossQ seeds 0-4, every one finished.
python -m ebeac.analysis.planned "$out"/trials/{sac,ebeac-eps0.1-distance+alignment+grasp}-s{0..9} \
    "$out"/trials/crossq-s{0..4}
ebeac-report "$out/trials" --out "$out" --partial-claims   # claims.md: claims 1 and 2 (SAC and EBE-AC(0.1) here)
ebeac-plot   "$out/trials" --out "$out"
E="EBE-AC(0.1) with distance,alignment,grasp"
python -m ebeac.analysis.endpoints "$out/trials" --out "$out/primary.md" --compare "$E" SAC mean_success \
    --verdict "the primary endpoint (EBE-AC(0.1) pi_s better than SAC in mean success)"
python -m ebeac.analysis.endpoints "$out/trials" --out "$out/secondary.md" \
    --compare "$E" SAC range2_train --compare "$E" SAC range3_train --compare "$E" SAC final_success \
    --compare "$E" CrossQ mean_success --compare SAC CrossQ mean_success --compare "$E" CrossQ final_success \
    --compare "$E" CrossQ range2_train --compare "$E" CrossQ range3_train
