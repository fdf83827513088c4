#!/usr/bin/env bash
# Remake results/paper-100k-5seeds: the comparison's seeds 0-2 (committed in results/paper-100k/trials) with its
# seeds 3-4 (runs/ kept locally; their metrics are copied to results/paper-100k-5seeds/trials):
#   bash results/paper-100k-5seeds/make.sh
set -euo pipefail
out=results/paper-100k-5seeds
shopt -s nullglob
new=(runs/sweeps/paper-100k/*-s[34])
if [ ${#new[@]} -gt 0 ]; then
  ebeac-report "${new[@]}" --out "$out" --save-trials > /dev/null   # copies the finished seed-3/4 trials' metrics
fi
ebeac-report results/paper-100k/trials "$out/trials" --out "$out"
ebeac-plot   results/paper-100k/trials "$out/trials" --out "$out"
