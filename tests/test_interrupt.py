"""Ctrl-C and SIGTERM during training: a checkpoint at the step it stopped at, one line, 130/143, and a resume that
goes on from that step (ebeac.interrupt).

What a resume after an interrupt reproduces: everything up to the interrupted step N (buffer, counters, metrics rows,
the update-to-data accounting). What differs from an uninterrupted run: the episode in progress at N is cut there
(its last transition stored as a truncation, as at a segment boundary), and the envs start new episodes at N.
A stop asked by ``RUN_DIR/stop-at-checkpoint`` happens at the next segment boundary instead, so nothing differs.
"""

from __future__ import annotations

import csv
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from ebeac.interrupt import STOP_FILE, STOPPED_AT_CHECKPOINT, Interrupted
from ebeac.run.trainer import Trainer

MODES = {"sequential": {}, "overlap": {"overlap": True}, "collectors": {"collectors": 1, "collect_chunk": 10}}


def _signal_at_update(k: int, signum: int = signal.SIGINT, times: int = 1):
    def hook(index, info):
        if index == k:
            for _ in range(times):
                os.kill(os.getpid(), signum)

    return hook


def _state(run_dir) -> dict:
    return torch.load(Path(run_dir) / "checkpoints" / "state.pt", weights_only=False)


def _buffer_rows(state: dict, n: int) -> dict[str, np.ndarray]:
    """The first ``n`` replay rows of a checkpoint, per field (m, s, z, a, r, next_s, ...)."""
    rows = {k: v.numpy()[:n] for k, v in state["buffer"]["rows"].items()}
    assert len(rows) >= 8 and all(len(v) == n for v in rows.values()), {k: len(v) for k, v in rows.items()}
    return rows


def _tensors_equal(a, b, where: str = "") -> None:
    """Two nested checkpoint structures hold the same values (tensors and arrays bit for bit)."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            _tensors_equal(a[key], b[key], f"{where}/{key}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _tensors_equal(x, y, f"{where}[{i}]")
    elif isinstance(a, torch.Tensor):
        assert torch.equal(a, b), where
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert a == b or (a != a and b != b), (where, a, b)  # NaN == NaN here


@pytest.mark.parametrize("mode", sorted(MODES))
def test_a_stop_file_stops_at_the_next_checkpoint_and_the_resume_is_the_uninterrupted_run(fake_heuristics, tiny, mode):
    """``RUN_DIR/stop-at-checkpoint`` made mid-segment (step 140 of segment 2, 100-200) stops the run at that
    segment's end, 200, with its checkpoint; the file is gone, the exit status is 75, and the resumed run is the
    uninterrupted one: the same metrics rows (but wall clock), and the same networks, optimizers and replay buffer."""
    options = dict(algo="ebeac", total_steps=300, **MODES[mode])
    whole = tiny(**options)
    Trainer(whole).train()

    cfg = tiny(**options)
    stop_file = Path(cfg.run_dir) / STOP_FILE

    def ask(index, info):
        if index == 90:
            stop_file.touch()

    with pytest.raises(Interrupted) as caught:
        Trainer(cfg, on_update=ask).train()
    stop = caught.value
    assert stop.at_checkpoint and stop.env_steps == 200 and stop.exit_status == STOPPED_AT_CHECKPOINT == 75
    assert str(stop) == (
        f"stopped at its checkpoint at env_steps=200, as {stop_file} asked; "
        f"ebeac-train --resume {cfg.run_dir} goes on exactly"
    )
    assert not stop_file.exists()
    state = _state(cfg.run_dir)
    assert state["meta"]["env_steps"] == 200 and state["trainer"]["segment_tally"] is None

    assert Trainer.resume(cfg.run_dir).train()["env_steps"] == 300
    skip = {"wall_s", "env_steps_per_s", "updates_per_s"}
    rows = [
        {k: v for k, v in r.items() if k not in skip} for r in csv.DictReader(open(Path(cfg.run_dir) / "metrics.csv"))
    ]
    ref = [
        {k: v for k, v in r.items() if k not in skip} for r in csv.DictReader(open(Path(whole.run_dir) / "metrics.csv"))
    ]
    assert [r["env_steps"] for r in rows] == ["100", "200", "300"] and rows == ref
    final, ref_state = _state(cfg.run_dir), _state(whole.run_dir)
    for key in ("agent", "buffer"):
        _tensors_equal(final[key], ref_state[key], key)
    assert final["trainer"]["counters"] | {"wall_s": 0} == ref_state["trainer"]["counters"] | {"wall_s": 0}


def test_a_stop_file_in_the_last_segment_is_used_up_and_the_run_finishes(fake_heuristics, tiny):
    """Asked in the final segment, the run finishes there, as it would have, and the request is used up: the file
    is deleted, so a later ``--resume --total-steps`` longer run is not stopped by it."""
    cfg = tiny(algo="sac", total_steps=200)
    stop_file = Path(cfg.run_dir) / STOP_FILE

    def ask(index, info):
        if index == 120:  # in segment 2, the last
            stop_file.touch()

    assert Trainer(cfg, on_update=ask).train()["env_steps"] == 200
    assert not stop_file.exists()
    rows = lambda: list(csv.DictReader(open(Path(cfg.run_dir) / "metrics.csv")))  # noqa: E731
    assert Trainer.resume(cfg.run_dir, overrides={"total_steps": 400}).train()["env_steps"] == 400
    assert [r["env_steps"] for r in rows()] == ["100", "200", "300", "400"]  # the longer run is not stopped
    stop_file.touch()  # a request while nothing trains: a resume with nothing left to train uses it up
    assert Trainer.resume(cfg.run_dir).train()["env_steps"] == 400 and not stop_file.exists()


def test_a_signal_before_the_stop_files_checkpoint_stops_there_and_uses_the_request_up(fake_heuristics, tiny):
    """The stop file made at step 110, SIGINT at 120: the signal's stop (mid-segment, at 120) comes first, and the file
    is deleted with it, so the resume is not stopped again at its first checkpoint."""
    cfg = tiny(algo="sac", total_steps=300)
    stop_file = Path(cfg.run_dir) / STOP_FILE
    signal_at_70 = _signal_at_update(70)

    def hook(index, info):
        if index == 60:
            stop_file.touch()
        signal_at_70(index, info)

    with pytest.raises(Interrupted) as caught:
        Trainer(cfg, on_update=hook).train()
    assert not caught.value.at_checkpoint and caught.value.exit_status == 130 and caught.value.env_steps == 120
    assert not stop_file.exists()
    assert Trainer.resume(cfg.run_dir).train()["env_steps"] == 300


@pytest.mark.parametrize("mode", sorted(MODES))
def test_a_signal_mid_segment_checkpoints_that_step_and_the_resume_goes_on_from_it(fake_heuristics, tiny, mode):
    """SIGINT during segment 2 (steps 100–200): the checkpoint is at that step N (not at the last evaluation), the
    resumed run ends at total_steps with one metrics row per evaluation, its rows before N and its first N replay
    rows are the uninterrupted run's, and so is the number of gradient steps; the episode running at N was cut."""
    options = dict(algo="ebeac", total_steps=300, **MODES[mode])
    whole = tiny(**options)
    Trainer(whole).train()
    ref = _state(whole.run_dir)

    cfg = tiny(**options)
    k = 90  # updates start at learning_starts = 50, one per env step
    with pytest.raises(Interrupted) as caught:
        Trainer(cfg, on_update=_signal_at_update(k)).train()
    stop = caught.value
    n = stop.env_steps
    assert stop.exit_status == 130 and stop.run_dir == Path(cfg.run_dir)
    assert str(stop) == f"interrupted at env_steps={n}; resume with: ebeac-train --resume {cfg.run_dir}"
    if mode == "collectors":  # a stop takes effect at the end of a round of 10-step chunks
        assert 140 <= n <= 160 and n % 10 == 0, n
    else:  # update k follows the step that brought env_steps to 50 + k (overlap: runs while the next one steps)
        assert n == 50 + k + (mode == "overlap"), n
    state = _state(cfg.run_dir)
    assert state["meta"]["env_steps"] == n == state["trainer"]["counters"]["env_steps"]
    assert [int(float(r["env_steps"])) for r in state["trainer"]["metrics"]] == [100]
    tally = state["trainer"]["segment_tally"]
    assert tally["steps"] == n - 100 and tally["updates"] > 0
    cut = _buffer_rows(state, n)
    for key, rows in _buffer_rows(ref, n).items():  # the first n transitions are the uninterrupted run's
        np.testing.assert_array_equal(cut[key], rows, err_msg=key)

    row = Trainer.resume(cfg.run_dir).train()
    assert row["env_steps"] == 300
    with open(Path(cfg.run_dir) / "metrics.csv") as f:
        rows = list(csv.DictReader(f))
    with open(Path(whole.run_dir) / "metrics.csv") as f:
        ref_rows = list(csv.DictReader(f))
    assert [int(float(r["env_steps"])) for r in rows] == [100, 200, 300]
    skip = {"wall_s", "env_steps_per_s", "updates_per_s"}
    assert {k: v for k, v in rows[0].items() if k not in skip} == {
        k: v for k, v in ref_rows[0].items() if k not in skip
    }
    assert [r["updates"] for r in rows] == [r["updates"] for r in ref_rows]  # UTD accounting carried over exactly
    final = _state(cfg.run_dir)
    assert final["trainer"]["segment_tally"] is None
    # The resumed segment's row covers the whole segment (steps 100-200): the saved tally's steps before n count in
    # it. pi_z_fraction is exact from the buffer's m column: over all 100 steps, not over the 200 - n after n.
    m = final["buffer"]["rows"]["m"].numpy().ravel()
    assert tally["m_total"] == m[100:n].sum()
    assert float(rows[1]["pi_z_fraction"]) == pytest.approx(m[100:200].sum() / 100, abs=1e-12)
    # The episode in progress at n was cut: the resumed run's step n begins a new episode (CountEnv's t = 0), reset
    # with a seed of its own, so from there on the transitions are not the uninterrupted run's.
    s, ref_s = final["buffer"]["rows"]["s"].numpy(), ref["buffer"]["rows"]["s"].numpy()
    assert s[n, 0] == 0.0 and not np.array_equal(s[n], ref_s[n]), (s[n - 1 : n + 1], ref_s[n - 1 : n + 1])


def test_a_signal_during_an_evaluation_stops_at_its_checkpoint(fake_heuristics, tiny, monkeypatch):
    import ebeac.run.evaluation as train_module

    original = train_module.evaluate_policy

    def evaluate_and_signal(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGTERM)
        return original(*args, **kwargs)

    monkeypatch.setattr(train_module, "evaluate_policy", evaluate_and_signal)
    cfg = tiny(algo="sac")
    with pytest.raises(Interrupted) as caught:
        Trainer(cfg).train()
    assert caught.value.env_steps == 100 and caught.value.exit_status == 143
    assert _state(cfg.run_dir)["trainer"]["segment_tally"] is None
    monkeypatch.setattr(train_module, "evaluate_policy", original)
    assert Trainer.resume(cfg.run_dir).train()["env_steps"] == 200


def test_a_second_signal_stops_at_once_and_the_last_checkpoint_stays(fake_heuristics, tiny):
    cfg = tiny(algo="sac")
    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(KeyboardInterrupt):
        Trainer(cfg, on_update=_signal_at_update(80, times=2)).train()  # update 80: env step 131, segment 2
    state = _state(cfg.run_dir)
    assert state["meta"]["env_steps"] == 100  # the evaluation's checkpoint, untouched
    assert signal.getsignal(signal.SIGINT) is before  # the trainer's handler is gone
    assert Trainer.resume(cfg.run_dir).train()["env_steps"] == 200


def test_a_second_sigterm_says_sigterm_and_a_sweep_trial_takes_two_signals_as_one(fake_heuristics, tiny):
    from ebeac.interrupt import StopNow, StopRequest

    cfg = tiny(algo="sac")
    with pytest.raises(StopNow) as caught:
        Trainer(cfg, on_update=_signal_at_update(80, signal.SIGTERM, times=2)).train()
    assert caught.value.signum == signal.SIGTERM and _state(cfg.run_dir)["meta"]["env_steps"] == 100
    # As in a sweep's trial (StopRequest(escalate=False)): the second signal is not an order to stop at once, and
    # the stop still writes its checkpoint at the step it stopped at.
    cfg = tiny(algo="sac")
    trainer = Trainer(cfg, on_update=_signal_at_update(80, signal.SIGTERM, times=2))
    trainer.stop = StopRequest(escalate=False)
    with pytest.raises(Interrupted) as stopped:
        trainer.train()
    assert 100 < stopped.value.env_steps < 200 and _state(cfg.run_dir)["meta"]["env_steps"] == stopped.value.env_steps


def test_the_command_line_exits_128_plus_the_signal_and_never_prints_a_traceback(monkeypatch, tmp_path, capsys):
    from ebeac.interrupt import StopNow
    from ebeac.run import cli

    def stop_now(self):
        raise StopNow(signal.SIGTERM)

    monkeypatch.setattr(Trainer, "train", stop_now)
    argv = ["--env", "Pendulum-v1", "--algo", "sac", "--run-dir", str(tmp_path / "a"), "--no-progress"]
    assert cli.main(argv) == 143  # stopped before any checkpoint: nothing to resume, and it says so
    assert "stopped at once; no checkpoint was written yet: run it again (with another --run-dir than" in (
        capsys.readouterr().err
    )
    argv[5] = str(tmp_path / "b")

    def stop_after_a_checkpoint(self):
        (self.run_dir / "checkpoints").mkdir()
        (self.run_dir / "checkpoints" / "state.pt").write_bytes(b"")
        raise StopNow(signal.SIGTERM)

    monkeypatch.setattr(Trainer, "train", stop_after_a_checkpoint)
    assert cli.main(argv) == 143
    assert f"stopped at once; resume from the last checkpoint with: ebeac-train --resume {argv[5]}" in (
        capsys.readouterr().err
    )

    def interrupted_init(self, *args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(Trainer, "__init__", interrupted_init)
    assert cli.main(["--env", "Pendulum-v1", "--algo", "sac", "--run-dir", str(tmp_path / "b")]) == 130
    assert capsys.readouterr().err.strip() == "ebeac-train: interrupted before training started"


def test_close_closes_every_part_even_when_one_fails():
    closed = []

    class Part:
        def __init__(self, name, fails=False):
            self.name, self.fails = name, fails

        def close(self):
            closed.append(self.name)
            if self.fails:
                raise OSError(f"{self.name} failed")

    class Lock:
        def release(self):
            closed.append("lock")

    trainer = Trainer.__new__(Trainer)  # only the parts close() touches
    trainer.envs, trainer.pool, trainer.evaluation = Part("envs", True), Part("pool", True), Part("eval")
    trainer.lock = Lock()
    with pytest.raises(OSError, match="envs failed"):
        trainer.close()
    assert closed == ["envs", "pool", "eval", "lock"] and trainer.pool is None


_TRAIN = [sys.executable, "-c", "import sys; from ebeac.run.cli import main; sys.exit(main())"]


def _cli(run_dir, *extra, total_steps=1200):
    args = ["--algo", "sac", "--env", "Pendulum-v1", "--total-steps", str(total_steps), "--eval-every", "600"]
    args += ["--learning-starts", "100", "--hidden", "16", "--batch-size", "16", "--eval-episodes", "1"]
    args += ["--no-progress", "--no-tensorboard", "--run-dir", str(run_dir), *extra]
    return [*_TRAIN, *args]


def _metrics_rows(run_dir) -> int:
    try:
        with open(run_dir / "metrics.csv") as f:
            return len(list(csv.DictReader(f)))
    except (FileNotFoundError, csv.Error):
        return 0


@pytest.mark.parametrize("signum,seed", [(signal.SIGINT, 0), (signal.SIGTERM, 1)])
def test_ebeac_train_interrupted_at_a_random_moment_says_how_to_resume(tmp_path, signum, seed):
    """The command line, stopped by a signal at a random moment of its training, after its first evaluation (so
    mid-run on any machine, a loaded one included; the stop before any step is the next test's): no traceback, one
    line with the step and the resume command, exit status 128 + signal, a checkpoint at that step; the resume
    command given finishes the run with one metrics row per evaluation."""
    run_dir = tmp_path / "run"
    proc = subprocess.Popen(_cli(run_dir, total_steps=1800), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    assert proc.stdout.readline().startswith("run dir:")  # training starts right after this line
    deadline = time.monotonic() + 120
    while _metrics_rows(run_dir) < 1 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    assert proc.poll() is None, "the run ended before its first evaluation was seen"
    assert _metrics_rows(run_dir) >= 1, "no evaluation within 120 s"
    time.sleep(random.Random(seed).uniform(0.0, 0.3))
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signum, err
    assert "Traceback" not in err, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("interrupted at env_steps=") and last.endswith(
        f"; resume with: ebeac-train --resume {run_dir}"
    )
    n = int(last.split("env_steps=")[1].split(";")[0])
    assert 600 <= n < 1800 and _state(run_dir)["meta"]["env_steps"] == n  # mid-run, past its first evaluation
    done = subprocess.run(
        [*_TRAIN, "--resume", str(run_dir)],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert done.returncode == 0, done.stderr
    with open(run_dir / "metrics.csv") as f:
        assert [int(float(r["env_steps"])) for r in csv.DictReader(f)] == [600, 1200, 1800]


def test_ebeac_train_stopped_right_after_its_run_dir_line_stops_with_a_checkpoint(tmp_path):
    """A SIGTERM at once after "run dir:" (before the first env step on any machine): the same clean stop, exit 143
    and a resumable checkpoint, not the default action of the signal (found on a loaded machine, where setting up
    the run's log took over a second after that line and a SIGTERM there killed the process)."""
    run_dir = tmp_path / "run"
    proc = subprocess.Popen(_cli(run_dir), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    assert proc.stdout.readline().startswith("run dir:")
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("interrupted at env_steps=") and "Traceback" not in err, err
    n = int(last.split("env_steps=")[1].split(";")[0])
    assert _state(run_dir)["meta"]["env_steps"] == n
    done = subprocess.run([*_TRAIN, "--resume", str(run_dir)], capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr
    with open(run_dir / "metrics.csv") as f:
        assert [int(float(r["env_steps"])) for r in csv.DictReader(f)] == [600, 1200]
