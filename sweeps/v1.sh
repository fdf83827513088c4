#!/usr/bin/env bash
# Issue 20's sweeps, in their plans' order, for a session that may be the first on a new machine (runs/ gone):
#   bash sweeps/v1.sh run    # in the background at session start: each sweep skips the trials committed finished
#                            # (committed: in its file), resumes its own unfinished ones, and starts the next sweep
#                            # only when it has finished; a failed trial stops the chain
#   bash sweeps/v1.sh save   # before the session ends: copy every trial's metrics, finished or not, into the
#                            # committed folders (results/v1-*/.../trials) to commit; analyses nothing
#   bash sweeps/v1.sh status # each sweep's trials: finished (here or committed), partial, new; runs nothing
set -euo pipefail
cd "$(dirname "$0")/.."
sweeps=(v1-main v1-main-crossq v1-diayn v1-reuse-pickandplace v1-reuse-offcentre)
case "${1:-}" in
    run)
        for sweep in "${sweeps[@]}"; do
            nice -n 19 ebeac-sweep "sweeps/$sweep.yaml"
        done ;;
    status)
        for sweep in "${sweeps[@]}"; do
            echo "== $sweep"
            ebeac-sweep "sweeps/$sweep.yaml" --dry-run 2> >(grep -v " INFO " >&2) || echo "(ebeac-sweep exit $?)"
        done ;;
    save)   # every part, even if one fails; then the exit status says whether all did
        failed=()
        for part in v1-main v1-diayn v1-reuse; do
            bash "results/$part/make.sh" --save || failed+=("$part")
        done
        if [ ${#failed[@]} -gt 0 ]; then
            echo "v1.sh save: failed for ${failed[*]}" >&2
            exit 1
        fi ;;
    *)
        echo "usage: bash sweeps/v1.sh run|save|status" >&2
        exit 2 ;;
esac
