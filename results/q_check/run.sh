#!/usr/bin/env bash
# Critic check of the 100k-step comparison's SAC and EBE-AC runs (their final checkpoints, runs/ kept locally):
#   bash results/q_check/run.sh > results/q_check/paper-100k.txt
set -euo pipefail
for run in runs/sweeps/paper-100k/sac-s{0,1,2} runs/sweeps/paper-100k/ebeac-eps0.1-distance+alignment+grasp-s{0,1,2}; do
    echo "== $run"
    ebeac-eval "$run" --episodes 10 --q-check
done
