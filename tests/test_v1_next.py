"""``sweeps/v1_next.sh``: the plans' rule for a freed core (issue 20), on made-up trial states (dry run)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
E = "ebeac-eps0.1-distance+alignment+grasp"
C = "ebeac-diayn-eps0.2-distance+alignment+grasp"


@pytest.fixture
def tree(tmp_path) -> Path:
    (tmp_path / "sweeps").mkdir()
    shutil.copy(ROOT / "sweeps" / "v1_next.sh", tmp_path / "sweeps" / "v1_next.sh")
    return tmp_path


def _trial(tree: Path, folder: str, name: str, status: str) -> None:
    d = tree / folder / name
    d.mkdir(parents=True, exist_ok=True)
    (d / "trial.json").write_text(json.dumps({"status": status}))


def _next(tree: Path, minutes_left: float, *args: str) -> subprocess.CompletedProcess:
    end = str(int(time.time() + minutes_left * 60))
    return subprocess.run(["bash", "sweeps/v1_next.sh", *(args or (end,))], cwd=tree, capture_output=True, text=True,
                          env={"PATH": f"{Path(sys.executable).parent}:/usr/bin:/bin", "V1_DRY_RUN": "1"},
                          timeout=60)  # fmt: skip


def _cmd(algo_seed: str, sweep: str = "v1-main", hset: str = "") -> str:
    algo, seed = algo_seed.split()
    heuristics = f" --heuristics {hset}" if hset else ""
    return f"nice -n 19 ebeac-sweep sweeps/{sweep}.yaml --algos {algo}{heuristics} --seeds {seed} --max-trials 1\n"


def _finish(tree: Path, part1: bool = True, part2: bool = True) -> None:
    """Mark parts 1 (SAC and EBE-AC(0.1) seeds 0-9, CrossQ 0-4) and 2 (seeds 0-4) committed finished."""
    for s in range(10):
        for name in (f"sac-s{s}", f"{E}-s{s}") + ((f"crossq-s{s}",) if s < 5 else ()):
            if part1:
                _trial(tree, "results/v1-main/trials", name, "finished")
        for name in (f"diayn-s{s}", f"{C}-s{s}"):
            if part2 and s < 5:
                _trial(tree, "results/v1-diayn/trials", name, "finished")


def test_part_one_seed_major_when_it_can_finish(tree):
    assert _next(tree, 200).stdout == _cmd("sac 0")
    _trial(tree, "results/v1-main/trials", "sac-s0", "finished")  # committed
    assert _next(tree, 200).stdout == _cmd("ebeac:0.1 0")  # SAC before EBE-AC(0.1) within a seed
    _trial(tree, "runs/sweeps/v1-main", f"{E}-s0", "finished")  # finished on this machine, not yet saved
    _trial(tree, "runs/sweeps/v1-main", "sac-s1", "running")  # a stale status (no process runs it): rerun
    assert _next(tree, 200).stdout == _cmd("sac 1")
    assert _next(tree, 76).stdout == _cmd("sac 1") and _next(tree, 74).stdout == _cmd("diayn 0", "v1-diayn")
    _trial(tree, "results/v1-main/trials", "sac-s1", "finished")
    assert _next(tree, 111).stdout == _cmd("ebeac:0.1 1")  # EBE-AC(0.1) needs 110 minutes
    # the next part-1 trial cannot finish: part 2, not a later (shorter) part-1 trial such as SAC s2
    assert _next(tree, 109).stdout == _cmd("diayn 0", "v1-diayn")


def test_crossq_after_the_main_sweep_and_a_running_trial_is_skipped(tree):
    for s in range(10):
        for name in (f"sac-s{s}", f"{E}-s{s}"):
            _trial(tree, "results/v1-main/trials", name, "finished")
    assert _next(tree, 111).stdout == _cmd("crossq 0", "v1-main-crossq")
    assert _next(tree, 109).stdout == _cmd("diayn 0", "v1-diayn")
    # a process of this checkout runs CrossQ s0 (its status may still say nothing): the next is CrossQ s1
    fake = tree / "bin" / "ebeac-sweep"
    fake.parent.mkdir()
    fake.write_text("#!/bin/bash\nsleep 60\n")
    fake.chmod(0o755)
    args = ["sweeps/v1-main-crossq.yaml", "--algos", "crossq", "--seeds", "0", "--max-trials", "1"]
    proc = subprocess.Popen([str(fake), *args], cwd=tree)
    try:
        time.sleep(0.3)
        assert _next(tree, 111).stdout == _cmd("crossq 1", "v1-main-crossq")
    finally:
        proc.kill()
        proc.wait()
    assert _next(tree, 111).stdout == _cmd("crossq 0", "v1-main-crossq")


def test_part_two_when_part_one_cannot_finish(tree):
    _trial(tree, "results/v1-diayn/trials", "diayn-s0", "finished")
    _trial(tree, "runs/sweeps/v1-diayn", f"{C}-s0", "finished")
    _trial(tree, "runs/sweeps/v1-diayn", "diayn-s1", "unfinished")
    done = _next(tree, 30)
    assert done.stdout == _cmd("diayn 1", "v1-diayn")
    assert "part 1: sac-s0 cannot finish by" in done.stderr and "(75 min); part 2" in done.stderr
    assert not (tree / "logs" / "chain.log").exists() or not (tree / "logs" / "chain.log").read_text()  # dry run


def test_part_three_in_the_plans_order_once_part_two_is_done(tree):
    pp, oc, d = "v1-reuse-pickandplace", "v1-reuse-offcentre", "distance,alignment,grasp"
    _finish(tree, part1=False)
    for s in range(10):  # part 1's next trial is EBE-AC(0.1) s9 (110 minutes; CrossQ s0-s4 come after it)
        for name in (f"sac-s{s}", f"{E}-s{s}")[: 1 if s == 9 else 2]:
            _trial(tree, "results/v1-main/trials", name, "finished")
    assert _next(tree, 111).stdout == _cmd("ebeac:0.1 9")
    # it cannot finish and part 2 is done: part 3's first trial, PickAndPlace SAC s0 (85 minutes), if it can finish
    done = _next(tree, 90)
    assert done.stdout == _cmd("sac 0", pp) and "part 1: ebeac-eps0.1-distance+alignment+grasp-s9 cannot" in done.stderr
    # part 2's last trial still running (a process of this checkout) leaves none to start: part 3 all the same
    shutil.rmtree(tree / "results" / "v1-diayn" / "trials" / f"{C}-s4")
    assert _next(tree, 90).stdout == _cmd("ebeac-diayn:0.2 4", "v1-diayn")
    fake = tree / "bin" / "ebeac-sweep"
    fake.parent.mkdir()
    fake.write_text("#!/bin/bash\nsleep 60\n")
    fake.chmod(0o755)
    proc = subprocess.Popen([str(fake), "sweeps/v1-diayn.yaml", "--algos", "ebeac-diayn:0.2", "--seeds", "4"], cwd=tree)
    try:
        time.sleep(0.3)
        assert _next(tree, 90).stdout == _cmd("sac 0", pp)
    finally:
        proc.kill()
        proc.wait()
    _trial(tree, "results/v1-diayn/trials", f"{C}-s4", "finished")
    # nothing can finish: part 1's next trial all the same, to be stopped at a checkpoint before the end
    done = _next(tree, 80)
    assert done.returncode == 0 and done.stdout == _cmd("ebeac:0.1 9")
    assert f"part 3: {pp} sac-s0 cannot finish by" in done.stderr and "(85 min)" in done.stderr
    assert f"part 1: {E}-s9 starts though it cannot finish: --stop-all stops it at a checkpoint 10 min" in done.stderr
    done = _next(tree, 19)  # but not with less than 10 + 10 minutes left
    assert done.returncode == 3 and done.stdout == "nothing\n" and "none can train 20 min before" in done.stderr
    _finish(tree, part2=False)  # now all of part 1 as well
    _trial(tree, "results/v1-reuse/pickandplace/trials", "sac-s0", "finished")
    assert _next(tree, 116).stdout == _cmd("ebeac:0.1 0", pp, d)  # SAC before EBE-AC(0.1), 115 minutes
    # the next part-3 trial cannot finish: it starts all the same (part 1 is done), not a later (shorter) one such as
    # PickAndPlace SAC s1 that could
    done = _next(tree, 110)
    assert done.stdout == _cmd("ebeac:0.1 0", pp, d) and f"part 3: {pp} {E}-s0 starts though" in done.stderr
    for s in range(5):
        for name in (f"sac-s{s}", f"{E}-s{s}"):
            _trial(tree, "results/v1-reuse/pickandplace/trials", name, "finished")
    assert _next(tree, 76).stdout == _cmd("sac 0", oc)  # then OffCentreLift, 75 minutes
    _trial(tree, "runs/sweeps/v1-reuse-offcentre", "sac-s0", "finished")  # finished here, not yet saved
    assert _next(tree, 101).stdout == _cmd("ebeac:0.1 0", oc, d)  # the default set, then with com
    # a process of this checkout runs the default set's s0
    args = [f"sweeps/{oc}.yaml", "--algos", "ebeac:0.1", "--heuristics", d, "--seeds", "0", "--max-trials", "1"]
    proc = subprocess.Popen([str(fake), *args], cwd=tree)
    try:
        time.sleep(0.3)
        assert _next(tree, 101).stdout == _cmd("ebeac:0.1 0", oc, d + ",com")
    finally:
        proc.kill()
        proc.wait()
    _trial(tree, "results/v1-reuse/offcentre/trials", f"{E}-s0", "finished")
    _trial(tree, "results/v1-reuse/offcentre/trials", f"{E}+com-s0", "finished")
    assert _next(tree, 101).stdout == _cmd("sac 1", oc)


def test_nothing_left_and_bad_end(tree):
    _finish(tree)
    for task, names in (("pickandplace", ("sac", E)), ("offcentre", ("sac", E, f"{E}+com"))):
        for s in range(5):
            for name in names:
                _trial(tree, f"results/v1-reuse/{task}/trials", f"{name}-s{s}", "finished")
    done = _next(tree, 500)
    assert done.returncode == 3 and done.stdout == "nothing\n"
    for bad in ("abc", "25:00", "", "9:30pm"):
        done = _next(tree, 0, bad)
        assert done.returncode == 2 and done.stderr.strip() == (
            f"v1_next.sh: END must be HH:MM (UTC) or epoch seconds, got '{bad}'"
        ), done.stderr
    done = _next(tree, 0, "--core", "runs/sweeps/v1-main/sac-s7", "21:45")  # a typo would wait for ever
    assert (
        done.returncode == 2
        and done.stderr.strip() == "v1_next.sh: no trial at runs/sweeps/v1-main/sac-s7 (no trial.json)"
    )
    done = _next(tree, 0, "12:00", "13:00")
    assert done.returncode == 2 and done.stderr.startswith("usage: bash sweeps/v1_next.sh END")


def _hold_lock(tree: Path, trial: str) -> subprocess.Popen:
    """A process that holds ``TRIAL/.lock`` open, as a trainer of that trial does."""
    lock = tree / trial / ".lock"
    lock.touch()
    code = "import sys, time; f = open(sys.argv[1]); print('held', flush=True); time.sleep(120)"
    proc = subprocess.Popen([sys.executable, "-c", code, str(lock)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline() == "held\n"
    return proc


def test_stop_all_asks_each_trial_in_training_that_cannot_finish_to_stop_at_its_checkpoint(tree):
    """``--stop-all END`` within STOP_LEAD (10) minutes of END: a stop file in each v1 trial in training (its lock
    held) that cannot finish by END; none in one that can (SAC at 299k of 300k: 1 minute), in one whose trial.json
    says running but that nobody trains (a trial killed earlier), or in a finished one. The dry run only lists them;
    the real one polls until 2.5 minutes before END. A trial's minutes are less the time since its last checkpoint.
    Earlier than STOP_LEAD before END the real one waits; the dry run never does."""
    trials = (("v1-main", "sac-s9", "running"), ("v1-main", f"{E}-s8", "finished"), ("v1-main", "sac-s8", "running"),
              ("v1-reuse-pickandplace", "sac-s0", "running"), ("v1-diayn", "diayn-s0", "running"))  # fmt: skip
    for folder, name, status in trials:
        _trial(tree, f"runs/sweeps/{folder}", name, status)
    almost = tree / "runs/sweeps/v1-main/sac-s8"
    (almost / "config.json").write_text(json.dumps({"total_steps": 300000}))
    (almost / "metrics.csv").write_text("env_steps\n290000\n299000\n")
    # SAC s7's last checkpoint, 250k, was 12 minutes ago: 13 minutes scaled, less those 12, so it can finish
    _trial(tree, "runs/sweeps/v1-main", "sac-s7", "running")
    on_pace = tree / "runs/sweeps/v1-main/sac-s7"
    (on_pace / "config.json").write_text(json.dumps({"total_steps": 300000}))
    (on_pace / "metrics.csv").write_text("env_steps\n250000\n")
    os.utime(on_pace / "metrics.csv", (time.time() - 720, time.time() - 720))
    held = [_hold_lock(tree, f"runs/sweeps/{t}") for t in ("v1-main/sac-s9", "v1-main/sac-s8", "v1-main/sac-s7",
                                                                "v1-reuse-pickandplace/sac-s0")]  # fmt: skip
    try:
        end = str(int(time.time() + 160))
        dry = _next(tree, 0, "--stop-all", end)
        assert dry.returncode == 0 and sorted(dry.stdout.splitlines()) == [
            "touch runs/sweeps/v1-main/sac-s9/stop-at-checkpoint",
            "touch runs/sweeps/v1-reuse-pickandplace/sac-s0/stop-at-checkpoint",
        ], dry.stdout
        assert not list(tree.glob("runs/sweeps/*/*/stop-at-checkpoint"))
        env = {"PATH": f"{Path(sys.executable).parent}:/usr/bin:/bin", "V1_POLL_S": "1"}
        real = subprocess.run(["bash", "sweeps/v1_next.sh", "--stop-all", end], cwd=tree, capture_output=True,
                              text=True, env=env, timeout=120)  # fmt: skip
        assert real.returncode == 0 and real.stdout == ""
        assert sorted(str(p.relative_to(tree)) for p in tree.glob("runs/sweeps/*/*/stop-at-checkpoint")) == [
            "runs/sweeps/v1-main/sac-s9/stop-at-checkpoint",
            "runs/sweeps/v1-reuse-pickandplace/sac-s0/stop-at-checkpoint",
        ]
        assert (tree / "logs" / "chain.log").read_text().count("asked to stop at its next checkpoint") == 2  # once
        for f in tree.glob("runs/sweeps/*/*/stop-at-checkpoint"):
            f.unlink()
        t0 = time.time()  # an hour before END the dry run looks at once (it never waits for its time)
        early = _next(tree, 0, "--stop-all", str(int(t0) + 3600))
        assert early.stdout.count("touch ") == 2 and time.time() - t0 < 30
        assert not list(tree.glob("runs/sweeps/*/*/stop-at-checkpoint"))
        t0 = time.time()  # STOP_LEAD (80 s here) and 8 seconds before END, the real one waits those 8 seconds first
        lead = env | {"V1_STOP_LEAD_S": "80"}
        late = subprocess.run(["bash", "sweeps/v1_next.sh", "--stop-all", str(int(t0) + 88)], cwd=tree,
                              capture_output=True, text=True, env=lead, timeout=60)  # fmt: skip
        assert late.returncode == 0 and time.time() - t0 >= 7
        assert len(list(tree.glob("runs/sweeps/*/*/stop-at-checkpoint"))) == 2
    finally:
        for proc in held:
            proc.kill()
            proc.wait()
    assert _next(tree, 0, "--stop-all").returncode == 2


def test_nothing_starts_within_stop_lead_of_the_end(tree):
    """Within STOP_LEAD minutes of END no trial starts, not even one that could finish by END (SAC s0, with
    V1_SAC_MIN=1), so --stop-all has nothing new to stop."""
    done = subprocess.run(["bash", "sweeps/v1_next.sh", str(int(time.time() + 9 * 60))], cwd=tree, capture_output=True,
                          text=True, env={"PATH": f"{Path(sys.executable).parent}:/usr/bin:/bin", "V1_DRY_RUN": "1",
                                          "V1_SAC_MIN": "1"}, timeout=60)  # fmt: skip
    assert done.returncode == 3 and done.stdout == "nothing\n" and "no trial starts" in done.stderr


def test_minutes_are_scaled_to_the_steps_a_partly_run_trial_has_left(tree):
    """EBE-AC(0.1) s0 stopped at 150k of 300k needs 55 of its 110 minutes: it can finish in 60."""
    _trial(tree, "results/v1-main/trials", "sac-s0", "finished")
    assert _next(tree, 60).stdout == _cmd("diayn 0", "v1-diayn")
    d = tree / "runs" / "sweeps" / "v1-main" / f"{E}-s0"
    _trial(tree, "runs/sweeps/v1-main", f"{E}-s0", "interrupted")
    (d / "config.json").write_text(json.dumps({"total_steps": 300000}))
    (d / "metrics.csv").write_text("env_steps,episodes\n10000,100\n150000,1500\n")
    done = _next(tree, 60)
    assert done.stdout == _cmd("ebeac:0.1 0") and f"{E}-s0 can finish by" in done.stderr and "(55 min)" in done.stderr
    (d / "config.json").write_text(json.dumps({"total_steps": None}))  # unreadable: the whole 110 minutes
    done = _next(tree, 60)
    assert done.stdout == _cmd("diayn 0", "v1-diayn") and f"{E}-s0 cannot finish by" in done.stderr
    assert "(110 min)" in done.stderr


def test_cores_runs_a_session_one_trial_after_another_and_stops_them_at_the_end(tree):
    """``--cores 2 END``: two cores, staggered, each starting the rule's next trial (never one the other runs) until
    STOP_LEAD minutes before END, then ``--stop-all``; with a fake ebeac-sweep that "finishes" its trial in 3 s."""
    fake = tree / "bin" / "ebeac-sweep"
    fake.parent.mkdir()
    fake.write_text(
        '#!/bin/bash\necho "$*" >> calls.txt\nsleep 3\nsweep=$(basename "$1" .yaml)\n'
        "case $3 in sac) n=sac-s$5 ;; diayn) n=diayn-s$5 ;; ebeac-diayn:0.2) n=" + C + "-s$5 ;; *) n=other ;; esac\n"
        'mkdir -p runs/sweeps/$sweep/$n && echo \'{"status": "finished"}\' > runs/sweeps/$sweep/$n/trial.json\n'
    )
    fake.chmod(0o755)
    _trial(tree, "runs/sweeps/v1-reuse-pickandplace", "sac-s0", "running")  # in training, started earlier
    _trial(tree, "runs/sweeps/v1-main-crossq", "crossq-s3", "interrupted")  # its stop file left by an earlier session
    (tree / "runs/sweeps/v1-main-crossq/crossq-s3/stop-at-checkpoint").touch()
    held = _hold_lock(tree, "runs/sweeps/v1-reuse-pickandplace/sac-s0")
    env = {"PATH": f"{fake.parent}:{Path(sys.executable).parent}:/usr/bin:/bin", "V1_SAC_MIN": "1",
           "V1_STAGGER_S": "5", "V1_PAUSE_S": "1"}  # fmt: skip
    t0 = time.time()
    end = str(int(t0) + 100)  # STOP_LEAD 80 s: the cores have 20 s, then --stop-all looks once (END - 150 s is past)
    fast = {"V1_POLL_S": "1", "V1_STOP_LEAD_S": "80"}
    try:
        done = subprocess.run(["bash", "sweeps/v1_next.sh", "--cores", "2", end], cwd=tree, capture_output=True,
                              text=True, env=env | fast, timeout=150)  # fmt: skip
    finally:
        held.kill()
        held.wait()
    assert done.returncode == 0, done.stderr
    calls = (tree / "calls.txt").read_text().splitlines()
    assert calls[:2] == [
        "sweeps/v1-main.yaml --algos sac --seeds 0 --max-trials 1",  # SAC s0 can finish (1 min); then EBE-AC(0.1)
        "sweeps/v1-diayn.yaml --algos diayn --seeds 0 --max-trials 1",  # s0 cannot (110), so part 2
    ], calls
    assert len(calls) == len(set(calls)) >= 3, calls  # one trial after another, none started twice
    assert (tree / "runs/sweeps/v1-reuse-pickandplace/sac-s0/stop-at-checkpoint").exists()
    assert not (tree / "runs/sweeps/v1-main-crossq/crossq-s3/stop-at-checkpoint").exists()
    log = (tree / "logs" / "chain.log").read_text()
    assert "session: 2 cores until" in log and "asked to stop at its next checkpoint" in log
    assert time.time() - t0 < 20 + 40  # nothing started after END - 80 s outlives its 3 s
    for bad in ("x", "0", "00", "-1"):
        why = f"K must be a whole number >= 1, got '{bad}'"
        out = subprocess.run(["bash", "sweeps/v1_next.sh", "--cores", bad, end], cwd=tree, capture_output=True,
                             text=True, env=env, timeout=60)  # fmt: skip
        assert out.returncode == 2 and out.stderr.strip() == f"v1_next.sh: {why}"


def test_dry_runs_of_cores_and_core_print_one_choice_at_once(tree):
    """``V1_DRY_RUN=1 --cores 2 END`` prints what the first core would start, and ``--core TRIAL_DIR END`` what its
    core would start once that trial has ended; each returns at once, starting nothing (a fake ebeac-sweep on PATH
    would log a call), writing no log, and waiting neither for --stop-all's time nor for the trial (they once did)."""
    fake = tree / "bin" / "ebeac-sweep"
    fake.parent.mkdir()
    fake.write_text('#!/bin/bash\necho "$*" >> calls.txt\n')
    fake.chmod(0o755)
    env = {"PATH": f"{fake.parent}:{Path(sys.executable).parent}:/usr/bin:/bin", "V1_DRY_RUN": "1"}
    _trial(tree, "runs/sweeps/v1-main", "crossq-s0", "running")
    end = str(int(time.time()) + 240 * 60)
    for args, why in ((["--cores", "2", end], "the first of 2 cores would start this"),
                      (["--core", "runs/sweeps/v1-main/crossq-s0", end], "this core would start this")):  # fmt: skip
        t0 = time.time()
        dry = subprocess.run(["bash", "sweeps/v1_next.sh", *args], cwd=tree, capture_output=True, text=True, env=env,
                             timeout=60)  # fmt: skip
        assert dry.returncode == 0 and dry.stdout == _cmd("sac 0"), (dry.stdout, dry.stderr)
        assert why in dry.stderr and time.time() - t0 < 30
    assert not (tree / "calls.txt").exists() and not (tree / "logs" / "chain.log").exists()
