#!/usr/bin/env bash
# Remake results/ablation-100k from the sweep (runs/ kept locally) and the comparison's SAC and EBE-AC(0.1) runs
# (the default heuristic set, committed in results/paper-100k/trials):  bash results/ablation-100k/make.sh
set -euo pipefail
out=results/ablation-100k
paper=results/paper-100k/trials
ebeac-report runs/sweeps/ablation-100k --out "$out" --save-trials > /dev/null   # copies the finished trials' metrics
ebeac-report "$out/trials" "$paper"/sac-s? "$paper"/ebeac-eps0.1-* --out "$out"
ebeac-plot   "$out/trials" "$paper"/sac-s? "$paper"/ebeac-eps0.1-* --out "$out"
