"""Kills, torn files, edited configs and concurrent runs: no checkpoint, metrics file or trial is lost or mixed up."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
import torch

from ebeac import checkpoint, files
from ebeac.config import TrainConfig
from ebeac.files import read_metrics
from ebeac.run import cli, rundir, sweep, sweep_cli, sweep_grid
from ebeac.run.sweep_cli import main as sweep_main
from ebeac.run.trainer import Trainer

WALL_CLOCK = {"wall_s", "env_steps_per_s", "updates_per_s"}
TINY = [
    "--env", "ebeac_test/Count-v0", "--heuristics", "norm,first", "--learning-starts", "50", "--eval-every", "60",
    "--eval-episodes", "1", "--batch-size", "16", "--hidden", "16", "--no-progress", "--algo", "ebeac",
]  # fmt: skip


def _train(tmp_path, name: str, *extra: str) -> tuple[int, str]:
    run_dir = tmp_path / name
    return cli.main([*TINY, "--run-dir", str(run_dir), *extra]), str(run_dir)


def _rows(run_dir: str) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k not in WALL_CLOCK} for r in read_metrics(f"{run_dir}/metrics.csv")]


def _error_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


@pytest.fixture
def whole(fake_heuristics, tmp_path):
    """An uninterrupted 240-step run (4 evaluations) to compare interrupted ones with."""
    rc, run_dir = _train(tmp_path, "whole", "--total-steps", "240")
    assert rc == 0 and len(_rows(run_dir)) == 4
    return run_dir


@pytest.mark.parametrize("damage", ["emptied", "torn", "deleted", "rows past the checkpoint"])
def test_resume_rebuilds_metrics_csv_from_the_checkpoint(whole, tmp_path, damage):
    """A kill while metrics.csv was being rewritten (0 bytes), a torn last line, a lost file, or rows appended after
    the checkpoint: the resumed run ends with exactly the uninterrupted run's rows."""
    rc, part = _train(tmp_path, "part", "--total-steps", "120")
    assert rc == 0
    path = f"{part}/metrics.csv"
    text = open(path).read()
    if damage == "emptied":
        open(path, "w").close()
    elif damage == "torn":
        open(path, "w").write(text[: text.rindex("\n", 0, len(text) - 1) + 4])  # the last row cut after 3 chars
    elif damage == "deleted":
        os.remove(path)
    else:
        open(path, "a").write(text.splitlines()[-1].replace("120,", "180,", 1) + "\n")
    assert cli.main(["--resume", part, "--total-steps", "240", "--no-progress"]) == 0
    assert _rows(part) == _rows(whole)


def test_a_kill_between_the_two_checkpoint_files_loses_nothing(whole, tmp_path, monkeypatch):
    """agent.pt is written before state.pt: killed between them at step 180, the run resumes from 120 and ends as the
    uninterrupted one, agent.pt included; a resume with nothing left to do rewrites a stale agent.pt."""
    save, calls = checkpoint.save_checkpoint, []

    class Killed(BaseException):
        """Stands in for kill -9: nothing after it runs (not KeyboardInterrupt, which ebeac-train handles)."""

    def killed_at_180(path, payload):
        calls.append((path.name, payload["meta"]["env_steps"]))
        if calls[-1] == ("state.pt", 180):
            raise Killed("killed")
        save(path, payload)

    monkeypatch.setattr(checkpoint, "save_checkpoint", killed_at_180)
    with pytest.raises(Killed):
        _train(tmp_path, "part", "--total-steps", "240")
    assert calls[-2:] == [("agent.pt", 180), ("state.pt", 180)]
    monkeypatch.setattr(checkpoint, "save_checkpoint", save)
    part = str(tmp_path / "part")
    state = torch.load(f"{part}/checkpoints/state.pt", weights_only=True)
    agent = torch.load(f"{part}/checkpoints/agent.pt", weights_only=True)
    assert state["meta"]["env_steps"] == 120 and agent["meta"]["env_steps"] == 180
    assert cli.main(["--resume", part, "--no-progress"]) == 0
    assert _rows(part) == _rows(whole)
    whole_agent = torch.load(f"{whole}/checkpoints/agent.pt", weights_only=True)["agent"]["modules"]
    for key, value in torch.load(f"{part}/checkpoints/agent.pt", weights_only=True)["agent"]["modules"].items():
        assert torch.equal(value, whole_agent[key]), key

    # A stale agent.pt (from 120 steps) beside a finished state.pt: resuming rewrites it and reports the last row.
    checkpoint.save_checkpoint(
        f := tmp_path / "part" / "checkpoints" / "agent.pt", {**agent, "meta": {**agent["meta"], "env_steps": 120}}
    )
    row = Trainer.resume(part, overrides={"progress": False}).train()
    assert row["env_steps"] == 240 and row["eval_headline_success"] == float(_rows(whole)[-1]["eval_headline_success"])
    assert torch.load(f, weights_only=True)["meta"]["env_steps"] == 240


def test_resume_refuses_an_edited_config_and_rebuilds_a_lost_one(fake_heuristics, tmp_path, capsys):
    rc, run_dir = _train(tmp_path, "run", "--total-steps", "60")
    assert rc == 0
    config_path = f"{run_dir}/config.json"
    original = json.loads(open(config_path).read())
    files.write_json(tmp_path / "run" / "config.json", {**original, "gamma": 0.5, "batch_size": 64})
    capsys.readouterr()
    assert cli.main(["--resume", run_dir, "--total-steps", "120"]) == 2
    err = _error_line(capsys)
    assert "differs from the configuration its checkpoint" in err and "batch_size=64" in err and "gamma=0.5" in err
    open(config_path, "w").close()  # a config.json lost in a crash: rebuilt from the checkpoint's copy
    assert cli.main(["--resume", run_dir, "--total-steps", "120", "--no-progress"]) == 0
    rebuilt = json.loads(open(config_path).read())
    assert rebuilt == {**original, "total_steps": 120, "progress": False}
    assert cli.main(["--resume", run_dir, "--total-steps", "60"]) == 2
    assert "--total-steps must be >= 120" in _error_line(capsys)
    assert cli.main(["--resume", f"{run_dir}/checkpoints/state.pt"]) == 2
    assert "not a run directory" in _error_line(capsys)


def test_the_lock_retries_a_folder_moved_away_and_names_a_folder_it_cannot_make(tmp_path, monkeypatch):
    """A folder moved away between its mkdir and its .lock's open (a sweep discarding a trial) is made again, up to
    five tries; a folder that cannot be made is one UserInputError naming it; a machine error is not the user's."""
    import errno

    from ebeac.errors import UserInputError
    from ebeac.run import rundir

    real_open, fails = os.open, []

    def flaky_open(path, *args, **kwargs):
        if len(fails) < fails_wanted:
            fails.append(path)
            raise FileNotFoundError(errno.ENOENT, "No such file or directory", path)
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr(rundir.os, "open", flaky_open)
    fails_wanted = 4
    lock = rundir.RunDirLock(tmp_path / "a")
    assert len(fails) == 4 and lock.fd is not None
    lock.release()
    fails.clear()
    fails_wanted = 5
    with pytest.raises(UserInputError, match=r"b: cannot create the run folder or its \.lock file \(No such file"):
        rundir.RunDirLock(tmp_path / "b")
    assert len(fails) == 5

    def full_disk(path, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device", path)

    monkeypatch.setattr(rundir.os, "open", full_disk)
    with pytest.raises(OSError) as caught:
        rundir.RunDirLock(tmp_path / "c")
    assert not isinstance(caught.value, UserInputError) and caught.value.errno == errno.ENOSPC


def test_a_run_directory_in_use_is_refused_and_default_names_never_collide(
    fake_heuristics, tmp_path, capsys, monkeypatch
):
    lock = rundir.RunDirLock(tmp_path / "busy")
    try:
        rc, _ = _train(tmp_path, "busy", "--total-steps", "60")
        assert rc == 2 and "in use by another training process" in _error_line(capsys)
    finally:
        lock.release()
    assert _train(tmp_path, "busy", "--total-steps", "60")[0] == 0  # released: free again
    os.chdir(tmp_path)
    config = dict(algo="sac", env_id="ebeac_test/Count-v0", total_steps=60, progress=False, tensorboard=False)
    import datetime as dt

    class Frozen(dt.datetime):  # both trainers start in the same second, however loaded the machine is
        @classmethod
        def now(cls, tz=None):
            return cls(2026, 12, 21, 12, 0, 0)

    monkeypatch.setattr(rundir, "datetime", Frozen)
    first = Trainer(TrainConfig(**config))
    second = Trainer(TrainConfig(**config))  # the same second: a "-2" folder, not the first one's
    try:
        assert first.run_dir.name.endswith("-20261221-120000") and second.run_dir.name == f"{first.run_dir.name}-2"
    finally:
        first.close()
        second.close()


def _sweep_args(sweep_dir, *extra):
    return [
        "--algos", "sac", "--seeds", "0", "--sweep-dir", str(sweep_dir), "--set", "env_id=ebeac_test/Count-v0",
        "--set", "total_steps=120", "--set", "eval_every=60", "--set", "learning_starts=50", "--set", "hidden=16",
        "--set", "batch_size=16", "--set", "eval_episodes=1", "--set", "tensorboard=false", *extra,
    ]  # fmt: skip


def test_a_sweep_refuses_other_settings_for_its_trials_and_runs_on_to_a_longer_budget(tmp_path, capsys):
    sweep_dir = tmp_path / "s"
    name = "sac-s0"
    record = sweep.run_trial(sweep_grid.grid(sweep_cli.build_spec(_parse(_sweep_args(sweep_dir))))[0][1].to_dict(), 1)
    assert record["status"] == "finished" and record["final"]["env_steps"] == 120
    capsys.readouterr()
    assert sweep_main([*_sweep_args(sweep_dir, "--set", "gamma=0.5"), "--dry-run"]) == 2
    err = _error_line(capsys)
    assert f"trial {name} was run with other settings: gamma=0.98 (sweep: 0.5)" in err
    assert sweep_main([*_sweep_args(sweep_dir, "--set", "total_steps=60"), "--dry-run"]) == 2
    assert "has total_steps=120 (run to 120), the sweep asks 60" in _error_line(capsys)
    assert sweep_main([*_sweep_args(sweep_dir), "--dry-run"]) == 0
    assert "skipped: already finished" in capsys.readouterr().out
    assert sweep_main([*_sweep_args(sweep_dir, "--set", "total_steps=240"), "--dry-run"]) == 0
    assert f"{name}" in (out := capsys.readouterr().out) and "finished (runs on to total_steps=240)" in out
    assert not (sweep_dir / "sweep.json").exists()  # a dry run writes nothing
    # A longer budget: the finished trial goes on from its checkpoint (run here without Ray, as a worker would).
    spec = sweep_cli.build_spec(_parse(_sweep_args(sweep_dir, "--set", "total_steps=240")))
    (trial,) = sweep_grid.grid(spec)
    assert sweep_grid.check_existing(*trial) == "longer"
    assert sweep.run_trial(trial[1].to_dict(), 1)["final"]["env_steps"] == 240
    assert [int(r["env_steps"]) for r in read_metrics(sweep_dir / name / "metrics.csv")] == [60, 120, 180, 240]


def _parse(argv):
    return sweep_cli.build_parser().parse_args(argv)


def test_a_fresh_clone_skips_the_trials_committed_finished_and_runs_the_rest(tmp_path, capsys):
    """Each session may get a new machine: ``runs/`` is gone, the trials' metrics kept in git are not. A sweep given
    them as ``committed`` skips the finished ones and runs the rest; a committed copy with other settings stops it."""
    from ebeac.analysis.cli import report_main

    first = tmp_path / "session1"
    cfg = sweep_grid.grid(sweep_cli.build_spec(_parse(_sweep_args(first))))[0][1].to_dict()
    assert sweep.run_trial(cfg, 1)["status"] == "finished"
    assert report_main([str(first), "--out", str(tmp_path / "results"), "--save-trials"]) == 0
    kept = tmp_path / "results" / "trials"
    assert (kept / "sac-s0" / "trial.json").is_file() and not (kept / "sac-s0" / "checkpoints").exists()
    capsys.readouterr()
    fresh = tmp_path / "session2"  # the sweep folder of a new machine: empty

    def run(*extra):
        spec_file = tmp_path / "sweep.yaml"
        spec_file.write_text(f"committed: {kept}\n")
        return sweep_main([str(spec_file), *_sweep_args(fresh, *extra), "--seeds", "0,1", "--dry-run"])

    assert run() == 0
    out = capsys.readouterr().out
    lines = {line.split()[0]: line for line in out.splitlines() if line.startswith("sac-")}
    assert lines["sac-s0"].endswith(f"finished (skipped: finished in {kept / 'sac-s0'}) ")
    assert lines["sac-s1"].split()[1:] == ["new"] and "1 of 2 trials finished" in out
    # Not a dry run: with every trial committed finished, nothing runs (no Ray) and nothing is written.
    assert sweep_main([str(tmp_path / "sweep.yaml"), *_sweep_args(fresh)]) == 0
    assert "1 of 1 trials finished" in capsys.readouterr().out and not fresh.exists()
    assert run("--set", "gamma=0.5") == 2
    assert f"committed trial {kept / 'sac-s0'} was run with other settings: gamma=0.98 (sweep: 0.5)" in _error_line(
        capsys
    )
    assert run("--set", "total_steps=60") == 2
    assert "has total_steps=120, the sweep asks 60" in _error_line(capsys)
    assert run("--set", "total_steps=240") == 0  # a longer budget: the copy has no checkpoint, so the trial runs
    assert "0 of 2 trials finished" in capsys.readouterr().out
    assert not fresh.exists()  # dry runs write nothing
    # A machine that kept a stale, unfinished copy of a trial finished since: the committed copy wins, and saving the
    # machine's trials does not replace it.
    stale = dict(cfg, run_dir=str(fresh / "sac-s0"), total_steps=60)
    assert sweep.run_trial(stale, 1)["status"] == "finished"
    config = fresh / "sac-s0" / "config.json"
    config.write_text(json.dumps(dict(json.loads(config.read_text()), total_steps=120)))  # 60 of 120 steps done
    assert sweep_grid.trial_status(fresh / "sac-s0") == "partial"
    assert run() == 0 and f"(skipped: finished in {kept / 'sac-s0'})" in capsys.readouterr().out
    before = {f.name: f.read_bytes() for f in (kept / "sac-s0").iterdir()}
    assert report_main([str(fresh), "--out", str(tmp_path / "results"), "--trials-only", "--include-unfinished"]) == 0
    assert f"kept {kept / 'sac-s0'}: it is finished, and {fresh / 'sac-s0'} is not" in capsys.readouterr().err
    assert {f.name: f.read_bytes() for f in (kept / "sac-s0").iterdir()} == before
    saved = (kept / "sac-s0" / "config.json").read_text()
    (kept / "sac-s0" / "config.json").write_text("{")
    assert run() == 2 and "unreadable config.json" in _error_line(capsys)
    (kept / "sac-s0" / "config.json").write_text(saved)
    (kept / "sac-s0" / "trial.json").write_text(json.dumps({"status": "running"}))  # saved at a session's end
    assert run() == 0 and "0 of 2 trials finished" in capsys.readouterr().out


def test_a_sweep_keeps_checkpoints_it_cannot_read(tmp_path, monkeypatch):
    """A machine error reading a checkpoint fails the trial and keeps its files; a corrupt checkpoint is moved to
    .discarded/ (reports skip it) and the trial starts again."""
    sweep_dir = tmp_path / "s"
    spec = sweep_cli.build_spec(_parse(_sweep_args(sweep_dir, "--set", "total_steps=60")))
    cfg = sweep_grid.grid(spec)[0][1].to_dict()
    assert sweep.run_trial(cfg, 1)["status"] == "finished"
    cfg["total_steps"] = 120
    state = sweep_dir / "sac-s0" / "checkpoints" / "state.pt"
    before = state.read_bytes()

    def eio(*args, **kwargs):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(torch, "load", eio)
    record = sweep.run_trial(cfg, 1)
    assert record["status"] == "failed" and "Input/output error" in record["error"]
    assert state.read_bytes() == before
    monkeypatch.undo()
    state.write_bytes(before[:100] + b"\x00garbage" * 64)
    assert sweep.run_trial(cfg, 1)["status"] == "finished"
    (discarded,) = (sweep_dir / ".discarded").iterdir()
    assert discarded.name.startswith("sac-s0-") and (discarded / "metrics.csv").is_file()
    from ebeac.analysis.runs import find_runs

    assert find_runs([sweep_dir]) == [sweep_dir / "sac-s0"]


@pytest.mark.parametrize(
    "argv, text, needle",
    [
        (["--set", "seed=3"], None, "the grid sets seed for every trial: give seed by --seeds"),
        (["--set", "epsilon=0.3"], None, "give epsilon by --epsilons"),
        (["--set", "total_steps=abc"], None, "total_steps must be an integer, got 'abc'"),
        (["--seeds", "-1"], None, "seeds must be >= 0"),
        (["--algos", "sac:0.3"], None, "an ε (algo:eps) applies to ebeac and ebeac-diayn only"),
        ([], "algos: [sac\nseeds: [0", "not valid YAML"),
        ([], "algos: sac\nepsilons: 0.3\nheuristics: distance,grasp\n", None),
        ([], "algos: [sac]\nheuristics: {a: 1}\n", "heuristics must be a list of strs"),
        ([], "algos: [ebeac]\nepsilons: 1\n", None),
        ([], "algos: [sac]\ncommitted: [results/a, results/b]\n", "committed must be a folder path (a string)"),
    ],
)
def test_bad_sweep_specs_exit_2_with_one_line(tmp_path, capsys, argv, text, needle):
    files = []
    if text is not None:
        (tmp_path / "spec.yaml").write_text(text)
        files = [str(tmp_path / "spec.yaml")]
    rc = sweep_main([*files, *argv, "--sweep-dir", str(tmp_path / "s"), "--dry-run"])
    if needle is None:  # scalars where lists are expected are read as one-element lists
        assert rc == 0
        return
    assert rc == 2
    assert needle in _error_line(capsys)


def test_heuristic_sets_are_canonical_in_trial_names(tmp_path, capsys):
    argv = ["--algos", "ebeac", "--heuristics", "distance, grasp", "distance,grasp", "--seeds", "0"]
    assert sweep_main([*argv, "--sweep-dir", str(tmp_path / "s"), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert out.count("ebeac-eps0.1-distance+grasp-s0") == 1 and "0 of 1 trials finished" in out


def test_a_resumed_run_logs_every_training_episode_once(whole, tmp_path):
    """TensorBoard events past the checkpoint are purged on resume, the episode ending at its step is kept."""
    from ebeac.analysis.runs import training_returns

    rc, part = _train(tmp_path, "part", "--total-steps", "180")
    assert rc == 0
    assert cli.main(["--resume", part, "--total-steps", "240", "--no-progress"]) == 0
    (steps_w, returns_w), (steps_p, returns_p) = training_returns(Path(whole)), training_returns(Path(part))
    assert 180 in steps_w  # an episode ended exactly at the checkpoint's step (logged before the checkpoint)
    assert steps_p.tolist() == steps_w.tolist() and returns_p.tolist() == returns_w.tolist()


def test_p_values_decide_unrounded_and_the_monte_carlo_one_is_never_zero():
    from ebeac.analysis.compare import PValue
    from ebeac.analysis.paper import verdict as _verdict
    from ebeac.analysis.stats import permutation_p_value

    a, b = [0.2, 0.4, 0.5, 0.6], [0.0, 0.1, 0.1, 0.1, 0.2, 0.2, 0.3, 0.5, 0.5]
    p = permutation_p_value(a, b)
    assert p == pytest.approx(36 / 715)  # enumerated by hand: 36 of the C(13, 4) = 715 relabellings
    row = {"p_value_a_better": PValue(p), "p_value_b_better": PValue(permutation_p_value(b, a))}
    assert row["p_value_a_better"] == 0.05 and str(row["p_value_a_better"]) == "0.05"  # shown rounded
    assert _verdict([row]) == "not established"  # 0.0503 > 0.05
    assert _verdict([{**row, "p_value_a_better": PValue(0.05)}]) == "supported"
    far = permutation_p_value(np.arange(12.0) + 100, np.arange(12.0), n_max=999)  # C(24, 12) > 999: sampled
    assert far == pytest.approx(1 / 1000)


def test_a_report_refuses_a_run_given_twice(tmp_path, capsys):
    import shutil

    from ebeac.analysis.cli import report_main

    for seed in (0, 1):
        d = tmp_path / "a" / f"sac-s{seed}"
        d.mkdir(parents=True)
        (d / "config.json").write_text(json.dumps({"algo": "sac", "seed": seed, "env_id": "E", "total_steps": 2000}))
        (d / "metrics.csv").write_text("env_steps,episodes,eval_headline_return,eval_headline_success\n"
                                       "1000,10,1.0,0.5\n2000,20,2.0,1.0\n")  # fmt: skip
    shutil.copytree(tmp_path / "a" / "sac-s1", tmp_path / "copy" / "sac-s1")
    assert report_main([str(tmp_path / "a"), "--out", str(tmp_path / "r")]) == 0
    capsys.readouterr()
    assert report_main([str(tmp_path / "a"), str(tmp_path / "copy"), "--out", str(tmp_path / "r")]) == 2
    assert "SAC: seed 1 given twice" in _error_line(capsys)
    assert report_main([str(tmp_path / "copy"), "--out", str(tmp_path / "one")]) == 0  # one run: no interval
    row = (tmp_path / "one" / "table.md").read_text().splitlines()[-1]
    assert "| 1.00 (1 run) | 2.0 (1 run) |" in row and "[" not in row


def test_a_report_on_bad_input_says_which_file_in_one_line_and_writes_nothing(tmp_path, capsys):
    """A corrupt or foreign file in one run of many is named; an --out that is a file, or cannot be made, is refused;
    runs with no evaluation row have nothing to report. Each: exit 2, one line, no output folder or file written."""
    from ebeac.analysis.cli import plot_main, report_main
    from tests.fake_runs import write_run

    good = [write_run(tmp_path / "runs", f"sac-s{k}", "sac", [0.5, 1.0], seed=k) for k in (0, 1)]
    (tmp_path / "afile").write_text("keep me")
    cases = [
        (lambda: (good[1] / "config.json").write_text('{"algo": "sac", '), f"{good[1]}/config.json: corrupt JSON"),
        (lambda: (good[1] / "config.json").write_text("[1, 2]"), f"{good[1]}/config.json: not a run's config"),
        (lambda: (good[1] / "config.json").write_text('{"seed": 1}'), f"{good[1]}/config.json: not a run's config"),
        (lambda: (good[1] / "episodes.csv").write_text("env_steps,return\n100,abc\n"),
         f"{good[1]}/episodes.csv: not an episodes file"),
        (lambda: (good[1] / "metrics.csv").write_bytes(b"env_steps\n\xff\n"),
         f"{good[1]}/metrics.csv: not a metrics file"),
    ]  # fmt: skip
    config, metrics = (good[1] / "config.json").read_bytes(), (good[1] / "metrics.csv").read_bytes()
    for spoil, needle in cases:
        spoil()
        for main in (report_main, plot_main):
            assert main([str(tmp_path / "runs"), "--out", str(tmp_path / "out")]) == 2
            assert needle in _error_line(capsys)
        (good[1] / "config.json").write_bytes(config)
        (good[1] / "metrics.csv").write_bytes(metrics)
        (good[1] / "episodes.csv").unlink(missing_ok=True)
    assert report_main([str(tmp_path / "runs"), "--out", str(tmp_path / "afile")]) == 2
    assert f"--out {tmp_path / 'afile'} is a file; give a folder" in _error_line(capsys)
    assert report_main([str(tmp_path / "runs"), "--out", str(tmp_path / "afile" / "sub")]) == 2
    assert "cannot create it (Not a directory)" in _error_line(capsys)
    assert (tmp_path / "afile").read_text() == "keep me" and not (tmp_path / "out").exists()
    empty = tmp_path / "empty" / "sac-s0"
    empty.mkdir(parents=True)
    (empty / "config.json").write_text(json.dumps({"algo": "sac", "seed": 0, "env_id": "E", "total_steps": 2000}))
    (empty / "metrics.csv").write_text("env_steps,episodes,eval_headline_return,eval_headline_success\n")
    assert report_main([str(tmp_path / "empty"), "--out", str(tmp_path / "out"), "--include-unfinished"]) == 2
    assert "no run has an evaluation row yet" in _error_line(capsys) and not (tmp_path / "out").exists()
    assert report_main([str(tmp_path / "runs"), "--out", str(tmp_path / "out")]) == 0  # and the good runs report


def test_a_continuation_killed_on_the_way_is_not_finished(tmp_path, monkeypatch):
    """Continuing a finished trial to a larger total: killed after one more checkpoint, the trial is "running"
    (not "finished") and the next run finishes it; a run continued by hand (ebeac-train --resume) likewise."""
    sweep_dir = tmp_path / "s"
    spec = sweep_cli.build_spec(_parse(_sweep_args(sweep_dir, "--set", "total_steps=60")))
    cfg = sweep_grid.grid(spec)[0][1].to_dict()
    trial = sweep_dir / "sac-s0"
    assert sweep.run_trial(cfg, 1)["status"] == "finished" and sweep_grid.trial_status(trial) == "finished"
    save = checkpoint.save_checkpoint

    def killed_at_180(path, payload):
        if payload["meta"]["env_steps"] == 180:
            raise KeyboardInterrupt("killed")
        save(path, payload)

    monkeypatch.setattr(checkpoint, "save_checkpoint", killed_at_180)
    with pytest.raises(KeyboardInterrupt):
        sweep.run_trial({**cfg, "total_steps": 240, "tensorboard": True}, 1)
    monkeypatch.setattr(checkpoint, "save_checkpoint", save)
    assert sweep_grid.trial_status(trial) == "running"
    with pytest.raises(ValueError, match=r"\(run to 180\), the sweep asks 60"):  # not below what it has run
        sweep_grid.check_existing("sac-s0", TrainConfig.from_dict(cfg))
    assert json.loads((trial / "config.json").read_text())["tensorboard"] is True  # the grid's, on resume too
    record = sweep.run_trial({**cfg, "total_steps": 240, "tensorboard": True}, 1)
    assert record["status"] == "finished" and record["final"]["env_steps"] == 240
    assert [int(r["env_steps"]) for r in read_metrics(trial / "metrics.csv")] == [60, 120, 180, 240]
    config = json.loads((trial / "config.json").read_text())  # by hand: a larger total not yet reached
    files.write_json(trial / "config.json", {**config, "total_steps": 300})
    assert sweep_grid.trial_status(trial) == "partial"
    files.write_json(trial / "trial.json", {"status": "finished", "final": {"env_steps": 60}})
    files.write_json(trial / "config.json", {**config, "total_steps": 240})  # by hand, to its end: finished
    assert sweep_grid.trial_status(trial) == "finished"


def test_a_sweep_leaves_a_trial_in_training_alone(tmp_path, monkeypatch):
    sweep_dir = tmp_path / "s"
    spec = sweep_cli.build_spec(_parse(_sweep_args(sweep_dir, "--set", "total_steps=60")))
    cfg = sweep_grid.grid(spec)[0][1].to_dict()
    trial = sweep_dir / "sac-s0"
    lock = rundir.RunDirLock(trial)  # as another process training it (before its first checkpoint) would
    (trial / "metrics.csv").write_text("env_steps\n")
    monkeypatch.setattr(sweep, "TRIAL_LOCK_WAIT_S", 0.3)  # it waits that long for the lock, then gives up
    try:
        record = sweep.run_trial(cfg, 1)
    finally:
        lock.release()
    assert record["status"] == "failed"
    assert "in use by another training process (a sweep or ebeac-train), still after waiting 0.3 s" in record["error"]
    assert not (sweep_dir / ".discarded").exists() and (trial / "metrics.csv").read_text() == "env_steps\n"
    assert not (trial / "trial.json").exists()


def test_a_trial_waits_for_a_lock_let_go_meanwhile_and_trains(tmp_path, monkeypatch):
    """A trial run again after a lost node can find its folder's lock still held (the lost worker not yet gone, or
    a file server that keeps a dead client's locks until its lease ends): it waits, and trains once it is let go;
    if the holder finished the trial meanwhile, it is not run again."""
    import time

    cfg = sweep_grid.grid(sweep_cli.build_spec(_parse(_sweep_args(tmp_path / "s"))))[0][1].to_dict()
    trial = Path(cfg["run_dir"])
    naps: list[float] = []
    held = rundir.RunDirLock(trial)

    def nap(seconds: float) -> None:  # the wait's first poll found the lock held; then its holder lets go
        naps.append(seconds)
        if len(naps) == 1:
            held.release()

    monkeypatch.setattr(rundir, "_sleep", nap)
    monkeypatch.setattr(sweep, "TRIAL_LOCK_WAIT_S", 60.0)
    record = sweep.run_trial(cfg, 1)
    assert naps == [0.5] and record["status"] == "finished" and record["final"]["env_steps"] == 120
    # held again, as by the process that finished it: once let go, its record stands and nothing runs again
    written = {p.name: p.stat().st_mtime_ns for p in trial.rglob("*") if p.is_file() and p.name != ".lock"}
    naps.clear()
    held = rundir.RunDirLock(trial)
    text = (trial / "trial.json").read_text()  # compared as text: the record holds NaNs (never equal as floats)
    assert text == json.dumps(record, indent=2, sort_keys=True) + "\n"
    assert json.dumps(sweep.run_trial(cfg, 1), indent=2, sort_keys=True) + "\n" == text
    assert naps == [0.5] and written == {
        p.name: p.stat().st_mtime_ns for p in trial.rglob("*") if p.is_file() and p.name != ".lock"
    }
    # the plain lock (as ebeac-train takes it) still refuses at once, and a wait that ends keeps nothing open
    monkeypatch.setattr(rundir, "_sleep", time.sleep)
    held = rundir.RunDirLock(trial)
    try:
        with pytest.raises(rundir.RunDirInUse, match=r"in use by another training process \(or resume\); wait"):
            rundir.RunDirLock(trial)
        opened = len(os.listdir("/proc/self/fd"))
        with pytest.raises(rundir.RunDirInUse, match="still after waiting 0.2 s"):
            rundir.RunDirLock(trial, wait_s=0.2)
        assert len(os.listdir("/proc/self/fd")) == opened

        def interrupted(seconds: float) -> None:
            raise KeyboardInterrupt  # a Ctrl-C, or Ray's cancel, while it waits

        monkeypatch.setattr(rundir, "_sleep", interrupted)
        with pytest.raises(KeyboardInterrupt):
            rundir.RunDirLock(trial, wait_s=30.0)
        assert len(os.listdir("/proc/self/fd")) == opened
    finally:
        held.release()


def test_the_run_lock_is_released_on_errors_and_garbage_collection_and_not_inherited(fake_heuristics, tmp_path):
    import gc

    run_dir = tmp_path / "run"
    with pytest.raises(Exception, match="FrozenLake"):  # an env that cannot work fails before the folder is made
        Trainer(TrainConfig(algo="sac", env_id="FrozenLake-v1", run_dir=str(run_dir), progress=False))
    assert not run_dir.exists()
    # a folder that already holds a run is refused before its lock is taken: no .lock is left in it
    held = tmp_path / "held"
    (held / "checkpoints").mkdir(parents=True)
    (held / "checkpoints" / checkpoint.STATE_FILE).write_bytes(b"")
    with pytest.raises(Exception, match="already holds a run"):
        Trainer(TrainConfig(algo="sac", env_id="drake_env/Reach-v0", run_dir=str(held), progress=False))
    assert not (held / ".lock").exists()
    # a failure after taking the lock (the envs cannot be built): the lock goes with it
    import ebeac.run.trainer as trainer_module

    def broken_envs(*args, **kwargs):
        raise RuntimeError("the envs broke")

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(trainer_module, "make_vector_env", broken_envs)
        with pytest.raises(RuntimeError, match="the envs broke") as failure:
            Trainer(TrainConfig(algo="sac", env_id="drake_env/Reach-v0", run_dir=str(held / "new"), progress=False))
    held = held / "new"
    assert (held / ".lock").is_file()  # it was taken (the file stays; the flock goes)
    # released by the error path itself: the traceback kept in `failure` keeps the half-built Trainer (and so its
    # lock object) alive, so garbage collection cannot be what frees it here
    rundir.RunDirLock(held).release()  # taking it again does not raise RunDirInUse
    del failure
    assert _train(tmp_path, "run", "--total-steps", "60")[0] == 0
    trainer = Trainer.resume(run_dir, overrides={"progress": False})
    fd = trainer.lock.fd
    pid = os.fork()
    if pid == 0:  # a forked child (a collector) must not hold the lock: its copy is closed at once
        try:
            os.fstat(fd)
            os._exit(1)
        except OSError:
            os._exit(0)
    assert os.waitpid(pid, 0)[1] == 0
    pid = os.fork()
    if pid == 0:  # ... and the child's stale lock object never closes the descriptor number reused for another file
        with open(os.devnull) as other:
            trainer.lock.release()
            trainer.lock.__del__()
            try:
                os.fstat(other.fileno())
                os._exit(0)
            except OSError:
                os._exit(1)
    assert os.waitpid(pid, 0)[1] == 0
    del trainer
    gc.collect()
    Trainer.resume(run_dir, overrides={"progress": False}).close()  # not refused: collected, released


def test_a_sweep_trial_stopped_by_its_stop_file_is_interrupted_and_goes_on_exactly(tmp_path):
    """A trial whose folder holds ``stop-at-checkpoint`` stops at its first checkpoint, recorded "interrupted" with
    a note (not failed: the sweep exits 0); run again, it ends with the rows of the same trial run straight through."""
    from ebeac.interrupt import STOP_FILE

    args = _sweep_args(tmp_path / "s", "--set", "total_steps=180")
    (trial,) = sweep_grid.grid(sweep_cli.build_spec(_parse(args)))
    run_dir = Path(trial[1].run_dir)
    run_dir.mkdir(parents=True)
    (run_dir / STOP_FILE).touch()
    record = sweep.run_trial(trial[1].to_dict(), 1)
    assert record["status"] == "interrupted" and record["env_steps"] == 60, record
    assert record["note"] == "(stopped at its checkpoint at env_steps=60, as asked; rerun to go on)"
    assert json.loads((run_dir / "trial.json").read_text())["status"] == "interrupted"
    assert not (run_dir / STOP_FILE).exists() and [r["env_steps"] for r in _rows(str(run_dir))] == ["60"]
    last_wall = lambda: float(read_metrics(str(run_dir / "metrics.csv"))[-1]["wall_s"])  # noqa: E731
    assert record["train_wall_s"] == pytest.approx(last_wall(), rel=1e-6) and record["train_wall_s"] > 0
    again = sweep.run_trial(trial[1].to_dict(), 1)
    assert again["status"] == "finished"
    # trial.json's training time is the sum over both runs (metrics.csv's last wall_s); its wall_s, the rerun's alone
    assert again["train_wall_s"] == pytest.approx(last_wall(), rel=1e-6)
    assert again["train_wall_s"] > record["train_wall_s"]
    assert again["train_wall_s"] == again["final"]["wall_s"]

    (straight,) = sweep_grid.grid(sweep_cli.build_spec(_parse([*args[:5], str(tmp_path / "t"), *args[6:]])))
    assert sweep.run_trial(straight[1].to_dict(), 1)["status"] == "finished"
    assert _rows(str(run_dir)) == _rows(straight[1].run_dir) and len(_rows(str(run_dir))) == 3


def test_ebeac_train_stopped_by_its_stop_file_exits_75_and_resumes_to_the_whole_run(whole, tmp_path, capsys):
    """``ebeac-train`` into a folder that holds ``stop-at-checkpoint``: exit status 75 at the first checkpoint, the
    line saying so, and ``--resume`` ends with the uninterrupted run's rows."""
    from ebeac.interrupt import STOP_FILE

    run_dir = tmp_path / "part"
    run_dir.mkdir()
    (run_dir / STOP_FILE).touch()
    capsys.readouterr()
    rc, part = _train(tmp_path, "part", "--total-steps", "240")
    assert rc == 75
    assert capsys.readouterr().err.strip().splitlines()[-1] == (
        f"stopped at its checkpoint at env_steps=60, as {run_dir / STOP_FILE} asked; "
        f"ebeac-train --resume {run_dir} goes on exactly"
    )
    assert cli.main(["--resume", part, "--no-progress"]) == 0
    assert _rows(part) == _rows(whole)


def test_a_sweep_whose_trial_its_stop_file_stopped_exits_0_and_says_so(tmp_path, capsys, monkeypatch):
    """``ebeac-sweep`` with the trial run in this process (as its Ray task runs it): stopped by its stop file, it is
    listed interrupted with the note, not failed, and the sweep exits 0; the same command again finishes it."""
    from ebeac.interrupt import STOP_FILE

    def in_process(spec, address, dry_run, results, max_trials):
        for name, cfg in sweep_grid.grid(spec):
            results[name] = sweep.run_trial(cfg.to_dict(), 1)
        return results

    monkeypatch.setattr(sweep_cli, "run_sweep", in_process)
    args = _sweep_args(tmp_path / "s")
    (tmp_path / "s" / "sac-s0").mkdir(parents=True)
    (tmp_path / "s" / "sac-s0" / STOP_FILE).touch()
    capsys.readouterr()
    assert sweep_main(args) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["sac-s0", "interrupted", "(stopped", "at", "its", "checkpoint", "at", "env_steps=60,",
                              "as", "asked;", "rerun", "to", "go", "on)"]  # fmt: skip
    assert out[1] == "0 of 1 trials finished; 0 failed"
    assert sweep_main(args) == 0 and capsys.readouterr().out.splitlines()[-1] == "1 of 1 trials finished; 0 failed"
