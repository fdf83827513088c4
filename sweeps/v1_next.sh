#!/usr/bin/env bash
# Issue 20's rule for a core that frees before a session ends (docs/plans/v1-main.md, addendum 2026-12-21 22:06;
# docs/plans/v1-diayn.md, addenda 2026-12-21; docs/plans/v1-reuse.md, addendum 2026-12-24): start the next unfinished
# part-1 trial (v1-main.yaml seed-major, SAC before EBE-AC(0.1) within a seed, then v1-main-crossq.yaml's CrossQ
# seeds; addendum 2026-12-21 17:12) if it can finish by END, else part 2's next unfinished trial (seed-major, DIAYN
# before EBE-AC(0.2)+DIAYN), else, when part 2 has none left, part 3's next unfinished trial if it can finish by END
# (v1-reuse-pickandplace.yaml seed-major, SAC before EBE-AC(0.1); then v1-reuse-offcentre.yaml seed-major, SAC,
# EBE-AC(0.1) with the default set, then with com). A trial that is finished (here in runs/, or committed) or running
# is skipped; the next part-1 (or part-3) trial that cannot finish ends that part's turn, never skipping to a later
# trial of it. Last (addendum 2026-12-24 04:43 UTC), when none of that starts a trial and at least STOP_LEAD + 10
# minutes are left: part 1's next unfinished trial all the same (else part 3's), which `--stop-all` stops at a
# checkpoint before END (RUN_DIR/stop-at-checkpoint: the resumed trial is exactly the uninterrupted one).
#   bash sweeps/v1_next.sh END          # END: the session's end, HH:MM (UTC, today) or seconds since the epoch
#   bash sweeps/v1_next.sh --core TRIAL_DIR END   # wait until TRIAL_DIR has finished, then give its core one trial
#                                       # after another by the rule, until STOP_LEAD minutes before END
#   bash sweeps/v1_next.sh --stop-all END   # from STOP_LEAD minutes before END, ask every v1 trial in training
#                                       # that cannot finish by END to stop at its next checkpoint (one segment:
#                                       # about 4 minutes); start it once a session
#   bash sweeps/v1_next.sh --cores K END    # a whole session in one command (in the background, at its start): K
#                                       # cores, each one trial after another by the rule, and --stop-all
# A partly run trial needs its minutes scaled to the steps it has left (its metrics.csv's last env_steps; addendum
# 2026-12-24 04:47 UTC).
# V1_DRY_RUN=1 prints the command instead of running it (and why, on stderr), at once: with --cores the first core's
# choice, with --core the choice it would make once TRIAL_DIR has ended, with --stop-all the stop requests it would
# make if its time were now. Else why goes to logs/chain.log.
# Minutes a trial needs, one core at nice 19 on the AMD EPYC: measured with nothing heavy beside it SAC 63-70 and
# EBE-AC(0.1) 92-108 (RESULTS.md, "Compute so far (v1)"), so 75 and 110 with a margin; CrossQ is not measured on v1
# (a guess between the two: 110). V1_SAC_MIN, V1_EBEAC_MIN and V1_CROSSQ_MIN override them. Part 3 from its
# learnability runs (RESULTS.md, the same section: Pick-and-Place-v4 at 300k about 75 and 100, OffCentreLift at 200k
# about 65 and 90) with a margin: V1_PP_SAC_MIN 85, V1_PP_EBEAC_MIN 115, V1_OC_SAC_MIN 75, V1_OC_EBEAC_MIN 100 (both
# of its EBE-AC arms). V1_STOP_LEAD_MIN: STOP_LEAD, 10 (V1_STOP_LEAD_S sets it in seconds, for tests).
set -uo pipefail
self=$(realpath "$0")
cd "$(dirname "$self")/.."
SAC_MIN=${V1_SAC_MIN:-75}
EBEAC_MIN=${V1_EBEAC_MIN:-110}
CROSSQ_MIN=${V1_CROSSQ_MIN:-110}
PP_SAC_MIN=${V1_PP_SAC_MIN:-85}
PP_EBEAC_MIN=${V1_PP_EBEAC_MIN:-115}
OC_SAC_MIN=${V1_OC_SAC_MIN:-75}
OC_EBEAC_MIN=${V1_OC_EBEAC_MIN:-100}
STOP_LEAD=${V1_STOP_LEAD_MIN:-10}
LEAD_S=${V1_STOP_LEAD_S:-$((STOP_LEAD * 60))}
DEFAULT_SET=distance,alignment,grasp
command -v python3 > /dev/null || { echo "v1_next.sh: needs python3 on PATH" >&2; exit 2; }
mkdir -p logs

epoch() {  # HH:MM (UTC: the next such time, today or tomorrow) or epoch seconds -> epoch seconds; else fails
    local t
    case "$1" in
        [0-9][0-9]:[0-9][0-9])
            t=$(date -u -d "$(date -u +%F) $1" +%s 2> /dev/null) || return 1
            [ "$t" -lt "$(date +%s)" ] && t=$((t + 86400))
            echo "$t" ;;
        *[!0-9]* | "") return 1 ;;
        *) echo "$1" ;;
    esac
}

say() {  # to logs/chain.log (dry run: to stderr)
    if [ -n "${V1_DRY_RUN:-}" ]; then echo "$*" >&2; else echo "$(date -u +%H:%M:%S) $*" >> logs/chain.log; fi
}

status() {  # a trial.json's status, or nothing (its only unescaped "status" key: ebeac.files.write_json's JSON)
    [ -f "$1" ] || return 0
    grep -m1 -o '"status": "[a-z_]*"' "$1" 2> /dev/null | sed 's/^"status": "//; s/"$//'
}

running() {  # REGEX: is a process of this checkout (its working directory) running a command line that matches?
    python3 - "$1" "$PWD" << 'PY'
import os, re, sys
pattern, root = re.compile(sys.argv[1]), os.path.realpath(sys.argv[2])
for pid in filter(str.isdigit, os.listdir("/proc")):
    try:
        cmd = open(f"/proc/{pid}/cmdline", "rb").read().replace(b"\0", b" ").decode()
        if pattern.search(cmd) and os.path.realpath(f"/proc/{pid}/cwd") == root:
            sys.exit(0)
    except OSError:
        pass
sys.exit(1)
PY
}

done_or_running() {  # SWEEP NAME ALGO SEED COMMITTED_DIR [HEURISTIC_SET]
    local sweep=$1 name=$2 algo=$3 seed=$4 committed=$5 hset=${6:-} here
    here=$(status "runs/sweeps/$sweep/$name/trial.json")
    [ "$here" = finished ] && return 0
    [ "$(status "$committed/$name/trial.json")" = finished ] && return 0
    running "bin/ebeac-sweep sweeps/$sweep\.yaml --algos $algo ${hset:+--heuristics $hset }--seeds $seed " && return 0
    # a trial of a sweep started without --algos (the session's `bash sweeps/v1.sh run 2`)
    [ "$here" = running ] && running "bin/ebeac-sweep sweeps/$sweep\.yaml --max-trials" && return 0
    claimed "$sweep" "$name" && return 0
    return 1
}

minutes() {  # NEED SWEEP NAME: NEED scaled to the steps a partly run trial has left (its metrics.csv, config.json)
    python3 - "$1" "runs/sweeps/$2/$3" << 'PY'
import csv, json, math, sys
need, folder = int(sys.argv[1]), sys.argv[2]
try:
    total = json.load(open(f"{folder}/config.json"))["total_steps"]
    rows = list(csv.DictReader(open(f"{folder}/metrics.csv")))
    done = int(float(rows[-1]["env_steps"])) if rows else 0
    print(max(1, math.ceil(need * (total - done) / total)))
except Exception:  # no run yet, or unreadable files: the whole trial's minutes
    print(need)
PY
}

need_of() {  # NEED SWEEP NAME: minutes() if it prints a whole number, else NEED
    local m
    m=$(minutes "$@" 2> /dev/null)
    [[ $m =~ ^[0-9]+$ ]] && echo "$m" || echo "$1"
}

training() {  # DIR: does a process hold DIR/.lock open (a trainer of this trial: ebeac.run.rundir's flock)?
    python3 - "$1/.lock" << 'PY'
import os, sys
target = os.path.realpath(sys.argv[1])
for pid in filter(str.isdigit, os.listdir("/proc")):
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:
        continue
    for fd in fds:
        try:
            if os.readlink(f"/proc/{pid}/fd/{fd}") == target:
                sys.exit(0)
        except OSError:
            pass
sys.exit(1)
PY
}

arm_min() {  # SWEEP NAME: the minutes the rule takes that trial's arm to need
    case "$1:$2" in
        v1-main:sac-*) echo "$SAC_MIN" ;;
        v1-main-crossq:*) echo "$CROSSQ_MIN" ;;
        v1-reuse-pickandplace:sac-*) echo "$PP_SAC_MIN" ;;
        v1-reuse-pickandplace:*) echo "$PP_EBEAC_MIN" ;;
        v1-reuse-offcentre:sac-*) echo "$OC_SAC_MIN" ;;
        v1-reuse-offcentre:*) echo "$OC_EBEAC_MIN" ;;
        v1-diayn:*) echo 50 ;;   # part 2 (100k): DIAYN 25-35 min, EBE-AC(0.2)+DIAYN about 45 (RESULTS.md)
        *) echo "$EBEAC_MIN" ;;
    esac
}

claimed() {  # SWEEP NAME: did a core of this checkout choose this trial in the last 120 s (logs/v1_claims)?
    [ -f logs/v1_claims ] || return 1
    awk -v t="$(($(date +%s) - 120))" -v n="$1/$2" '$1 >= t && $2 == n { found = 1 } END { exit !found }' logs/v1_claims
}

start() {  # SWEEP NAME ALGO SEED [HEURISTIC_SET]
    local cmd=(nice -n 19 ebeac-sweep "sweeps/$1.yaml" --algos "$3")
    [ -n "${5:-}" ] && cmd+=(--heuristics "$5")
    cmd+=(--seeds "$4" --max-trials 1)
    if [ -n "${V1_DRY_RUN:-}" ]; then
        echo "${cmd[*]}"
        exit 0
    fi
    echo "$(date +%s) $1/$2" >> logs/v1_claims   # the other core skips it while this one starts it
    rm -f "runs/sweeps/$1/$2/stop-at-checkpoint"   # a request left from a session that ended before the checkpoint
    exec 9>&-                                      # the choice is made: let the other core choose
    exec "${cmd[@]}"
}

next() {  # END_EPOCH
    local end=$1 s pair name rest need algo sweep anyway=()
    if [ $(($(date +%s) + LEAD_S)) -ge "$end" ]; then  # --stop-all's time: nothing starts
        say "less than $STOP_LEAD min before $(date -u -d "@$end" +%H:%M): no trial starts"
        [ -n "${V1_DRY_RUN:-}" ] && echo "nothing"
        exit 3
    fi
    if [ -z "${V1_DRY_RUN:-}" ]; then  # one core chooses at a time (released by start(), or on exit)
        exec 9>> logs/.v1_next.lock
        flock 9
    fi
    for entry in $(for s in 0 1 2 3 4 5 6 7 8 9; do
                       echo "v1-main:sac:$SAC_MIN:sac-s$s:$s v1-main:ebeac:0.1:$EBEAC_MIN:ebeac-eps0.1-distance+alignment+grasp-s$s:$s"
                   done; for s in 0 1 2 3 4; do echo "v1-main-crossq:crossq:$CROSSQ_MIN:crossq-s$s:$s"; done); do
        IFS=: read -r sweep rest <<< "$entry"
        s=${rest##*:}; rest=${rest%:*}; name=${rest##*:}; rest=${rest%:*}; need=${rest##*:}; algo=${rest%:*}
        done_or_running "$sweep" "$name" "$algo" "$s" results/v1-main/trials && continue
        need=$(need_of "$need" "$sweep" "$name")
        if [ $(($(date +%s) + need * 60)) -le "$end" ]; then
            say "part 1: $name can finish by $(date -u -d "@$end" +%H:%M) ($need min); starting it"
            start "$sweep" "$name" "$algo" "$s"
        fi
        say "part 1: $name cannot finish by $(date -u -d "@$end" +%H:%M) ($need min); part 2"
        anyway=("part 1: $name" "$sweep" "$name" "$algo" "$s")
        break
    done
    for s in 0 1 2 3 4; do
        for pair in "diayn:diayn-s$s" "ebeac-diayn:0.2:ebeac-diayn-eps0.2-distance+alignment+grasp-s$s"; do
            name=${pair##*:}; algo=${pair%:*}
            done_or_running v1-diayn "$name" "$algo" "$s" results/v1-diayn/trials && continue
            say "part 2: starting $name"
            start v1-diayn "$name" "$algo" "$s"
        done
    done
    # part 3: the plan's order; "-" is no heuristic set (SAC)
    for entry in $(for s in 0 1 2 3 4; do
                       echo "v1-reuse-pickandplace|sac|-|$PP_SAC_MIN|sac-s$s|$s"
                       echo "v1-reuse-pickandplace|ebeac:0.1|$DEFAULT_SET|$PP_EBEAC_MIN|ebeac-eps0.1-distance+alignment+grasp-s$s|$s"
                   done; for s in 0 1 2 3 4; do
                       echo "v1-reuse-offcentre|sac|-|$OC_SAC_MIN|sac-s$s|$s"
                       echo "v1-reuse-offcentre|ebeac:0.1|$DEFAULT_SET|$OC_EBEAC_MIN|ebeac-eps0.1-distance+alignment+grasp-s$s|$s"
                       echo "v1-reuse-offcentre|ebeac:0.1|$DEFAULT_SET,com|$OC_EBEAC_MIN|ebeac-eps0.1-distance+alignment+grasp+com-s$s|$s"
                   done); do
        IFS='|' read -r sweep algo hset need name s <<< "$entry"
        [ "$hset" = - ] && hset=
        done_or_running "$sweep" "$name" "$algo" "$s" "results/v1-reuse/${sweep#v1-reuse-}/trials" "$hset" && continue
        need=$(need_of "$need" "$sweep" "$name")
        if [ $(($(date +%s) + need * 60)) -le "$end" ]; then
            say "part 3: $sweep $name can finish by $(date -u -d "@$end" +%H:%M) ($need min); starting it"
            start "$sweep" "$name" "$algo" "$s" "$hset"
        fi
        say "part 3: $sweep $name cannot finish by $(date -u -d "@$end" +%H:%M) ($need min)"
        [ ${#anyway[@]} -eq 0 ] && anyway=("part 3: $sweep $name" "$sweep" "$name" "$algo" "$s" "$hset")
        break
    done
    if [ ${#anyway[@]} -gt 0 ] && [ $(($(date +%s) + LEAD_S + 600)) -le "$end" ]; then
        say "${anyway[0]} starts though it cannot finish: --stop-all stops it at a checkpoint $STOP_LEAD min before $(date -u -d "@$end" +%H:%M), and it goes on exactly next session"
        start "${anyway[@]:1}"
    fi
    say "no part-1 trial can finish, no part-2 trial is left, no part-3 trial can finish, and none can train $((STOP_LEAD + 10)) min before $(date -u -d "@$end" +%H:%M)"
    [ -n "${V1_DRY_RUN:-}" ] && echo "nothing"
    exit 3
}

stop_all() {  # END_EPOCH: from STOP_LEAD minutes before it to 2.5 minutes before, every 30 s, ask each v1 trial in
    # training (its .lock held) that cannot finish by END (its arm's minutes, scaled to the steps it had left at its
    # last checkpoint, less the time since that checkpoint) to stop at its next checkpoint
    local end=$1 wait f dir sweep name need since
    wait=$((end - LEAD_S - $(date +%s)))
    [ "$wait" -gt 0 ] && [ -z "${V1_DRY_RUN:-}" ] && sleep "$wait"   # a dry run looks once, now
    while :; do
        for f in runs/sweeps/v1-*/*/trial.json; do
            dir=$(dirname "$f")
            [ -e "$dir/stop-at-checkpoint" ] && continue
            [ "$(status "$f")" = running ] && training "$dir" || continue
            name=$(basename "$dir"); sweep=$(basename "$(dirname "$dir")")
            need=$(need_of "$(arm_min "$sweep" "$name")" "$sweep" "$name")
            since=0   # seconds it has trained since its last metrics row (written at each checkpoint)
            [ -f "$dir/metrics.csv" ] && since=$(($(date +%s) - $(stat -c %Y "$dir/metrics.csv")))
            if [ $(($(date +%s) + need * 60 - since)) -le "$end" ]; then
                continue   # it can finish: left alone
            fi
            if [ -n "${V1_DRY_RUN:-}" ]; then
                echo "touch $dir/stop-at-checkpoint"
            else
                touch "$dir/stop-at-checkpoint"
            fi
            say "$dir: asked to stop at its next checkpoint (it needs $need min, and $(date -u -d "@$end" +%H:%M) is nearer)"
        done
        [ -n "${V1_DRY_RUN:-}" ] && break
        [ $(($(date +%s) + 150)) -ge "$end" ] && break
        sleep "${V1_POLL_S:-30}"
    done
}

core() {  # END_EPOCH: one trial after another on this core, by the rule, until STOP_LEAD minutes before END
    local end=$1 rc
    for _ in 1 2 3 4 5 6 7 8; do
        [ $(($(date +%s) + LEAD_S)) -ge "$end" ] && break
        bash "$self" "$end"
        rc=$?
        [ $rc -eq 0 ] || { say "v1_next.sh $end exited $rc; this core gets nothing more"; break; }
        sleep "${V1_PAUSE_S:-20}"
    done
}

if [ "${1:-}" = --core ]; then
    [ $# -eq 3 ] || { echo "usage: bash sweeps/v1_next.sh --core TRIAL_DIR END" >&2; exit 2; }
    dir=$2
    end=$(epoch "$3") || { echo "v1_next.sh: END must be HH:MM (UTC) or epoch seconds, got '$3'" >&2; exit 2; }
    [ -f "$dir/trial.json" ] || { echo "v1_next.sh: no trial at $dir (no trial.json)" >&2; exit 2; }
    if [ -n "${V1_DRY_RUN:-}" ]; then   # what this core would start once that trial has ended
        echo "dry run: once $dir has ended, this core would start this" >&2
        bash "$self" "$end"
        exit $?
    fi
    # until it ends (finished, failed or interrupted: the core is free either way) or --stop-all's time has come
    while [ "$(status "$dir/trial.json")" = running ] && [ $(($(date +%s) + LEAD_S)) -lt "$end" ]; do
        sleep 30
    done
    say "$dir: $(status "$dir/trial.json")"
    core "$end"
    exit 0
fi
if [ "${1:-}" = --cores ]; then  # a whole session: K cores by the rule, and --stop-all
    [ $# -eq 3 ] || { echo "usage: bash sweeps/v1_next.sh --cores K END" >&2; exit 2; }
    case "$2" in ''|*[!0-9]*) k=0 ;; *) k=$((10#$2)) ;; esac
    [ "$k" -ge 1 ] || { echo "v1_next.sh: K must be a whole number >= 1, got '$2'" >&2; exit 2; }
    end=$(epoch "$3") || { echo "v1_next.sh: END must be HH:MM (UTC) or epoch seconds, got '$3'" >&2; exit 2; }
    if [ -n "${V1_DRY_RUN:-}" ]; then   # the first core's choice; the others choose once it has started
        echo "dry run: the first of $k cores would start this; the others choose once it runs" >&2
        bash "$self" "$end"
        exit $?
    fi
    say "session: $k cores until $(date -u -d "@$end" +%H:%M)"
    for f in runs/sweeps/v1-*/*/stop-at-checkpoint; do   # left by a session that ended before the checkpoint
        [ -e "$f" ] && ! training "$(dirname "$f")" && rm -f "$f" && say "$f: removed (left by an earlier session)"
    done
    for ((i = 1; i <= k; i++)); do
        core "$end" &
        sleep "${V1_STAGGER_S:-15}"   # so the next core sees this one's trial running
    done
    stop_all "$end"
    wait
    exit 0
fi
if [ "${1:-}" = --stop-all ]; then
    [ $# -eq 2 ] || { echo "usage: bash sweeps/v1_next.sh --stop-all END" >&2; exit 2; }
    end=$(epoch "$2") || { echo "v1_next.sh: END must be HH:MM (UTC) or epoch seconds, got '$2'" >&2; exit 2; }
    stop_all "$end"
    exit 0
fi
[ $# -eq 1 ] || { echo "usage: bash sweeps/v1_next.sh END  (HH:MM UTC or epoch seconds) | --core TRIAL_DIR END | --cores K END | --stop-all END" >&2; exit 2; }
end=$(epoch "$1") || { echo "v1_next.sh: END must be HH:MM (UTC) or epoch seconds, got '$1'" >&2; exit 2; }
next "$end"
