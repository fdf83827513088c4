#!/usr/bin/env bash
# The speed figures of README/RESULTS, measured one after another on an otherwise idle machine.
#   bash benchmarks/idle_suite.sh [NAME ...]   # all (~10 minutes here) or the named ones; outputs in
#                                              # results/NAME_idle.txt (JSON on each last line)
set -euo pipefail
only=("$@")
cd "$(dirname "$0")/.."
out=results
mkdir -p "$out"
run() {  # name, command...: stdout to results/NAME_idle.txt (written whole, then renamed)
    local name=$1; shift
    if [ ${#only[@]} -gt 0 ] && [[ ! " ${only[*]} " == *" $name "* ]]; then return 0; fi
    echo "== $name: $*" >&2
    "$@" > "$out/.${name}_idle.txt.tmp"
    mv "$out/.${name}_idle.txt.tmp" "$out/${name}_idle.txt"
    tail -n 1 "$out/${name}_idle.txt" >&2
}
run learner_throughput python benchmarks/learner_throughput.py --threads 1,2 --precision highest,medium \
    --updates 200 --rounds 3 --max-seconds 10
run compile_throughput python benchmarks/compile_throughput.py --updates 100 --rounds 3
run collector_throughput python benchmarks/collector_throughput.py --steps 3000
run train_throughput_collectors python benchmarks/train_throughput.py --utd 0.5 --precision medium \
    --modes sequential,overlap,collectors1,collectors2 --steps 800 --rounds 1
