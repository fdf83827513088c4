#!/usr/bin/env bash
# Remake results/v1-diayn (issue 20 part 2, docs/plans/v1-diayn.md): the DIAYN trials, against part 1's SAC and
# EBE-AC(0.1) trials cut at 100k steps:  bash results/v1-diayn/make.sh   (after results/v1-main/make.sh)
# --save: only copy the trials' metrics (at a session's end).
set -euo pipefail
out=results/v1-diayn
main=results/v1-main/trials
if compgen -G "runs/sweeps/v1-diayn/*/metrics.csv" > /dev/null; then   # a run there yet (from its first evaluation)
    ebeac-report runs/sweeps/v1-diayn --out "$out" --trials-only --include-unfinished > /dev/null
fi
[ "${1:-}" = --save ] && exit 0   # at a session's end: keep the trials, and analyse nothing before the plan says
# The plan's analysis waits for its trials (docs/plans/v1-diayn.md, addendum of 2026-12-21 16:57): this part's 10
# and part 1's SAC and EBE-AC(0.1) seeds 0-9, every one finished (--budget would also take an unfinished run past 100k).
python -m ebeac.analysis.planned "$main"/{sac,ebeac-eps0.1-distance+alignment+grasp}-s{0..9} \
    "$out"/trials/{diayn,ebeac-diayn-eps0.2-distance+alignment+grasp}-s{0..4}
ebeac-report "$out/trials" --out "$out" --diayn-lambda 0.1
C="EBE-AC(0.2)+DIAYN[λ=0.1] with distance,alignment,grasp"
E="EBE-AC(0.1) with distance,alignment,grasp"
D="DIAYN[λ=0.1]"
trials=("$out/trials" "$main"/sac-s? "$main"/ebeac-eps0.1-*)
python -m ebeac.analysis.endpoints "${trials[@]}" --budget 100000 --out "$out/primary.md" \
    --compare "$C" SAC mean_success --compare "$C" "$D" mean_success --compare "$C" "$E" mean_success \
    --verdict "claim 3 (EBE-AC(0.2)+DIAYN does best), the primary endpoint"
python -m ebeac.analysis.endpoints "${trials[@]}" --budget 100000 --out "$out/secondary.md" \
    --compare "$C" SAC final_success --compare "$C" "$D" final_success --compare "$C" "$E" final_success \
    --compare "$C" SAC range2_train --compare "$D" SAC range2_train
