#!/usr/bin/env bash
# Remake results/diayn-l0.1 from the sweep (runs/ kept locally) and the comparison's runs (committed in
# results/paper-100k/trials): the claims tested with both DIAYN algorithms at λ = 0.1.
#   bash results/diayn-l0.1/make.sh
set -euo pipefail
out=results/diayn-l0.1
paper=results/paper-100k/trials
ebeac-report runs/sweeps/diayn-l0.1 --out "$out" --save-trials > /dev/null   # copies the finished trials' metrics
ebeac-report "$out/trials" "$paper" --out "$out" --diayn-lambda 0.1
ebeac-plot   "$out/trials" "$paper" --out "$out"
