"""ebeac-train / ebeac-eval end to end: outputs, exact resume, determinism, and every user error -> exit 2."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from ebeac.eval import cli as eval_cli
from ebeac.files import read_metrics
from ebeac.run import cli
from ebeac.run.trainer import Trainer

WALL_CLOCK = {"wall_s", "env_steps_per_s", "updates_per_s"}
TINY_FLAGS = [
    "--env", "ebeac_test/Count-v0", "--heuristics", "norm,first", "--learning-starts", "50", "--eval-every", "100",
    "--eval-episodes", "1", "--batch-size", "16", "--hidden", "16", "--skills", "2", "--no-progress",
]  # fmt: skip


def _train(tmp_path, *extra: str, name: str = "run") -> tuple[int, str]:
    run_dir = tmp_path / name
    return cli.main([*TINY_FLAGS, "--run-dir", str(run_dir), *extra]), str(run_dir)


def _rows(run_dir: str) -> list[dict[str, str]]:
    return [{k: v for k, v in r.items() if k not in WALL_CLOCK} for r in read_metrics(f"{run_dir}/metrics.csv")]


@pytest.mark.parametrize("algo", ["sac", "ebeac", "diayn", "ebeac-diayn"])
def test_train_writes_run_directory(fake_heuristics, tmp_path, algo):
    rc, run_dir = _train(tmp_path, "--algo", algo, "--total-steps", "200")
    assert rc == 0
    config = json.loads(open(f"{run_dir}/config.json").read())
    assert config["algo"] == algo and config["total_steps"] == 200 and config["hidden"] == 16
    assert config["epsilon"] == {"ebeac": 0.1, "ebeac-diayn": 0.2}.get(algo, 0.0)
    rows = read_metrics(f"{run_dir}/metrics.csv")
    assert [int(r["env_steps"]) for r in rows] == [100, 200]
    header = rows[0].keys()
    for col in ("episodes", "wall_s", "train_return", "w_s", "w_z", "entropy_pi_s", "q_loss_pi_s", "pi_loss_pi_s",
                "pi_z_fraction", "env_steps_per_s", "updates_per_s", "eval_pi_s_success", "eval_pi_s_return",
                "eval_headline_success"):  # fmt: skip
        assert col in header, col
    if algo.startswith("ebeac"):
        assert {"eval_pi_z_success", "eval_pi_z_return", "entropy_pi_z", "q_loss_pi_z"} <= set(header)
        assert float(rows[-1]["w_z"]) > 0
        assert float(rows[-1]["w_z"]) != pytest.approx(config["init_temperature"])  # π_z's temperature moved
    if "diayn" in algo:
        assert {"eval_pi_s_c0_return", "eval_pi_s_c1_return", "disc_loss"} <= set(header)
    assert float(rows[-1]["w_s"]) != pytest.approx(config["init_temperature"])  # π_s's temperature moved
    assert _tb_files(run_dir)
    from pathlib import Path

    from ebeac.analysis.runs import training_returns

    steps, _ = training_returns(Path(run_dir))  # every training episode is in the TensorBoard events
    assert len(steps) == int(rows[-1]["episodes"]) and steps.max() <= 200
    state = torch.load(f"{run_dir}/checkpoints/state.pt", weights_only=True)
    assert state["meta"]["env_steps"] == 200 and len(state["buffer"]["rows"]["r"]) == 200


def _tb_files(run_dir: str) -> list[str]:
    import os

    return [f for f in os.listdir(run_dir) if f.startswith("events")]


def test_resume_reproduces_uninterrupted_run(fake_heuristics, tmp_path):
    flags = ["--algo", "ebeac-diayn", "--eval-every", "60"]
    rc, full = _train(tmp_path, *flags, "--total-steps", "240", name="full")
    assert rc == 0
    rc, part = _train(tmp_path, *flags, "--total-steps", "120", name="part")
    assert rc == 0
    assert cli.main(["--resume", part, "--total-steps", "240", "--no-progress"]) == 0
    assert len(_rows(full)) == 4
    assert _rows(part) == _rows(full)
    assert json.loads(open(f"{part}/config.json").read())["total_steps"] == 240
    # machines.csv: one row per start of training, naming the env step it started from and this CPU
    from ebeac.machine import cpu_model, read_machines

    starts = read_machines(part)
    assert [int(r["env_steps"]) for r in starts] == [0, 120]
    assert {r["cpu"] for r in starts} == {cpu_model()} and all(int(r["cores"]) >= 1 for r in starts)
    assert [int(r["env_steps"]) for r in read_machines(full)] == [0]
    # ebeac-report lists them: which CPU trained which steps
    from ebeac.analysis.cli import report_main

    assert report_main([part, "--out", str(tmp_path / "report")]) == 0
    machines = (tmp_path / "report" / "machines.md").read_text()
    assert f"{cpu_model()}" in machines and "steps 0–120" in machines and "steps 120–240" in machines


def test_same_seed_gives_identical_first_200_updates(fake_heuristics, tiny):
    def losses_of(config):
        seen: list[torch.Tensor] = []
        Trainer(config, on_update=lambda i, info: seen.append(torch.stack([info[k] for k in sorted(info)]))).train()
        return torch.stack(seen)

    a = losses_of(tiny(algo="ebeac", total_steps=250, eval_episodes=0))
    b = losses_of(tiny(algo="ebeac", total_steps=250, eval_episodes=0))
    c = losses_of(tiny(algo="ebeac", total_steps=250, eval_episodes=0, seed=2))
    assert a.shape[0] == 201
    assert torch.equal(a[:200], b[:200])
    assert not torch.equal(a[:200], c[:200])


def test_preset_smoke_and_epsilon_default(fake_heuristics, tmp_path, monkeypatch):
    from ebeac.config import PRESETS

    captured = {}
    monkeypatch.setattr(Trainer, "train", lambda self: captured.setdefault("cfg", self.config) and {})
    assert cli.main(["--preset", "smoke", "--env", "ebeac_test/Count-v0", "--heuristics", "norm",
                     "--algo", "ebeac-diayn", "--run-dir", str(tmp_path / "p")]) == 0  # fmt: skip
    cfg = captured["cfg"]
    assert cfg.total_steps == PRESETS["smoke"]["total_steps"] and cfg.eval_episodes == 1
    assert cfg.epsilon == 0.2 and cfg.env_id == "ebeac_test/Count-v0"


def test_help_is_plain_text_and_lists_every_preset(capsys, monkeypatch):
    from ebeac.config import PRESETS

    monkeypatch.setitem(PRESETS, "demo", {"hidden": 8, "device": "cpu"})  # the help follows the dict
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    assert "``" not in out and ":class:" not in out and ":meth:" not in out and ":attr:" not in out
    assert "Learner: sac | ebeac" in " ".join(out.split())
    squeezed = "".join(out.split())  # argparse wraps lines (also at hyphens)
    for name, values in PRESETS.items():
        assert f"{name}:" in squeezed, name
        for key, value in values.items():
            assert f"{key}={value}" in squeezed, (name, key)


def _error_line(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


@pytest.mark.parametrize(
    "flags,needle",
    [
        (["--algo", "ppo"], "invalid choice"),
        (["--env", "NoSuchEnv-v9"], "unknown environment"),
        (["--env", "nosuchpkg/Env-v0"], "nosuchpkg"),
        (["--heuristics", "norm,bogus"], "valid: norm, first, sign, gap"),
        (["--heuristics", "norm,norm"], "repeated"),
        (["--epsilon", "1.5"], "epsilon must be in [0, 1]"),
        (["--epsilon", "-0.1"], "epsilon must be in [0, 1]"),
        (["--algo", "sac", "--epsilon", "0.5"], "epsilon applies to the EBE-AC algos only"),
        (["--algo", "ebeac", "--heuristics", ""], "non-empty --heuristics"),
        (["--total-steps", "abc"], "invalid int value"),
        (["--matmul-precision", "low"], "valid: highest, high, medium"),
        (["--collectors", "2", "--num-envs", "2"], "replaces num_envs > 1 and overlap"),
        (["--collectors", "-1"], "need collectors >= 0"),
        (["--actor-lr", "-1"], "actor_lr must be > 0"),
        (["--critic-lr", "nan"], "critic_lr must be a finite number"),
        (["--seed", "-1"], "need seed >= 0"),
        (["--eval-seed-offset", "-1000000"], "seed + eval_seed_offset >= 0"),
        (["--utd", "inf"], "utd must be a finite number"),
        (["--init-temperature", "nan"], "init_temperature must be a finite number"),
        (["--target-entropy", "nan"], "target_entropy must be a finite number"),
        (["--run-dir", "/dev/null"], "is a file; give a folder"),
        (["--run-dir", "/dev/null/run"], "/dev/null/run: cannot create the run folder or its .lock file (Not a dir"),
    ],
)
def test_bad_input_exits_2_with_one_line(fake_heuristics, tmp_path, capsys, flags, needle):
    with pytest.raises(SystemExit) as exc:  # argparse errors exit directly
        raise SystemExit(_train(tmp_path, "--algo", "ebeac", *flags)[0])
    assert exc.value.code == 2
    assert needle in _error_line(capsys)


def test_a_run_without_its_checkpoint_is_not_overwritten(fake_heuristics, tmp_path, capsys):
    """A folder with a run's records and no checkpoint (a committed trial copy, a run killed before its first
    checkpoint) is refused as a new run's --run-dir with one line, and every file in it stays as it was."""
    import shutil

    rc, run_dir = _train(tmp_path, "--algo", "ebeac", "--total-steps", "100")
    assert rc == 0
    shutil.rmtree(f"{run_dir}/checkpoints")
    before = {p: p.read_bytes() for p in Path(run_dir).rglob("*") if p.is_file() and p.name != ".lock"}
    assert {"config.json", "metrics.csv"} <= {p.name for p in before}
    capsys.readouterr()
    rc, _ = _train(tmp_path, "--algo", "sac", "--total-steps", "100")
    assert rc == 2
    assert f"{run_dir} already holds a run's files (config.json, metrics.csv" in _error_line(capsys)
    assert {p: p.read_bytes() for p in Path(run_dir).rglob("*") if p.is_file() and p.name != ".lock"} == before


def test_bad_checkpoints_exit_2(fake_heuristics, tmp_path, capsys):
    rc, run_dir = _train(tmp_path, "--algo", "ebeac", "--total-steps", "100")
    assert rc == 0
    capsys.readouterr()
    assert cli.main(["--resume", run_dir, "--env", "ebeac_test/NanReward-v0"]) == 2
    assert "env_id" in _error_line(capsys)
    assert cli.main(["--resume", run_dir, "--heuristics", "norm,sign"]) == 2
    assert "heuristics" in _error_line(capsys)
    assert cli.main(["--resume", run_dir, "--batch-size", "8"]) == 2
    assert "cannot change batch_size" in _error_line(capsys)
    assert cli.main(["--resume", str(tmp_path / "missing")]) == 2
    _error_line(capsys)
    rc, _ = _train(tmp_path, "--algo", "ebeac", "--total-steps", "100")  # same run dir again without --resume
    assert rc == 2 and "--resume" in _error_line(capsys)
    with open(f"{run_dir}/checkpoints/state.pt", "r+b") as f:
        f.seek(100)
        f.write(b"\x00garbage" * 64)
    assert cli.main(["--resume", run_dir, "--total-steps", "200"]) == 2
    assert "corrupt" in _error_line(capsys)
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    assert eval_cli.main([str(tmp_path / "junk.pt")]) == 2
    assert "corrupt" in _error_line(capsys)
    assert eval_cli.main([str(tmp_path / "junk.pt"), "--device", "bogus"]) == 2
    assert "bad --device 'bogus'" in _error_line(capsys)
    assert eval_cli.main([str(tmp_path / "junk.pt"), "--seed", "-5"]) == 2
    assert "--seed must be >= 0" in _error_line(capsys)


def test_non_finite_loss_stops_and_keeps_last_good_checkpoint(fake_heuristics, tmp_path, capsys):
    # The env's reward turns NaN after 120 training steps; the checkpoint at step 100 must survive.
    rc, run_dir = _train(tmp_path, "--algo", "sac", "--env", "ebeac_test/NanReward-v0", "--total-steps", "300")
    assert rc == 1
    assert "non-finite loss" in _error_line(capsys)
    state = torch.load(f"{run_dir}/checkpoints/state.pt", weights_only=True)
    assert state["meta"]["env_steps"] == 100
    assert not bool(state["agent"]["modules"]["nonfinite"])
    assert [int(r["env_steps"]) for r in read_metrics(f"{run_dir}/metrics.csv")] == [100]


def test_ebeac_eval_prints_table(fake_heuristics, tmp_path, capsys):
    rc, run_dir = _train(tmp_path, "--algo", "ebeac", "--total-steps", "100")
    assert rc == 0
    capsys.readouterr()
    assert eval_cli.main([run_dir, "--episodes", "3"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split()[:4] == ["policy", "episodes", "success", "return"]
    rows = {line.split()[0]: line.split() for line in out[1:]}
    assert set(rows) == {"pi_s", "pi_z"} and rows["pi_s"][1] == "3"
    assert 0.0 <= float(rows["pi_z"][2]) <= 1.0
    assert eval_cli.main([run_dir, "--episodes", "2", "--policy", "pi_z"]) == 0
    assert [line.split()[0] for line in capsys.readouterr().out.splitlines()[1:]] == ["pi_z"]
    assert eval_cli.main([run_dir, "--policy", "pi_q"]) == 2
    assert "pi_q" in _error_line(capsys)


def test_metrics_csv_is_rectangular(fake_heuristics, tmp_path):
    rc, run_dir = _train(tmp_path, "--algo", "ebeac", "--total-steps", "150", "--learning-starts", "120")
    assert rc == 0
    with open(f"{run_dir}/metrics.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert len({len(r) for r in rows}) == 1 and len(rows) == 3  # header + steps 100, 150
    first = dict(zip(rows[0], rows[1], strict=True))
    assert first["q_loss_pi_s"] == "nan" and first["updates"] == "0"  # no update before learning_starts


def test_collectors_keep_the_update_count_and_stay_exact(fake_heuristics, tiny, tmp_path):
    """--collectors 2 --collect-chunk 10: the same number of updates as sequential collection, each seeing a
    buffer of whole rounds (2 × 10 rows), done while the next round is collected with the weights from before
    them; the buffer holds two interleaved streams of valid transitions; deterministic and exactly resumable."""

    def schedule(config):
        trainer = Trainer(config)
        sizes: list[int] = []
        trainer.on_update = lambda i, info: sizes.append(len(trainer.buffer))
        buffer = trainer.buffer
        trainer.train()
        return sizes, buffer

    seq_sizes, _ = schedule(tiny(algo="ebeac", total_steps=200, eval_episodes=0))
    sizes, buffer = schedule(tiny(algo="ebeac", total_steps=200, eval_episodes=0, collectors=2, collect_chunk=10))
    assert len(sizes) == len(seq_sizes) == 151  # updates from env step 50 (learning_starts) to 200
    assert sizes == sorted(sizes) and {size % 20 for size in sizes} == {0}  # only whole rounds are visible
    assert sizes[0] == 60 and sizes[-1] == 200  # the round that crossed step 50 is the first one learned from
    # Round r holds collector 0's 10 steps, then collector 1's: within each, s' of a step is s of the next one
    # unless that step ended an episode (CountEnv: 6 steps, or terminated at t = 4).
    s, next_s, term = buffer.column("s"), buffer.column("next_s"), buffer.column("terminated")
    streams = [np.concatenate([np.arange(r * 20 + w * 10, r * 20 + w * 10 + 10) for r in range(10)]) for w in (0, 1)]
    for rows in streams:
        for a, b in zip(rows[:-1], rows[1:], strict=True):
            t_next = round(float(next_s[a, 0]) * 10)
            if term[a] == 0 and t_next < 6 and b % 100 != 0:  # not an episode end, nor a segment boundary
                np.testing.assert_array_equal(next_s[a], s[b])
    assert not np.array_equal(s[streams[0][:10]], s[streams[1][:10]])  # two different episodes
    flags = ["--algo", "ebeac-diayn", "--eval-every", "60", "--collectors", "2", "--collect-chunk", "7"]
    rc, full = _train(tmp_path, *flags, "--total-steps", "180", name="full")
    assert rc == 0
    rc, again = _train(tmp_path, *flags, "--total-steps", "180", name="again")
    assert rc == 0
    rc, part = _train(tmp_path, *flags, "--total-steps", "120", name="part")
    assert rc == 0 and cli.main(["--resume", part, "--total-steps", "180", "--no-progress"]) == 0
    assert _rows(full) == _rows(again) == _rows(part)
    assert [int(r["env_steps"]) for r in _rows(full)] == [60, 120, 180]
    _, seq = _train(tmp_path, "--algo", "ebeac-diayn", "--eval-every", "60", "--total-steps", "180", name="seq")
    assert _rows(full) != _rows(seq)


def test_a_failing_collector_is_reported(fake_heuristics, tiny):
    from ebeac.rollout.collectors import CollectorError

    with pytest.raises(CollectorError, match="collector 0 failed"):
        Trainer(tiny(algo="sac", env_id="ebeac_test/Broken-v0", collectors=1)).train()


def test_overlap_acts_one_update_behind_and_stays_exact(fake_heuristics, tiny, tmp_path):
    """--overlap: each update sees the same buffer as in sequential training, the same number of updates happens,
    but the action of step t + 1 is chosen before (not after) the update owed for step t; and the run is
    deterministic and exactly resumable."""

    def schedule(config):
        trainer = Trainer(config)
        sizes: list[int] = []
        updates_at_act: list[int] = []
        act = trainer.agent.act

        def recording_act(*args, **kwargs):
            updates_at_act.append(trainer.counters["updates"])
            return act(*args, **kwargs)

        trainer.agent.act = recording_act
        trainer.on_update = lambda i, info: sizes.append(len(trainer.buffer))
        trainer.train()
        return sizes, updates_at_act

    seq_sizes, seq_acts = schedule(tiny(algo="ebeac", total_steps=200, eval_episodes=0))
    ovl_sizes, ovl_acts = schedule(tiny(algo="ebeac", total_steps=200, eval_episodes=0, overlap=True))
    assert len(seq_sizes) == 151  # one update per step from step 50 (learning_starts) to 200
    assert ovl_sizes == seq_sizes  # the same data at every update
    assert len(seq_acts) == len(ovl_acts) == 150  # policy actions for steps 51..200
    assert seq_acts == list(range(1, 151))
    # one update behind, except right after the segment boundary at step 100 (the last step's update is done
    # before evaluation, so each segment starts level)
    assert ovl_acts == [n if i == 50 else n - 1 for i, n in enumerate(seq_acts)]
    flags = ["--algo", "ebeac", "--eval-every", "60", "--overlap"]
    rc, full = _train(tmp_path, *flags, "--total-steps", "180", name="full")
    assert rc == 0
    rc, again = _train(tmp_path, *flags, "--total-steps", "180", name="again")
    assert rc == 0
    rc, part = _train(tmp_path, *flags, "--total-steps", "120", name="part")
    assert rc == 0 and cli.main(["--resume", part, "--total-steps", "180", "--no-progress"]) == 0
    assert _rows(full) == _rows(again) == _rows(part)
    _, seq = _train(tmp_path, "--algo", "ebeac", "--eval-every", "60", "--total-steps", "180", name="seq")
    assert _rows(full) != _rows(seq)  # a different (equally valid) schedule


@pytest.mark.parametrize(
    "program, argv, needle",
    [
        ("ebeac-eval", ["run", "--episodes", "ten"], "argument --episodes: invalid int value: 'ten'"),
        ("ebeac-sweep", ["--max-trials", "x"], "argument --max-trials: invalid int value: 'x'"),
        ("ebeac-report", [], "the following arguments are required: runs"),
        ("ebeac-plot", ["r", "--bogus"], "unrecognized arguments: --bogus"),
        ("ebeac-expert", ["--env", "bogus"], "argument --env: invalid choice: 'bogus'"),
    ],
)
def test_every_programs_flag_errors_are_one_line(capsys, program, argv, needle):
    """As ebeac-train's: argparse's errors are one line (no usage block), exit status 2."""
    from drake_env.scripted import main as expert_main
    from ebeac.analysis.cli import plot_main, report_main
    from ebeac.run.sweep_cli import main as sweep_main

    main = {"ebeac-eval": eval_cli.main, "ebeac-sweep": sweep_main, "ebeac-report": report_main,
            "ebeac-plot": plot_main, "ebeac-expert": expert_main}[program]  # fmt: skip
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert _error_line(capsys).startswith(f"{program}: error: {needle}")
