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
from ebeac.eval.cli import main as eval_main
from ebeac.run.trainer import Trainer
from tests.browser import screenshot
from tests.hardware import bf16_matmul_hardware, cpu_name, medium_matmul_effect
from tests.test_replay import scene_pixels

ENV = TrainConfig().env_id
"""The default env, which the run below trains on (no ``env_id`` given), as a user's run does."""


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
        counts = scene_pixels(screenshot(replay, tmp_path / "shot2.png", settle_ms=8000))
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
    env = heuristics.HeuristicObservation(gym.make(ENV), spec)
    obs, _ = env.reset(seed=0)
    for policy in ("pi_s", "pi_z"):
        action = agent.act(obs, deterministic=True, policy=policy)
        assert action.shape == (4,) and env.action_space.contains(action.astype(np.float32))
    assert np.array_equal(agent.act(obs), agent.act(obs))  # deterministic
    envs = gym.vector.SyncVectorEnv([lambda: heuristics.HeuristicObservation(gym.make(ENV), spec) for _ in range(2)])
    batch, _ = envs.reset(seed=[0, 1])
    actions = agent.act(batch, policy="pi_z")
    assert actions.shape == (2, 4)
    np.testing.assert_allclose(actions[0], agent.act(obs, policy="pi_z"), atol=1e-6)  # env 0 has the same seed
    envs.step(actions)
    envs.close()
    env.close()


def test_q_value_is_the_min_of_the_policys_twin_critics(run_dir):
    """Policy.q_value against the critics read directly (each policy's own twin pair, then the min)."""
    import torch

    agent = load_agent(run_dir)
    env = heuristics.HeuristicObservation(gym.make(ENV), "distance,alignment,grasp")
    obs, _ = env.reset(seed=3)
    env.close()
    a = agent.act(obs, policy="pi_z")
    x = agent.agent.joint_input(torch.as_tensor(obs["state"])[None], torch.as_tensor(obs["heuristic"])[None], None)
    for k, policy in enumerate(("pi_s", "pi_z")):
        with torch.no_grad():
            q = agent.agent.critics(x, torch.as_tensor(a)[None].expand(4, -1, -1))
        twins = [q[2 * k + j, 0, 0] for j in (0, 1)]
        assert agent.q_value(obs, a, policy) == pytest.approx(min(float(t) for t in twins), rel=1e-6)


class _ConstantPolicy:
    """Stands in for ebeac.eval.policy.Policy: one policy, every Q is ``q``."""

    policies, skills = ("pi_s",), 0

    def __init__(self, q, gamma, skills=0):
        self.q, self.skills = q, skills
        self.config = TrainConfig(gamma=gamma)

    def act(self, obs, deterministic=True, policy="pi_s", skill=0):
        return np.zeros(1, np.float32)

    def q_value(self, obs, action, policy="pi_s", skill=0):
        return self.q


class _RewardOne(gym.Env):
    observation_space = gym.spaces.Box(-1, 1, (1,))
    action_space = gym.spaces.Box(-1, 1, (1,))

    def reset(self, seed=None, options=None):
        return np.zeros(1, np.float32), {}

    def step(self, action):
        return np.zeros(1, np.float32), 1.0, False, False, {}


def test_q_check_returns_are_the_closed_form_geometric_sums():
    """Reward 1 per step, never terminating, cut at L = q_check_steps(γ, H): for t < H the return that followed is
    (1 − γ^(L−t)) / (1 − γ) + γ^(L−t)·Q (the critic bootstraps the cut), the tail weight γ^(L−H) is ≤ 1%, only
    H steps per episode are compared; discounted_returns equals the plain double sum; DIAYN agents are refused."""
    from gymnasium.wrappers import TimeLimit

    from ebeac.eval.qcheck import discounted_returns, q_check, q_check_steps

    gamma, horizon, q = 0.9, 7, 3.0
    steps = q_check_steps(gamma, horizon)
    assert gamma ** (steps - horizon) <= 0.01 < gamma ** (steps - horizon - 1)
    checks = q_check(_ConstantPolicy(q, gamma), TimeLimit(_RewardOne(), steps), 2, 0, horizon)
    t = np.arange(horizon)
    expected = (1 - gamma ** (steps - t)) / (1 - gamma) + gamma ** (steps - t) * q
    np.testing.assert_allclose(checks["pi_s"].g, np.concatenate([expected, expected]), rtol=1e-12)
    assert checks["pi_s"].start == [0, horizon] and checks["pi_s"].summary()["bias"] == pytest.approx(
        q - expected.mean()
    )
    rewards = np.random.default_rng(0).normal(size=12)
    naive = [sum(gamma**k * rewards[i + k] for k in range(12 - i)) + gamma ** (12 - i) * 5.0 for i in range(12)]
    np.testing.assert_allclose(discounted_returns(rewards, gamma, 5.0), naive, rtol=1e-12)
    with pytest.raises(ValueError, match="DIAYN"):
        q_check(_ConstantPolicy(q, gamma, skills=2), _RewardOne(), 1, 0, horizon)


def test_ebeac_eval_q_check_prints_both_critics(run_dir, capsys):
    assert eval_main([str(run_dir), "--episodes", "1", "--q-check"]) == 0
    out = capsys.readouterr().out
    table = out.split("critic check")[1].splitlines()
    assert table[1].split()[:3] == ["policy", "steps", "Q"]
    assert [line.split()[0] for line in table[2:4]] == ["pi_s", "pi_z"]
    assert all(0 < int(line.split()[1]) <= 100 for line in table[2:4])  # at most the 100-step time limit compared


def test_evaluation_under_the_runs_numerics_reproduces_its_own_final_evaluation(tmp_path, capsys):
    """A run trained with bf16 matmul inputs: evaluated again under run_numerics (ebeac-eval's setting: the run's
    thread count and matmul precision), its final checkpoint returns exactly what its last metrics row holds; in
    float32 it does not where the CPU has bf16 hardware (so the setting matters), and it does, bit for bit, where medium
    changes no matmul (AVX2-only EPYC); where medium picks another float32 kernel (AVX512-BF16 EPYC), each action on
    the states of an evaluation episode agrees within 1e-4, far below bf16's rounding; the process's torch settings
    come back afterwards; ebeac-eval prints the same."""
    import csv

    import torch

    from ebeac.eval.evaluate import evaluate_policy, run_episode
    from ebeac.rollout.envs import make_env
    from ebeac.torch_setup import run_numerics

    run = tmp_path / "run"
    # default widths, so that bf16 matmuls are in play
    cfg = TrainConfig(algo="ebeac", total_steps=300, learning_starts=100, eval_every=300, eval_episodes=3,
                      batch_size=32, matmul_precision="medium", replays=False, progress=False, tensorboard=False,
                      run_dir=str(run))  # fmt: skip
    Trainer(cfg).train()
    torch.set_float32_matmul_precision("highest")
    with open(run / "metrics.csv") as f:
        last = list(csv.DictReader(f))[-1]
    policy = load_agent(run)
    env = make_env(cfg.env_id, cfg.effective_heuristics)
    base = cfg.seed + cfg.eval_seed_offset
    try:
        with run_numerics(policy.config):
            again = evaluate_policy(policy, env, 3, base)
        float32 = evaluate_policy(policy, env, 3, base)
        states = []  # the observations π_s acts on in its first float32 evaluation episode, reset's included
        run_episode(env, lambda o: (states.append(o), policy.act(o))[1], base)
    finally:
        env.close()
    for name in ("pi_s", "pi_z"):
        assert again[name].mean_return == float(last[f"eval_{name}_return"])
    differs = any(float32[n].mean_return != again[n].mean_return for n in ("pi_s", "pi_z"))
    if bf16_matmul_hardware():
        assert differs, "bf16 matmul inputs changed no return: the run's precision was not in effect"
    elif medium_matmul_effect() == 0.0:  # medium is float32 itself here, so float32 must give the same returns
        assert not differs, f"medium and float32 disagree on {cpu_name()}, where medium changes no matmul"
    else:  # medium picks another float32 kernel here: each action agrees within 1e-4 (float32 rounding gives about
        # 3e-7 here, the weights rounded to bf16 about 4e-3; actions lie in [-1, 1]). The returns need not agree: 100
        # steps of contact dynamics can carry a change of that size into a different episode (seen on an AMD EPYC of
        # family 26: 0.51 on a return of 20.7). So both policies' actions on those states are compared, each
        # computed once under the run's numerics and once in float32
        for n in ("pi_s", "pi_z"):
            with run_numerics(policy.config):
                medium = np.array([policy.act(o, True, n) for o in states])
            exact = np.array([policy.act(o, True, n) for o in states])
            gap = float(np.abs(medium - exact).max())
            assert gap <= 1e-4, (n, gap, cpu_name())
    assert torch.get_float32_matmul_precision() == "highest"
    assert eval_main([str(run), "--episodes", "3"]) == 0
    rows = {line.split()[0]: line.split() for line in capsys.readouterr().out.splitlines()[1:]}
    assert rows["pi_s"][3] == f"{again['pi_s'].mean_return:.2f}"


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
