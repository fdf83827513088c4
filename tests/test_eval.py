"""Seeing and using a trained agent: ebeac-eval (table, video, HTML replay), training replays, the Python API
and Stable-Baselines3 interop."""

from __future__ import annotations

import warnings

import gymnasium as gym
import imageio.v2 as imageio
import numpy as np
import pytest

import drake_env  # noqa: F401
import heuristics
from ebeac import load_agent
from ebeac.config import TrainConfig
from ebeac.evaluate import main as eval_main
from ebeac.train import Trainer
from tests.browser import screenshot
from tests.test_replay import scene_pixels


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A tiny EBE-AC run on Pick-and-Lift that writes a replay and a video at its evaluation."""
    out = tmp_path_factory.mktemp("ebeac_run")
    cfg = TrainConfig(
        algo="ebeac",
        total_steps=200,
        learning_starts=100,
        eval_every=200,
        eval_episodes=1,
        hidden=32,
        batch_size=32,
        eval_video=True,
        progress=False,
        tensorboard=False,
        run_dir=str(out),
    )
    Trainer(cfg).train()
    return out


def test_training_writes_a_replay_and_a_video_per_evaluation(run_dir):
    (replay,) = sorted((run_dir / "replays").glob("step_*.html"))
    assert replay.name == "step_000000200.html" and replay.read_text(errors="ignore").lstrip().startswith("<!DOCTYPE")
    (video,) = sorted((run_dir / "videos").glob("step_*.mp4"))
    frames = imageio.mimread(video, memtest=False)
    assert len(frames) >= 2 and frames[0].shape == (480, 640, 3)


def test_ebeac_eval_table_video_and_replay(run_dir, tmp_path, capsys):
    video, replay = tmp_path / "ep.mp4", tmp_path / "ep.html"
    assert eval_main([str(run_dir), "--episodes", "2", "--video", str(video), "--replay", str(replay)]) == 0
    out = capsys.readouterr().out
    assert "pi_s" in out and "pi_z" in out and "success" in out and "stage" in out
    frames = imageio.mimread(video, memtest=False)
    # both policies' first episodes: a frame after reset and one per step (100-step episodes unless they succeed)
    assert len(frames) >= 2 * 2 and frames[0].shape == (480, 640, 3)
    html = replay.read_text()
    assert html.lstrip().startswith("<!DOCTYPE html>")
    counts = scene_pixels(screenshot(replay, tmp_path / "shot.png"))
    if counts["table"] < 0.05 * counts["total"]:  # a loaded machine can outrun the page: one slower retry
        counts = scene_pixels(screenshot(replay, tmp_path / "shot2.png", budget_ms=20000))
    # an untrained policy may hide or push the cube, so only the table and the robot are required here
    assert counts["table"] > 0.05 * counts["total"] and counts["robot"] > 500, counts


@pytest.mark.parametrize(
    "flags, needle",
    [(["--video", "x.gif"], ".mp4"), (["--replay", "x.txt"], ".html"), (["--episodes", "0"], "episodes")],
)
def test_ebeac_eval_bad_flags_exit_2(run_dir, capsys, flags, needle):
    assert eval_main([str(run_dir), *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


def test_load_agent_acts_on_single_and_vectorised_observations(run_dir):
    agent = load_agent(run_dir)
    spec = "distance,alignment,grasp"
    env = heuristics.HeuristicObservation(gym.make("drake_env/PickAndLift-v0"), spec)
    obs, _ = env.reset(seed=0)
    for policy in ("pi_s", "pi_z"):
        action = agent.act(obs, deterministic=True, policy=policy)
        assert action.shape == (4,) and env.action_space.contains(action.astype(np.float32))
    assert np.array_equal(agent.act(obs), agent.act(obs))  # deterministic
    envs = gym.vector.SyncVectorEnv(
        [lambda: heuristics.HeuristicObservation(gym.make("drake_env/PickAndLift-v0"), spec) for _ in range(2)]
    )
    batch, _ = envs.reset(seed=[0, 1])
    actions = agent.act(batch, policy="pi_z")
    assert actions.shape == (2, 4)
    np.testing.assert_allclose(actions[0], agent.act(obs, policy="pi_z"), atol=1e-6)  # env 0 has the same seed
    envs.step(actions)
    envs.close()
    env.close()


def test_sb3_check_env_and_sac_trains_1000_steps():
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env

    env = gym.make("drake_env/PickAndLift-v0")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, warn=True)
    assert [str(w.message) for w in caught if "stable_baselines3" in (w.filename or "")] == []
    model = sb3.SAC(
        "MlpPolicy", env, learning_starts=200, batch_size=64, policy_kwargs={"net_arch": [32, 32]}, seed=0, device="cpu"
    )
    model.learn(total_timesteps=1000)
    assert model.num_timesteps == 1000
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert action.shape == (4,)
    env.close()
