#!/usr/bin/env bash
# Issue 20's sweeps, in their plans' order, for a session that may be the first on a new machine (runs/ gone):
#   bash sweeps/v1.sh run K  # in the background at a session's start: the first sweep (in that order) with
#                            # unfinished trials runs its next K (ebeac-sweep --max-trials K), K being as many as can
#                            # finish before the session ends (2 on the AMD EPYC: docs/plans/v1-main.md's addenda);
#                            # trials committed finished (committed: in each sweep file) are skipped
#   bash sweeps/v1.sh run    # on a machine that is kept: every sweep in turn, each to its end (a failed trial stops
#                            # the chain)
#   bash sweeps/v1.sh save   # before the session ends: copy every trial's metrics, finished or not, into the
#                            # committed folders (results/v1-*/.../trials) to commit; analyses nothing
#   bash sweeps/v1.sh status # each sweep's trials: finished (here or committed), partial, new; runs nothing
# A session now starts with `nohup bash sweeps/v1_next.sh --cores 2 END &` instead of `run 2`: the plans' rule, with
# its time checks, on both cores, and every trial that cannot finish stopped at a checkpoint before END (its header).
set -euo pipefail
cd "$(dirname "$0")/.."
sweeps=(v1-main v1-main-crossq v1-diayn v1-reuse-pickandplace v1-reuse-offcentre)
case "${1:-}" in
    run)
        if [ -n "${2:-}" ]; then
            for sweep in "${sweeps[@]}"; do
                # the dry run's last line: "N of M trials finished; F failed"
                line=$(ebeac-sweep "sweeps/$sweep.yaml" --dry-run 2> /dev/null | tail -n 1) || true
                read -r n _ m _ <<< "$line"
                if [ -z "${m:-}" ]; then   # the sweep file is refused: show why
                    ebeac-sweep "sweeps/$sweep.yaml" --dry-run > /dev/null
                    exit 2
                fi
                if [ "$n" != "$m" ]; then
                    exec nice -n 19 ebeac-sweep "sweeps/$sweep.yaml" --max-trials "$2"
                fi
            done
            echo "v1.sh: every trial of every sweep has finished"
            exit 0
        fi
        for sweep in "${sweeps[@]}"; do
            nice -n 19 ebeac-sweep "sweeps/$sweep.yaml"
        done ;;
    status)
        for sweep in "${sweeps[@]}"; do
            echo "== $sweep"
            ebeac-sweep "sweeps/$sweep.yaml" --dry-run 2>&1 | grep -v " INFO " || echo "(ebeac-sweep exit ${PIPESTATUS[0]})"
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
        echo "usage: bash sweeps/v1.sh run [K] | save | status" >&2
        exit 2 ;;
esac
