#!/usr/bin/env bash
# Remake results/v1-reuse (issue 20 part 3, docs/plans/v1-reuse.md) from the sweeps (runs/ kept locally) or, without
# them, from the committed trials:  bash results/v1-reuse/make.sh   (--save: only copy the trials' metrics)
set -euo pipefail
D="distance,alignment,grasp"
failed=0
for task in pickandplace offcentre; do
    out=results/v1-reuse/$task
    if compgen -G "runs/sweeps/v1-reuse-$task/*/metrics.csv" > /dev/null; then   # a run there yet
        ebeac-report runs/sweeps/v1-reuse-$task --out "$out" --trials-only --include-unfinished > /dev/null \
            || failed=1   # the other task's trials are still saved; the script then fails
    fi
    [ "${1:-}" = --save ] && continue   # at a session's end: keep the trials, and analyse nothing before the plan says
    # The plan's analysis waits for its trials (docs/plans/v1-reuse.md): every arm's seeds 0-4, every one finished.
    need=("$out"/trials/{sac,ebeac-eps0.1-distance+alignment+grasp}-s{0..4})
    if [ $task = offcentre ]; then need+=("$out"/trials/ebeac-eps0.1-distance+alignment+grasp+com-s{0..4}); fi
    python -m ebeac.analysis.planned "${need[@]}"
    ebeac-report "$out/trials" --out "$out"
    ebeac-plot   "$out/trials" --out "$out"
    python -m ebeac.analysis.endpoints "$out/trials" --out "$out/primary.md" \
        --compare "EBE-AC(0.1) with $D" SAC mean_success \
        --verdict "the heuristics help on this task (supported: help; contradicted: hurt)"
    args=(--compare "EBE-AC(0.1) with $D" SAC final_success --compare "EBE-AC(0.1) with $D" SAC range2_train
          --compare "EBE-AC(0.1) with $D" SAC range3_train)
    if [ $task = offcentre ]; then
        args+=(--compare "EBE-AC(0.1) with $D,com" "EBE-AC(0.1) with $D" mean_success
               --compare "EBE-AC(0.1) with $D,com" SAC mean_success)
    fi
    python -m ebeac.analysis.endpoints "$out/trials" --out "$out/secondary.md" "${args[@]}"
done
[ $failed = 0 ] || exit 1
[ "${1:-}" = --save ] && exit 0
python -m ebeac.analysis.endpoints results/v1-reuse/*/trials --holm --out results/v1-reuse/primary-holm.md \
    --compare "EBE-AC(0.1) with $D on PickAndPlace-v4" "SAC on PickAndPlace-v4" mean_success \
    --compare "EBE-AC(0.1) with $D on OffCentreLift-v1" "SAC on OffCentreLift-v1" mean_success \
    --verdict "the paper's reuse claim (supported: both tasks help, on the unadjusted p)"
