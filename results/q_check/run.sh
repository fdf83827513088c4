#!/usr/bin/env bash
# Critic check (ebeac-eval --q-check, 10 episodes) of the given runs' final checkpoints (runs/ kept locally);
# without arguments, the 100k-step comparison's SAC and EBE-AC runs:
#   bash results/q_check/run.sh > results/q_check/paper-100k.txt
#   bash results/q_check/run.sh runs/sweeps/ablation-100k/ebeac-eps0.1-{all,alignment+grasp+com+reachability+plan,distance+alignment+com+reachability+plan}-s0 > results/q_check/ablation-100k.txt
set -euo pipefail
runs=("$@")
if [ ${#runs[@]} -eq 0 ]; then
    runs=(runs/sweeps/paper-100k/sac-s{0,1,2} runs/sweeps/paper-100k/ebeac-eps0.1-distance+alignment+grasp-s{0,1,2})
fi
for run in "${runs[@]}"; do
    echo "== $run"
    ebeac-eval "$run" --episodes 10 --q-check
done
