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
# The plan's analysis waits for its trials (docs/plans/v1-main.md): SAC and EBE-AC(0.1) seeds 0-9, every one
# finished, and CrossQ seeds 0-4 once any CrossQ trial is here.
need=("$out"/trials/{sac,ebeac-eps0.1-distance+alignment+grasp}-s{0..9})
if compgen -G "$out/trials/crossq-*" > /dev/null; then need+=("$out"/trials/crossq-s{0..4}); fi
python -m ebeac.analysis.planned "${need[@]}"
ebeac-report "$out/trials" --out "$out"
ebeac-plot   "$out/trials" --out "$out"
E="EBE-AC(0.1) with distance,alignment,grasp"
python -m ebeac.analysis.endpoints "$out/trials" --out "$out/primary.md" --compare "$E" SAC mean_success
args=(--compare "$E" SAC range2_train --compare "$E" SAC range3_train --compare "$E" SAC final_success)
if ls -d "$out"/trials/crossq-* > /dev/null 2>&1; then
    args+=(--compare "$E" CrossQ mean_success --compare SAC CrossQ mean_success --compare "$E" CrossQ final_success
           --compare "$E" CrossQ range2_train --compare "$E" CrossQ range3_train)
fi
python -m ebeac.analysis.endpoints "$out/trials" --out "$out/secondary.md" "${args[@]}"
