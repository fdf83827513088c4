"""ebeac-sweep on Ray (a tiny Reach sweep, interrupted and resumed; a failing trial) and ebeac-plot/-report."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from ebeac.analysis.cli import plot_main, report_main
from ebeac.analysis.curves import episodes_to_reach
from ebeac.analysis.runs import Run
from ebeac.analysis.stats import iqm
from ebeac.run.sweep import KILLED_NOTE, _killed
from ebeac.run.sweep_cli import main as sweep_main
from ebeac.run.trainer import Trainer

TINY = [
    "total_steps=300",
    "learning_starts=50",
    "eval_every=50",
    "eval_episodes=1",
    "hidden=16",
    "batch_size=16",
    "tensorboard=false",
    "replays=false",
]


def _args(sweep_dir, env="drake_env/Reach-v0", algos="sac,ebeac", seeds="0,1", cpus="2"):
    sets = [x for kv in [f"env_id={env}", *TINY] for x in ("--set", kv)]
    return ["--algos", algos, "--seeds", seeds, "--cpus-per-trial", cpus, "--sweep-dir", str(sweep_dir), *sets]


def _statuses(sweep_dir):
    out = {}
    for d in sweep_dir.iterdir():
        if d.is_dir():
            f = d / "trial.json"
            out[d.name] = json.loads(f.read_text())["status"] if f.exists() else "unfinished"
    return out


@pytest.mark.slow
def test_max_trials_runs_only_the_first_unfinished_trials(tmp_path, capsys):
    """--max-trials N runs the first N unfinished trials in seed-major order (as many as can finish before a session
    ends) and leaves the others untouched; N < 1 is refused with one line."""
    sweep_dir = tmp_path / "s"
    assert sweep_main([*_args(sweep_dir, algos="sac", seeds="0,1,2"), "--max-trials", "0", "--dry-run"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--max-trials must be >= 1, got 0" in err
    assert sweep_main([*_args(sweep_dir, algos="sac", seeds="0,1,2"), "--max-trials", "2", "--dry-run"]) == 0
    lines = {line.split()[0]: line for line in capsys.readouterr().out.splitlines() if line.startswith("sac-")}
    assert ["not run" in lines[f"sac-s{k}"] for k in range(3)] == [False, False, True]
    assert sweep_main([*_args(sweep_dir, algos="sac", seeds="0,1"), "--max-trials", "1"]) == 0
    assert _statuses(sweep_dir) == {"sac-s0": "finished"}
    assert "(not run: --max-trials 1)" in capsys.readouterr().out
    assert sweep_main([*_args(sweep_dir, algos="sac", seeds="0,1"), "--max-trials", "1", "--dry-run"]) == 0
    out = capsys.readouterr().out  # the next call takes the next unfinished trial
    assert "already finished" in out.split("sac-s0")[1].splitlines()[0] and "not run" not in out
    # A trial left out by the cap is not run, so its recorded failure does not fail this call.
    (sweep_dir / "sac-s2").mkdir()
    (sweep_dir / "sac-s2" / "trial.json").write_text(json.dumps({"status": "failed", "error": "earlier"}))
    assert sweep_main([*_args(sweep_dir, algos="sac", seeds="0,1,2"), "--max-trials", "1", "--dry-run"]) == 0
    assert "; 0 failed" in capsys.readouterr().out
    assert sweep_main([*_args(sweep_dir, algos="sac", seeds="0,1,2"), "--dry-run"]) == 1
    assert "1 failed: sac-s2" in capsys.readouterr().out


@pytest.mark.slow
@pytest.mark.parametrize("target", ["group", "driver"])
def test_sweep_interrupted_and_resumed_then_reported(tmp_path, capsys, target):
    """SIGTERM mid-sweep, then the same command again: every trial ends finished, with each evaluation once.

    To the driver alone (``kill PID``) the trial that is training always writes a checkpoint at its step. To the whole
    process group (``kill -- -PGID``, as a scheduler's stop sends it) the signal also reaches the local Ray instance's
    raylet, which may SIGKILL the trial's worker first (seen on a fast CPU): then the sweep records the trial
    "interrupted" with the killed note, and it goes on from its last checkpoint. Either way the rerun is exact."""
    sweep_dir = tmp_path / "sweep"
    args = _args(sweep_dir)
    proc = subprocess.Popen(
        [sys.executable, "-m", "ebeac.run.sweep_cli", *args],
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=open(tmp_path / "first.log", "wb"),
    )
    deadline = time.time() + 240
    try:
        # trials run one at a time (2 CPUs each): stop once one finished and the next has a checkpoint
        while time.time() < deadline:
            time.sleep(0.5)
            st = _statuses(sweep_dir) if sweep_dir.exists() else {}
            partial = [
                n for n, s in st.items() if s == "running" and (sweep_dir / n / "checkpoints" / "state.pt").exists()
            ]
            if "finished" in st.values() and partial:
                break
        else:
            pytest.fail("the first sweep run never got one trial finished and one part-way")
        if target == "group":
            os.killpg(proc.pid, signal.SIGTERM)
        else:  # the driver stops its trials by ray.cancel, and shuts Ray down after they have written their checkpoints
            os.kill(proc.pid, signal.SIGTERM)
        code = proc.wait(timeout=180)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    log = (tmp_path / "first.log").read_text()
    assert code == 143, log[-2000:]
    assert "Traceback" not in log and "run the same command again to resume" in log, log[-2000:]
    first = _statuses(sweep_dir)
    # The trial that was training wrote a checkpoint at the step it stopped at and said so, or (the group's signal
    # only) its worker was killed first and the sweep said that; nothing is left marked "running".
    assert "running" not in first.values(), first
    stopped = {
        n: json.loads((sweep_dir / n / "trial.json").read_text()) for n, s in first.items() if s == "interrupted"
    }  # noqa: E501
    assert stopped, first
    for name, record in stopped.items():
        state = torch.load(sweep_dir / name / "checkpoints" / "state.pt", weights_only=False)
        if target == "group" and "env_steps" not in record:
            assert record["note"] == KILLED_NOTE and state["meta"]["env_steps"] > 0, (name, record)
            assert f"trial {name} {KILLED_NOTE}" in log
            continue
        assert state["meta"]["env_steps"] == record["env_steps"] > 0, (name, record)
        assert f"trial {name} interrupted at env_steps={record['env_steps']}" in log
    finished_first = {n for n, s in first.items() if s == "finished"}
    assert 1 <= len(finished_first) < 4, first
    mtimes = {n: (sweep_dir / n / "trial.json").stat().st_mtime_ns for n in finished_first}

    assert sweep_main(args) == 0
    out = capsys.readouterr().out
    final = _statuses(sweep_dir)
    assert sorted(final) == sorted(
        ["sac-s0", "sac-s1", "ebeac-eps0.1-distance+alignment+grasp-s0", "ebeac-eps0.1-distance+alignment+grasp-s1"]
    )
    assert set(final.values()) == {"finished"}
    for name in finished_first:  # finished trials were skipped, not rerun
        assert (sweep_dir / name / "trial.json").stat().st_mtime_ns == mtimes[name]
        assert any(name in line and "skipped: already finished" in line for line in out.splitlines()), name
    for name in final:  # resumed trials have each evaluation row exactly once
        with open(sweep_dir / name / "metrics.csv") as f:
            steps = [int(float(r["env_steps"])) for r in csv.DictReader(f)]
        assert steps == [50, 100, 150, 200, 250, 300], (name, steps)

    report = tmp_path / "report"
    assert report_main([str(sweep_dir), "--out", str(report)]) == 0
    table = (report / "table.md").read_text()
    assert "SAC" in table and "EBE-AC(0.1)" in table and "final_success_iqm_ci95" in table
    assert plot_main([str(sweep_dir), "--out", str(report)]) == 0
    for png in ("fig2.png", "fig3.png"):
        assert (report / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (report / png).stat().st_size > 10_000


def test_a_trial_left_running_by_a_stopped_sweep_is_recorded_interrupted_unless_it_still_trains(tmp_path):
    """A trial this sweep started whose worker was killed (its lock free, its record still "running") is recorded
    "interrupted" with the killed note. Left as they are: one whose lock a process still holds, one whose worker
    wrote its own record meanwhile, one whose record is older than the sweep, and a folder that is gone."""
    from ebeac.run.rundir import RunDirLock

    run_dir = tmp_path / "trial"
    run_dir.mkdir()
    running = {"status": "running"}
    (run_dir / "trial.json").write_text(json.dumps(running))
    since = (run_dir / "trial.json").stat().st_mtime
    held = RunDirLock(run_dir)
    try:
        assert _killed(run_dir, since) == running
        assert json.loads((run_dir / "trial.json").read_text()) == running
    finally:
        held.release()
    assert _killed(run_dir, since + 60) == running  # written before this sweep started: an earlier sweep's
    assert json.loads((run_dir / "trial.json").read_text()) == running
    killed = {"status": "interrupted", "note": KILLED_NOTE}
    assert _killed(run_dir, since) == killed
    assert json.loads((run_dir / "trial.json").read_text()) == killed
    finished = {"status": "finished", "final": {"env_steps": 300}}
    (run_dir / "trial.json").write_text(json.dumps(finished))  # the worker's own record, written before it let go
    assert _killed(run_dir, since) == finished
    assert json.loads((run_dir / "trial.json").read_text()) == finished
    assert _killed(tmp_path / "gone", since) is None and not (tmp_path / "gone").exists()


def test_an_env_the_algorithm_cannot_use_stops_the_sweep_before_it_starts(tmp_path, capsys):
    # EBE-AC needs Drake observations for its heuristics: on Pendulum the sweep refuses at once, in one line.
    sweep_dir = tmp_path / "sweep"
    assert sweep_main(_args(sweep_dir, env="Pendulum-v1", seeds="0", cpus="1")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "ebeac needs heuristic features z, and Pendulum-v1 has no heuristic layout" in err[0]
    assert not sweep_dir.exists()


def test_a_failing_trial_is_reported_and_the_others_go_on(tmp_path, capsys, monkeypatch):
    # With the driver's check of env/algorithm pairs skipped, EBE-AC on Pendulum fails at its start in its Ray
    # worker (the trainer checks again); SAC does not.
    from ebeac.run import sweep_cli

    monkeypatch.setattr(sweep_cli, "check_env_pair", lambda *args: None)
    sweep_dir = tmp_path / "sweep"
    rc = sweep_main(_args(sweep_dir, env="Pendulum-v1", seeds="0", cpus="1"))
    out = capsys.readouterr().out
    assert rc == 1
    st = _statuses(sweep_dir)
    assert st["sac-s0"] == "finished" and st["ebeac-eps0.1-distance+alignment+grasp-s0"] == "failed"
    assert "1 failed: ebeac-eps0.1-distance+alignment+grasp-s0" in out
    error = json.loads((sweep_dir / "ebeac-eps0.1-distance+alignment+grasp-s0" / "trial.json").read_text())["error"]
    assert "no heuristic layout" in error


def test_a_failed_trial_with_a_checkpoint_goes_on_from_it_exactly(tmp_path, monkeypatch):
    """A trial that failed after its first checkpoint (a dead worker, say) is resumed from that checkpoint when the
    sweep runs again, not started over, and ends with the uninterrupted trial's metrics."""
    from ebeac.config import TrainConfig
    from ebeac.run import sweep, sweep_grid

    wall_clock = ("wall_s", "env_steps_per_s", "updates_per_s")

    def config(name):
        return TrainConfig(
            algo="sac", env_id="ebeac_test/Count-v0", total_steps=300, eval_every=100, learning_starts=50,
            batch_size=16, hidden=16, eval_episodes=1, progress=False, tensorboard=False, replays=False, seed=3,
            run_dir=str(tmp_path / name),
        ).to_dict()  # fmt: skip

    def rows(name):
        with open(tmp_path / name / "metrics.csv") as f:
            return [{k: v for k, v in r.items() if k not in wall_clock} for r in csv.DictReader(f)]

    assert sweep.run_trial(config("whole"), 1)["status"] == "finished"
    evaluate, calls = Trainer._evaluate, []

    def failing_evaluate(self, *args):
        calls.append(self.counters["env_steps"])
        if len(calls) == 2:
            raise RuntimeError("the worker died")
        return evaluate(self, *args)

    monkeypatch.setattr(Trainer, "_evaluate", failing_evaluate)
    record = sweep.run_trial(config("broken"), 1)
    assert record["status"] == "failed" and "the worker died" in record["error"]
    assert sweep_grid.trial_status(tmp_path / "broken") == "failed" and calls == [100, 200]
    monkeypatch.setattr(Trainer, "_evaluate", evaluate)
    from ebeac.run import resume as resume_module

    resumed, resume_config = [], resume_module.resume_config

    def counting_resume_config(*args, **kwargs):
        resumed.append(args)
        return resume_config(*args, **kwargs)

    monkeypatch.setattr(resume_module, "resume_config", counting_resume_config)
    assert sweep.run_trial(config("broken"), 1)["status"] == "finished"
    assert len(resumed) == 1  # went on from the checkpoint at 100 steps
    assert rows("broken") == rows("whole") and len(rows("whole")) == 3


def test_a_checkpoint_of_other_settings_whose_config_json_is_lost_fails_its_trial_and_is_kept(tmp_path, monkeypatch):
    """The driver compares a trial's config.json with the grid before the sweep starts; with config.json lost, the
    resume takes the checkpoint's copy of the settings, so the worker compares those: a trial checkpointed with
    other settings (here another seed) fails with one line naming the key, and its checkpoint is left untouched;
    with the trial's own settings it then goes on from that checkpoint."""
    from ebeac import checkpoint
    from ebeac.config import TrainConfig
    from ebeac.run import sweep

    def config(seed):
        return TrainConfig(
            algo="sac", env_id="ebeac_test/Count-v0", total_steps=300, eval_every=100, learning_starts=50,
            batch_size=16, hidden=16, eval_episodes=1, progress=False, tensorboard=False, replays=False, seed=seed,
            run_dir=str(tmp_path / "trial"), extra={"sweep_trial": "trial"},
        ).to_dict()  # fmt: skip

    evaluate, calls = Trainer._evaluate, []

    def failing_evaluate(self, *args):  # fails at the second evaluation: the checkpoint at 100 steps stays
        calls.append(self.counters["env_steps"])
        if len(calls) == 2:
            raise RuntimeError("the worker died")
        return evaluate(self, *args)

    monkeypatch.setattr(Trainer, "_evaluate", failing_evaluate)
    assert sweep.run_trial(config(3), 1)["status"] == "failed" and calls == [100, 200]
    monkeypatch.setattr(Trainer, "_evaluate", evaluate)
    state = tmp_path / "trial" / "checkpoints" / checkpoint.STATE_FILE
    before = state.read_bytes()
    (tmp_path / "trial" / "config.json").unlink()
    record = sweep.run_trial(config(4), 1)
    assert record["status"] == "failed" and "checkpoint was run with other settings" in record["error"]
    assert "seed=3 (sweep: 4)" in record["error"] and "\n" not in record["error"]
    assert state.read_bytes() == before and not (tmp_path / "trial" / "config.json").exists()  # nothing written
    assert sweep.run_trial(config(3), 1)["status"] == "finished"
    with open(tmp_path / "trial" / "metrics.csv") as f:
        assert [int(r["env_steps"]) for r in csv.DictReader(f)] == [100, 200, 300]


@pytest.mark.parametrize(
    "argv, needle",
    [
        (["--algos", "sac,ppo"], "unknown algo 'ppo'"),
        (["--algos", "ebeac", "--heuristics", "distance,colour"], "colour"),
        (["--algos", "sac", "--set", "batch_size=0"], "batch_size"),
        (["--algos", "sac", "--set", "no_such_field=1"], "no_such_field"),
        (["--algos", "sac", "--set", "total_step=600"], "total_step: did you mean total_steps?"),
        (["--algos", "sac", "--seeds", "0,a"], "--seeds takes a comma-separated list of ints, e.g. 0,1,2; got '0,a'"),
        (["--algos", "ebeac", "--epsilons", "0.1,x"], "--epsilons takes a comma-separated list of floats"),
    ],
)
def test_bad_sweeps_exit_2_with_one_line(tmp_path, capsys, argv, needle):
    assert sweep_main([*argv, "--sweep-dir", str(tmp_path / "s"), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
    assert not (tmp_path / "s").exists()


@pytest.mark.parametrize(
    "text, needle",
    [
        ("algos: [sac]\nseeds: 0\n", "seeds is empty, so the sweep has no trials; give e.g. seeds: 3 or [0]"),
        ("algos: []\n", "algos is empty"),
        ("algos: [sac]\nsweep_dir:\n", "sweep_dir must be a folder path (a string)"),
        ("algos: [sac]\nsweep_dir: 5\n", "sweep_dir must be a folder path (a string)"),
        ("algos: [sac]\ncpus_per_trial: [1]\n", "cpus_per_trial must be a number > 0, got [1]"),
        ("algos: [sac]\ncpus_per_trial: .nan\n", "cpus_per_trial must be a number > 0, got nan"),
        ("algos: [sac]\nsweep_dir: {afile}\n", "is a file; give a folder"),
    ],
)
def test_bad_sweep_files_exit_2_with_one_line_and_touch_nothing(tmp_path, capsys, text, needle):
    (tmp_path / "afile").write_text("keep me")
    (tmp_path / "sweep.yaml").write_text(text.format(afile=tmp_path / "afile"))
    assert sweep_main([str(tmp_path / "sweep.yaml"), "--dry-run"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert (tmp_path / "afile").read_text() == "keep me"


def test_ablation_grid_and_dry_run(tmp_path, capsys):
    import heuristics

    argv = ["--algos", "sac,ebeac:0.1,ebeac-diayn:0.2", "--heuristics", "ablation", "--seeds", "0,1,2"]
    assert sweep_main([*argv, "--sweep-dir", str(tmp_path / "s"), "--dry-run"]) == 0
    out = capsys.readouterr().out
    families = heuristics.available()
    n_sets = 2 * len(families) + 1  # each family, leave-one-out, all
    assert out.count(" new") == 3 * (1 + 2 * n_sets)
    assert "ebeac-diayn-eps0.2-all-s2" in out and "sac-s2" in out
    assert f"0 of {3 * (1 + 2 * n_sets)} trials finished" in out


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_the_grid_is_checked_exits_with_one_line(tmp_path, capsys, monkeypatch, sig):
    from ebeac.run import sweep_cli

    def grid_then_signal(spec):
        os.kill(os.getpid(), sig)  # delivered to the handler main() set: raises in this frame, as in a long check
        time.sleep(1)
        raise AssertionError("the signal did not stop the check")

    monkeypatch.setattr(sweep_cli, "grid", grid_then_signal)
    assert sweep_main(["--algos", "sac", "--sweep-dir", str(tmp_path / "s")]) == 128 + sig
    err = capsys.readouterr().err
    assert err.strip() == "ebeac-sweep: interrupted; run the same command again to resume" and "Traceback" not in err
    assert not (tmp_path / "s").exists()


def test_the_grid_is_seed_major_so_a_stopped_sweep_has_balanced_arms(tmp_path):
    from ebeac.run.sweep_grid import SweepSpec, grid

    spec = SweepSpec(algos=["sac", "ebeac:0.1", "crossq"], heuristics=["distance"], seeds=[2, 0, 1],
                     config={"env_id": "drake_env/Reach-v0"}, sweep_dir=str(tmp_path))  # fmt: skip
    names = [name for name, _ in grid(spec)]
    assert names == ["sac-s0", "ebeac-eps0.1-distance-s0", "crossq-s0", "sac-s1", "ebeac-eps0.1-distance-s1",
                     "crossq-s1", "sac-s2", "ebeac-eps0.1-distance-s2", "crossq-s2"]  # fmt: skip


def _fake_run(root, name, algo, returns, successes, episodes, epsilon=0.1, heuristics="distance"):
    d = root / name
    d.mkdir(parents=True)
    (d / "config.json").write_text(json.dumps({"algo": algo, "epsilon": epsilon, "heuristics": heuristics}))
    with open(d / "metrics.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["env_steps", "episodes", "eval_headline_return", "eval_headline_success", "w_s", "w_z"])
        for i, (r, s, e) in enumerate(zip(returns, successes, episodes, strict=True)):
            w.writerow([1000 * (i + 1), e, r, s, 0.5, 0.4])
    return d


def test_report_numbers_are_the_iqm_of_the_seeds(tmp_path, capsys):
    finals = [0.0, 0.2, 0.6, 0.8, 1.0]
    reach2 = [20, 21, 25, 26, 90]  # skewed: IQM 24, median 25, mean 36.4 (each aggregate gives another number)
    for k, final in enumerate(finals):
        _fake_run(tmp_path, f"ebeac-s{k}", "ebeac", [-5.0, 10.0 + k, 150.0], [0.0, 0.1, final], [10, reach2[k], 200])
    out = tmp_path / "out"
    assert report_main([str(tmp_path), "--out", str(out)]) == 0
    with open(out / "table.csv") as f:
        (row,) = list(csv.DictReader(f))
    assert row["seeds"] == "5" and row["range2_reached"] == "5/5" and row["range3_reached"] == "5/5"
    assert row["final_success_iqm_ci95"].startswith(f"{iqm(np.array(finals)):.2f} [")
    assert iqm(np.array(reach2, float)) == 24.0 and row["episodes_to_range2_iqm_ci95"].startswith("24 [")
    metrics = {"episodes": np.array([10.0, 20, 30]), "eval_headline_return": np.array([-1.0, -0.5, -0.1])}
    run = Run(tmp_path, {"algo": "sac"}, metrics, None)
    assert np.isnan(episodes_to_reach(run, 0.0))


def test_report_tests_the_papers_claims_seed_against_seed(tmp_path, capsys):
    """claims.md: every EBE-AC run reaches Range 2 before every SAC and DIAYN run -> claim 1 supported (p = 1/20
    with 3 seeds against 3); SAC holds the cube but never reaches Range 3 while EBE-AC does -> claim 2
    supported; EBE-AC(0.2)+DIAYN ties with EBE-AC(0.1) -> claim 3 not established. Then one SAC run reaching
    Range 3 contradicts claim 2."""
    h = "distance,alignment,grasp"
    for k in range(3):
        _fake_run(tmp_path, f"sac-s{k}", "sac", [-5.0, -1.0, 20.0, 50.0], [0, 0, 0.1, 0.2], [10, 20, 30 + k, 40])
        _fake_run(tmp_path, f"diayn-s{k}", "diayn", [-9.0, -8.0, -7.0, -6.0], [0, 0, 0, 0], [10, 20, 30, 40])
        _fake_run(tmp_path, f"ebeac-s{k}", "ebeac", [5.0, 60.0, 120.0, 130.0], [0, 0.3, 0.9, 0.9], [10 + k, 20, 30, 40],
                  heuristics=h)  # fmt: skip
        _fake_run(tmp_path, f"combo-s{k}", "ebeac-diayn", [1.0, 50.0, 110.0, 130.0], [0, 0.4, 0.9, 0.9],
                  [10 + k, 20, 30, 40], epsilon=0.2, heuristics=h)  # fmt: skip
    out = tmp_path / "out"
    assert report_main([str(tmp_path), "--out", str(out)]) == 0
    with open(out / "claims.csv") as f:
        rows = list(csv.DictReader(f))
    first = [r for r in rows if r["claim"].startswith("1.")]
    assert len(first) == 4 and all(float(r["p_value_a_better"]) == 0.05 for r in first)
    assert first[0]["a"] == "EBE-AC(0.1)" and first[0]["b"] == "SAC" and first[0]["p_a_better_ci95"].startswith("1.00")
    claims = (out / "claims.md").read_text()
    assert "| 1. EBE-AC reaches Range 2 faster than SAC and DIAYN | **supported** |" in claims
    assert "| 2. SAC stalls in Range 2 (reaches it, never Range 3) | **supported** |" in claims
    assert "| 3. EBE-AC(0.2)+DIAYN does best | **not established** |" in claims
    assert "SAC reached Range 2 in 3/3 seeds, Range 3 in 0/3" in claims
    assert "evaluation (fewer is better)" in claims  # no training returns in these runs: evaluations decide
    _fake_run(tmp_path, "sac-s3", "sac", [-5.0, -1.0, 20.0, 105.0], [0, 0, 0.1, 0.9], [10, 20, 30, 40])
    assert report_main([str(tmp_path), "--out", str(out)]) == 0
    claims = (out / "claims.md").read_text()
    assert "| 2. SAC stalls in Range 2 (reaches it, never Range 3) | **contradicted** |" in claims
    d = _fake_run(tmp_path, "diayn-l0.1-s0", "diayn", [50.0, 150.0], [0.5, 1.0], [10, 20])
    (d / "config.json").write_text(json.dumps({"algo": "diayn", "diayn_lambda": 0.1}))
    assert report_main([str(tmp_path), "--out", str(out)]) == 0
    with open(out / "table.csv") as f:
        seeds = {r["algorithm"]: r["seeds"] for r in csv.DictReader(f)}
    assert seeds["DIAYN"] == "3" and seeds["DIAYN[λ=0.1]"] == "1"  # another λ is never pooled with the default
    assert claims == (out / "claims.md").read_text()  # the claims read the default-λ runs only


def _episodes(run_dir, returns) -> None:
    rows = "\n".join(f"{100 * (i + 1)},{r}" for i, r in enumerate(returns))
    (run_dir / "episodes.csv").write_text("env_steps,return\n" + rows + "\n")


def test_report_partial_claims_over_the_arms_present(tmp_path, capsys):
    """--partial-claims (issue 20 part 1: SAC and EBE-AC(0.1) only): claims 1 and 2 by the same rule over the
    comparisons those arms give, on the training return, the pairs named and p to 6 decimals, claim 3 absent;
    without the flag no claims.md. A SAC run that never reaches Range 2 makes claim 2 not established, as with all
    four arms; a run without training returns is an error."""
    h = "distance,alignment,grasp"
    for k in range(3):  # training return: EBE-AC in Range 3 from its 20th episode on; SAC reaches Range 2 only
        d = _fake_run(tmp_path, f"sac-s{k}", "sac", [-5.0, -1.0, 20.0, 50.0], [0, 0, 0.1, 0.2], [10, 20, 30, 40])
        _episodes(d, [-10.0] * (30 + k) + [50.0] * 40)
        d = _fake_run(tmp_path, f"ebeac-s{k}", "ebeac", [5.0, 60.0, 120.0, 130.0], [0, 0.3, 0.9, 0.9],
                      [10, 20, 30, 40], heuristics=h)  # fmt: skip
        _episodes(d, [150.0] * 70)
    out = tmp_path / "out"
    assert report_main([str(tmp_path), "--out", str(out)]) == 0
    assert not (out / "claims.md").exists()
    assert report_main([str(tmp_path), "--out", str(out), "--partial-claims"]) == 0
    with open(out / "claims.csv") as f:
        rows = [(r["claim"][:2], r["a"], r["b"], r["metric"][:18], r["p_value_a_better"]) for r in csv.DictReader(f)]
    assert rows == [("1.", "EBE-AC(0.1)", "SAC", "episodes to Range ", "0.050000"),
                    ("2.", "EBE-AC(0.1)", "SAC", "episodes to Range ", "0.050000"),
                    ("2.", "EBE-AC(0.1)", "SAC", "final success", "0.050000")]  # fmt: skip
    claims = (out / "claims.md").read_text()
    assert "training return" in claims and "evaluation (fewer" not in claims
    assert ("| 1. EBE-AC reaches Range 2 faster than SAC and DIAYN | **supported** | 1 | compared: EBE-AC(0.1) vs SAC "
            "(the arms present) |") in claims  # fmt: skip
    assert (
        "| 2. SAC stalls in Range 2 (reaches it, never Range 3) | **supported** | 2 | compared: EBE-AC(0.1) vs "
        "SAC (the arms present); SAC reached Range 2 in 3/3 seeds, Range 3 in 0/3 (training) |"
    ) in claims
    assert "3. EBE-AC(0.2)+DIAYN" not in claims
    d = _fake_run(tmp_path, "sac-s3", "sac", [-5.0, -4.0, -3.0, -2.0], [0, 0, 0, 0], [10, 20, 30, 40])
    before = {f.name: f.read_bytes() for f in out.iterdir()}
    assert report_main([str(tmp_path), "--out", str(out), "--partial-claims"]) == 2
    err = capsys.readouterr().err.strip()
    assert (
        err == f"ebeac-report: error: --partial-claims reads the ranges on the training return; no episodes.csv in {d}"
    )
    assert {f.name: f.read_bytes() for f in out.iterdir()} == before  # refused before anything was written
    _episodes(d, [-5.0] * 70)
    assert report_main([str(tmp_path), "--out", str(out), "--partial-claims"]) == 0
    claims = (out / "claims.md").read_text()
    assert "| 2. SAC stalls in Range 2 (reaches it, never Range 3) | **not established** | 2 |" in claims
    assert "SAC reached Range 2 in 3/4 seeds" in claims


def test_report_tests_the_claims_at_the_diayn_lambda_asked_for(tmp_path, capsys):
    """--diayn-lambda 0.1: the claims read the DIAYN runs at λ = 0.1 (and only those); the default-λ runs then play
    no part. Here EBE-AC(0.2)+DIAYN at λ = 0.1 beats every other run in final and mean success -> claim 3
    supported, while at the default λ (a tie with EBE-AC(0.1)) it is not established."""
    h = "distance,alignment,grasp"

    def runs(name, algo, returns, successes, lam=None, **kw):
        for k in range(3):
            d = _fake_run(tmp_path, f"{name}-s{k}", algo, returns, successes, [10 + k, 20, 30, 40], **kw)
            if lam is not None:
                config = json.loads((d / "config.json").read_text())
                (d / "config.json").write_text(json.dumps({**config, "diayn_lambda": lam}))

    runs("sac", "sac", [-5.0, -1.0, 20.0, 50.0], [0, 0, 0.1, 0.2])
    runs("ebeac", "ebeac", [5.0, 60.0, 120.0, 130.0], [0, 0.3, 0.9, 0.9], heuristics=h)
    runs("diayn", "diayn", [-9.0, -8.0, -7.0, -6.0], [0, 0, 0, 0])
    runs("combo", "ebeac-diayn", [5.0, 60.0, 120.0, 130.0], [0, 0.3, 0.9, 0.9], epsilon=0.2, heuristics=h)
    runs("diayn-l", "diayn", [-9.0, -8.0, -7.0, -6.0], [0, 0, 0, 0], lam=0.1)
    runs("combo-l", "ebeac-diayn", [110.0, 120.0, 130.0, 140.0], [1, 1, 1, 1], lam=0.1, epsilon=0.2, heuristics=h)
    out = tmp_path / "out"
    assert report_main([str(tmp_path), "--out", str(out)]) == 0
    assert "| 3. EBE-AC(0.2)+DIAYN does best | **not established** |" in (out / "claims.md").read_text()
    assert report_main([str(tmp_path), "--out", str(out), "--diayn-lambda", "0.1"]) == 0
    claims = (out / "claims.md").read_text()
    assert "| 3. EBE-AC(0.2)+DIAYN does best | **supported** |" in claims
    with open(out / "claims.csv") as f:
        rows = list(csv.DictReader(f))
    names = {r["a"] for r in rows} | {r["b"] for r in rows}
    assert names == {"SAC", "EBE-AC(0.1)", "DIAYN[λ=0.1]", "EBE-AC(0.2)+DIAYN[λ=0.1]"}
    third = [r for r in rows if r["claim"].startswith("3.")]
    assert len(third) == 6 and all(float(r["p_value_a_better"]) == 0.05 for r in third)
    assert report_main([str(tmp_path), "--out", str(out), "--diayn-lambda", "0.3"]) == 0
    assert not (out / "claims.md").exists() and not (out / "claims.csv").exists()  # no λ = 0.3 runs: no claims
    assert (out / "table.md").exists() and not list(out.glob(".*.tmp"))  # (and the earlier ones are not left)


def test_report_files_are_replaced_whole_or_not_at_all(tmp_path, monkeypatch):
    """A report killed or failing while it writes leaves the previous file whole (written beside, then renamed)."""
    from ebeac.analysis import output as report_output

    path = tmp_path / "table.csv"
    report_output.write_csv(path, ["a", "b"], [[1, 2], [3, 4]])
    assert path.read_bytes() == b"a,b\r\n1,2\r\n3,4\r\n"

    def half_then_fail(tmp):
        tmp.write_text("a,b\r\n5,")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        report_output.replace_atomically(path, half_then_fail)
    assert path.read_bytes() == b"a,b\r\n1,2\r\n3,4\r\n" and sorted(p.name for p in tmp_path.iterdir()) == ["table.csv"]


def test_report_ablation_compares_each_set_with_all_and_with_sac(tmp_path, capsys):
    """ablation.md: kinds named from the family list; leaving grasp out loses to all in every seed pair (p = 1/20
    with 3 seeds against 3); the per-family difference is the IQM of the per-seed mean successes, computed here by
    hand; the default set is named so; no claims without all four paper algorithms. Then a run of all six
    families written out in another order joins the `all` set."""
    import heuristics

    families = heuristics.available()
    without_grasp = ",".join(f for f in families if f != "grasp")
    sets = {"all": [0.6, 0.8, 0.9], without_grasp: [0.1, 0.2, 0.3], "grasp": [0.5, 0.5, 0.7],
            "distance,alignment,grasp": [0.4, 0.4, 0.4]}  # fmt: skip
    for name, finals in sets.items():
        for k, final in enumerate(finals):
            _fake_run(tmp_path, f"{name.replace(',', '+')}-s{k}", "ebeac", [-5.0, 50.0, 120.0], [0.0, final / 2, final],
                      [10, 20, 30], heuristics=name)  # fmt: skip
    for k in range(3):
        _fake_run(tmp_path, f"sac-s{k}", "sac", [-5.0, -1.0, 20.0], [0.0, 0.05, 0.1 * k], [10, 20, 30])
    out = tmp_path / "out"
    assert report_main([str(tmp_path), "--out", str(out)]) == 0
    assert not (out / "claims.md").exists()
    with open(out / "ablation.csv") as f:
        rows = {r["heuristics"]: r for r in csv.DictReader(f)}
    assert [rows[h]["kind"] for h in sets] == ["all", "without grasp", "only grasp", "default"]
    assert rows["all"]["vs_all_p_better_ci95"] == "-"
    assert rows["all"]["pi_z_mean_success_iqm_ci95"] == "n/a"  # these runs log no π_z evaluations
    assert rows[without_grasp]["vs_all_p_better_ci95"].startswith("0.00 [0.00, 0.00] (p 1.00 better, 0.05 worse)")
    assert rows["all"]["vs_sac_p_better_ci95"].startswith("1.00 [1.00, 1.00] (p 0.05 better")

    def mean_success(finals):  # evaluations (0, final/2, final): their mean is final/2
        return iqm(np.array([(0.0 + f / 2 + f) / 3 for f in finals]))

    assert rows["grasp"]["mean_success_iqm_ci95"].startswith(f"{mean_success(sets['grasp']):.2f} [")
    with open(out / "ablation_families.csv") as f:
        fam = {r["family"]: r for r in csv.DictReader(f)}
    loss = mean_success(sets["all"]) - mean_success(sets[without_grasp])
    sac = iqm(np.array([np.mean([0.0, 0.05, 0.1 * k]) for k in range(3)]))
    assert fam["grasp"]["all_minus_without"] == f"{loss:+.2f}"
    assert fam["grasp"]["only_minus_sac"] == f"{mean_success(sets['grasp']) - sac:+.2f}"
    assert fam["grasp"]["seeds"] == "3/3/3/3" and set(fam) == {"grasp"}  # no other family has a run set
    assert "budgets differ" not in (out / "ablation.md").read_text()
    assert plot_main([str(tmp_path), "--out", str(out)]) == 0
    assert (out / "ablation.png").stat().st_size > 10_000
    _fake_run(tmp_path, "spelt-out-s3", "ebeac", [-5.0, 50.0, 120.0], [0.0, 0.35, 0.7], [10, 20, 30],
              heuristics=",".join(reversed(families)))  # fmt: skip
    assert report_main([str(tmp_path), "--out", str(out)]) == 0
    with open(out / "ablation.csv") as f:
        rows = [r for r in csv.DictReader(f) if r["kind"] == "all"]
    assert len(rows) == 1 and rows[0]["heuristics"] == "all" and rows[0]["seeds"] == "4"
    _fake_run(tmp_path, "sac-s3", "sac", [-5.0, -1.0, 20.0, 30.0], [0.0, 0.0, 0.1, 0.1], [10, 20, 30, 40])
    assert report_main([str(tmp_path), "--out", str(out)]) == 0
    assert "budgets differ** (env steps 3000, 4000)" in (out / "ablation.md").read_text()


def test_training_returns_come_from_tensorboard_or_episodes_csv_and_survive_save_trials(tmp_path, capsys):
    """Range 2/3 on the training curve: the first k at which the mean of episodes k-19..k exceeds the threshold
    (cross-checked by a plain loop); returns read from TensorBoard events equal the ones written; --save-trials
    writes episodes.csv and the report made from the saved copies is the same."""
    from torch.utils.tensorboard import SummaryWriter

    from ebeac.analysis.curves import TRAIN_WINDOW, episodes_to_reach_training
    from ebeac.analysis.runs import training_returns

    rng = np.random.default_rng(0)
    returns = np.concatenate([rng.normal(-20, 5, 60), rng.normal(30, 40, 80)])
    naive = next(k for k in range(TRAIN_WINDOW, returns.size + 1) if returns[k - TRAIN_WINDOW : k].mean() > 0)
    assert episodes_to_reach_training(returns, 0.0) == naive
    assert np.isnan(episodes_to_reach_training(returns, 1e6))
    assert np.isnan(episodes_to_reach_training(returns[:5], -1e6))  # fewer episodes than the window
    runs = tmp_path / "runs"
    for k in range(2):
        d = _fake_run(runs, f"sac-s{k}", "sac", [-5.0, 20.0], [0.0, 0.1], [70, 140])
        writer = SummaryWriter(str(d))
        for i, value in enumerate(returns + k):
            writer.add_scalar("charts/episodic_return", value, 100 * (i + 1))
        writer.close()
    steps, read = training_returns(runs / "sac-s1")
    np.testing.assert_allclose(read, returns + 1, rtol=1e-6)
    assert steps[0] == 100 and steps[-1] == 100 * returns.size
    out = tmp_path / "out"
    assert report_main([str(runs), "--out", str(out), "--save-trials"]) == 0
    saved = sorted(p.name for p in (out / "trials" / "sac-s0").iterdir())
    assert saved == ["config.json", "episodes.csv", "metrics.csv"]
    again = tmp_path / "again"
    assert report_main([str(out / "trials"), "--out", str(again)]) == 0
    assert (out / "table.md").read_text() == (again / "table.md").read_text()
    with open(again / "table.csv") as f:
        (row,) = list(csv.DictReader(f))
    assert row["train_episodes_to_range2"].endswith("(2/2)")


def test_report_skips_unfinished_runs_unless_asked(tmp_path, capsys):
    """A run whose metrics stop short of its total_steps (in progress, or killed) is left out, with a line naming
    it, so that a table never mixes whole and partial runs; --include-unfinished keeps it; only unfinished runs
    -> exit 2."""
    for k, total in enumerate((3000, 3000, 9000)):
        d = _fake_run(tmp_path, f"sac-s{k}", "sac", [-5.0, 10.0, 20.0], [0.0, 0.1, 0.2 * k], [10, 20, 30])
        (d / "config.json").write_text(json.dumps({"algo": "sac", "total_steps": total}))  # metrics end at 3000
    out = tmp_path / "out"
    assert report_main([str(tmp_path), "--out", str(out)]) == 0
    assert "skipping 1 unfinished run(s) (--include-unfinished keeps them): sac-s2" in capsys.readouterr().err
    with open(out / "table.csv") as f:
        assert [r["seeds"] for r in csv.DictReader(f)] == ["2"]
    assert report_main([str(tmp_path), "--out", str(out), "--include-unfinished"]) == 0
    with open(out / "table.csv") as f:
        assert [r["seeds"] for r in csv.DictReader(f)] == ["3"]
    assert report_main([str(tmp_path / "sac-s2"), "--out", str(out)]) == 2
    assert "every run found is unfinished" in capsys.readouterr().err
    # At a session's end: keep every trial's metrics, finished or not, and write no table or figure.
    kept = tmp_path / "kept"
    assert report_main([str(tmp_path), "--out", str(kept), "--trials-only", "--include-unfinished"]) == 0
    assert sorted(p.name for p in kept.iterdir()) == ["trials"]
    assert sorted(p.name for p in (kept / "trials").iterdir()) == ["sac-s0", "sac-s1", "sac-s2"]
    first_copy = (tmp_path / "sac-s2" / "metrics.csv").read_bytes()
    assert (kept / "trials" / "sac-s2" / "metrics.csv").read_bytes() == first_copy
    # A later session's copy of sac-s2 started again from step 0 and is not as far on: the copy kept is not replaced.
    later = _fake_run(tmp_path / "later", "sac-s2", "sac", [-5.0, 10.0], [0.0, 0.1], [10, 20])  # to 2000 steps
    (later / "config.json").write_text(json.dumps({"algo": "sac", "total_steps": 9000}))
    capsys.readouterr()
    assert report_main([str(later.parent), "--out", str(kept), "--trials-only", "--include-unfinished"]) == 0
    err = capsys.readouterr().err
    assert f"kept {kept / 'trials' / 'sac-s2'}: it is further on (3000 env steps) than {later} (2000)" in err
    assert (kept / "trials" / "sac-s2" / "metrics.csv").read_bytes() == first_copy


def test_report_on_nothing_exits_2(tmp_path, capsys):
    assert report_main([str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert "no run directories" in capsys.readouterr().err


@pytest.mark.slow
def test_sweep_runs_on_an_existing_cluster_given_its_address(tmp_path, capsys):
    """--address: the trials go to a Ray cluster started beforehand (`ray start --head`; one node here)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    import shutil
    import tempfile
    from pathlib import Path

    ray_bin = os.path.join(os.path.dirname(sys.executable), "ray")
    temp_dir = Path(tempfile.mkdtemp(prefix="ray", dir="/tmp"))  # short: Ray's unix sockets live under it
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    start = [ray_bin, "start", "--head", f"--port={port}", "--num-cpus=2", "--include-dashboard=false",
             f"--temp-dir={temp_dir}", "--disable-usage-stats"]  # fmt: skip
    subprocess.run(start, check=True, env=env, capture_output=True, timeout=120)
    try:
        sweep_dir = tmp_path / "sweep"
        args = _args(sweep_dir, algos="sac", seeds="0")
        assert sweep_main([*args, "--address", f"127.0.0.1:{port}"]) == 0
        assert _statuses(sweep_dir) == {"sac-s0": "finished"}
        # the trial ran inside the cluster's worker processes, not in a Ray instance of our own
        # (a worker of that cluster logged the task: Ray heads its worker logs with the task's name)
        workers = list(temp_dir.glob("session_*/logs/worker-*"))
        assert any("run_trial" in p.read_text(errors="replace") for p in workers), [p.name for p in workers]
        rows = list(csv.DictReader(open(sweep_dir / "sac-s0" / "metrics.csv")))
        assert int(float(rows[-1]["env_steps"])) == 300
    finally:
        _stop_cluster(temp_dir)  # not `ray stop`: it stops every Ray instance of the machine (a user's sweep too)
        shutil.rmtree(temp_dir, ignore_errors=True)


def _stop_cluster(temp_dir) -> None:
    """Terminate the processes of the cluster started with ``--temp-dir=temp_dir`` (those whose command line names
    it, and their children), and nothing else."""
    import psutil

    ours = []
    for proc in psutil.process_iter(["cmdline"]):
        if any(str(temp_dir) in part for part in proc.info["cmdline"] or []):
            try:
                ours += [proc, *proc.children(recursive=True)]
            except psutil.NoSuchProcess:
                pass
    for proc in ours:
        try:
            proc.terminate()
        except psutil.NoSuchProcess:
            pass
    _, alive = psutil.wait_procs(ours, timeout=15)
    for proc in alive:
        try:
            proc.kill()
        except psutil.NoSuchProcess:
            pass
