"""Learner API: replay buffer, env factory, collection (ε, autoreset, vector envs), config, load_agent."""

from __future__ import annotations

import dataclasses
import typing

import gymnasium as gym
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from ebeac.config import TrainConfig
from ebeac.eval.policy import load_agent
from ebeac.files import read_metrics
from ebeac.rollout.buffer import ReplayBuffer
from ebeac.rollout.envs import EnvSpecError, make_env, parse_heuristics
from ebeac.run.cli import field_docs
from ebeac.run.trainer import Trainer


def _fill(buf: ReplayBuffer, n: int, start: int = 0) -> None:
    idx = np.arange(start, start + n)
    buf.add(
        m=idx % 2,
        s=np.stack([idx, idx], 1).astype(np.float32),
        z=idx[:, None].astype(np.float32),
        a=np.zeros((n, 1), np.float32),
        r=idx.astype(np.float32),
        next_s=np.stack([idx + 1, idx + 1], 1).astype(np.float32),
        next_z=idx[:, None].astype(np.float32),
        terminated=np.zeros(n, np.float32),
        skill=np.zeros(n, np.int64),
    )


def test_buffer_rows_ring_and_seeded_sampling():
    buf = ReplayBuffer(10, 2, 1, 1, seed=0)
    _fill(buf, 7)
    _fill(buf, 6, start=7)  # wraps: rows 3..12 remain
    assert len(buf) == 10 and buf.pos == 3
    assert_array_equal(np.sort(buf.column("r")), np.arange(3, 13))
    assert_array_equal(buf.column("r"), np.arange(3, 13))  # oldest first
    batch = buf.sample(32)
    assert batch.s.shape == (32, 2) and batch.z.shape == (32, 1) and batch.m.dtype.is_floating_point is False
    assert_allclose(batch.next_s[:, 0].numpy(), batch.s[:, 0].numpy() + 1)  # rows stay aligned
    assert_array_equal(batch.m.numpy(), batch.r.numpy().astype(int) % 2)
    other = ReplayBuffer(10, 2, 1, 1, seed=0)
    _fill(other, 7)
    _fill(other, 6, start=7)
    other.sample(32)
    assert_array_equal(buf.sample_indices(50), other.sample_indices(50))  # own seeded generator


def test_buffer_state_dict_round_trip_reproduces_samples():
    buf = ReplayBuffer(8, 2, 1, 1, seed=5)
    _fill(buf, 11)
    buf.sample(4)
    state = buf.state_dict()
    restored = ReplayBuffer(8, 2, 1, 1, seed=999)
    restored.load_state_dict(state)
    for _ in range(3):
        a, b = buf.sample(6), restored.sample(6)
        for x, y in zip(a, b, strict=True):
            assert_array_equal(x.numpy(), y.numpy())
    with pytest.raises(ValueError):
        ReplayBuffer(8, 3, 1, 1, seed=0).load_state_dict(state)


def test_make_env_chooses_heuristic_wrapper(fake_heuristics):
    box = make_env("ebeac_test/Count-v0")
    assert isinstance(box.observation_space, gym.spaces.Box)
    env = make_env("ebeac_test/Count-v0", "norm,first")
    assert isinstance(env.observation_space, gym.spaces.Dict)
    obs, _ = env.reset(seed=0)
    assert_allclose(obs["heuristic"], [np.linalg.norm(obs["state"]), obs["state"][0]], rtol=1e-6)
    assert parse_heuristics("sign,norm") == ("sign", "norm")
    assert parse_heuristics("") == ()
    with pytest.raises(EnvSpecError, match="valid: norm, first, sign, gap"):
        parse_heuristics("norm,bogus")
    with pytest.raises(EnvSpecError, match="repeated"):
        parse_heuristics("norm,norm")


def test_config_fields_documented_and_hints_match_defaults():
    docs = field_docs(TrainConfig)
    hints = typing.get_type_hints(TrainConfig)
    for f in dataclasses.fields(TrainConfig):
        assert docs.get(f.name), f"field {f.name} has no docstring"
        default = f.default_factory() if f.default is dataclasses.MISSING else f.default
        base = typing.get_origin(hints[f.name]) or hints[f.name]
        if isinstance(base, type) and default is not None:
            assert isinstance(default, base), f"{f.name}: default {default!r} does not match {hints[f.name]}"
    assert TrainConfig(algo="ebeac").epsilon == 0.1
    assert TrainConfig(algo="ebeac-diayn").epsilon == 0.2
    assert TrainConfig(algo="ebeac-diayn", epsilon=0.5).epsilon == 0.5


@pytest.mark.parametrize("epsilon,expected", [(0.0, 0), (1.0, 1)])
def test_epsilon_extremes_select_the_collecting_policy(fake_heuristics, tiny, epsilon, expected):
    trainer = Trainer(tiny(algo="ebeac", epsilon=epsilon, total_steps=120, eval_episodes=0))
    trainer.train()
    m = trainer.buffer.column("m")
    assert len(m) == 120 and (m == expected).all()


def test_epsilon_fraction_and_metrics_column(fake_heuristics, tiny):
    trainer = Trainer(tiny(algo="ebeac", epsilon=0.3, total_steps=400, learning_starts=400, eval_every=400))
    row = trainer.train()
    frac = trainer.buffer.column("m").mean()
    assert 0.2 < frac < 0.4
    assert row["pi_z_fraction"] == pytest.approx(frac)


def _check_episode_boundaries(buf: ReplayBuffer, num_envs: int) -> int:
    """Per env stream: s'(t) = s(t+1) inside episodes; at episode ends s' is the final obs (t/10 = 0.4 or 0.6)."""
    s, ns, term = buf.column("s"), buf.column("next_s"), buf.column("terminated")
    ends = 0
    for e in range(num_envs):
        rows = np.arange(e, len(s), num_envs)
        for i, j in zip(rows[:-1], rows[1:], strict=True):
            if s[j][0] == 0.0:  # next row starts an episode: row i ended one (or a segment)
                assert ns[i][0] in (np.float32(0.4), np.float32(0.6))
                assert term[i] == (ns[i][0] == np.float32(0.4))  # termination at t=4, truncation at 6
                ends += 1
            else:
                assert_array_equal(ns[i], s[j])
                assert term[i] == 0
    return ends


@pytest.mark.parametrize("num_envs", [1, 2])
def test_collection_autoreset_final_obs_and_truncation(tiny, num_envs):
    trainer = Trainer(tiny(algo="sac", total_steps=120, num_envs=num_envs, eval_every=120, eval_episodes=0))
    trainer.train()
    assert len(trainer.buffer) == 120
    assert _check_episode_boundaries(trainer.buffer, num_envs) > 10
    assert trainer.counters["episodes"] > 10


def test_segment_boundary_cuts_episodes_as_truncation(tiny):
    """Choice for exact resume: every eval_every steps the envs are reset; the cut transition bootstraps.

    CountEnv ends an episode only where t reaches 4 (its coin) or 6, so a last row whose next t is another value was
    cut by the segment boundary, whatever flag the trainer stored. With eval_every = 45 (seeded) every segment ends
    mid-episode (next t = 0.3, 0.5, 0.1), which the test asserts before it checks the stored flags."""
    k = 45
    trainer = Trainer(tiny(algo="sac", total_steps=3 * k, eval_every=k, eval_episodes=0, learning_starts=200))
    trainer.train()
    s, ns, term = trainer.buffer.column("s"), trainer.buffer.column("next_s"), trainer.buffer.column("terminated")
    ends = (k - 1, 2 * k - 1, 3 * k - 1)
    cut = [ns[e][0] not in (np.float32(0.4), np.float32(0.6)) for e in ends]  # from the state, not from the flag
    assert all(cut), [float(ns[e][0]) for e in ends]
    for end in ends:
        assert term[end] == 0  # a cut episode is stored as a truncation (bootstrapped)
    for end in ends[:2]:
        assert s[end + 1][0] == 0.0  # a fresh episode starts each segment
    assert trainer.counters["segment"] == 3
    starts = int((s[:, 0] == 0.0).sum())
    assert trainer.counters["episodes"] == starts - len(ends)  # cut episodes are not counted


@pytest.mark.parametrize("algo", ["ebeac", "ebeac-diayn"])
def test_load_agent_acts_on_single_and_batched_obs(fake_heuristics, tiny, algo):
    cfg = tiny(algo=algo, total_steps=100)
    Trainer(cfg).train()
    agent = load_agent(cfg.run_dir)
    assert agent.policies == ("pi_s", "pi_z")
    env = make_env(cfg.env_id, cfg.heuristics)
    obs, _ = env.reset(seed=0)
    batch = {k: np.stack([obs[k], obs[k] * 0.5, obs[k] + 1]) for k in obs}
    for policy in ("pi_s", "pi_z"):
        a = agent.act(obs, policy=policy)
        assert a.shape == (2,) and np.all(np.abs(a) <= 1)
        assert_array_equal(a, agent.act(obs, policy=policy))  # deterministic
        b = agent.act(batch, policy=policy, skill=1)
        assert b.shape == (3, 2)
        assert_allclose(b[1], agent.act({k: v[1] for k, v in batch.items()}, policy=policy, skill=1), atol=1e-6)
        sampled = agent.act(obs, deterministic=False, policy=policy)
        assert sampled.shape == (2,) and not np.array_equal(sampled, a)
    assert_array_equal(agent.act(obs["state"], policy="pi_s"), agent.act(obs, policy="pi_s"))  # Box obs for π_s
    with pytest.raises(ValueError, match="heuristic"):
        agent.act(obs["state"], policy="pi_z")
    with pytest.raises(ValueError, match="unknown policy"):
        agent.act(obs, policy="pi_q")
    if algo == "ebeac-diayn":
        assert agent.skills == 2


def test_evaluation_is_reproducible(tiny):
    from ebeac.eval.evaluate import evaluate_policy

    cfg = tiny(algo="sac", total_steps=100)
    Trainer(cfg).train()
    agent = load_agent(cfg.run_dir)
    env = make_env(cfg.env_id)
    first = evaluate_policy(agent, env, 4, base_seed=123)
    second = evaluate_policy(agent, env, 4, base_seed=123)
    assert first["pi_s"].returns == second["pi_s"].returns and first["pi_s"].lengths == second["pi_s"].lengths
    shifted = evaluate_policy(agent, env, 4, base_seed=124)  # episode k is reset with seed base_seed + k
    assert shifted["pi_s"].returns[:3] == first["pi_s"].returns[1:]
    assert shifted["pi_s"].returns[3] != first["pi_s"].returns[0]
    assert set(first["pi_s"].successes) <= {0.0, 1.0}


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["sac", "ebeac"])
def test_agent_learns_target_task(fake_heuristics, tiny, algo):
    """Small learning test: deterministic return on a 1-D reach task rises from about −6 to above −2.5."""
    cfg = tiny(algo=algo, env_id="ebeac_test/Target-v0", heuristics="gap", total_steps=1200, learning_starts=200,
               eval_every=300, eval_episodes=10, hidden=32, batch_size=64, actor_lr=1e-3, critic_lr=1e-3,
               temperature_lr=1e-3)  # fmt: skip
    Trainer(cfg).train()
    rows = read_metrics(f"{cfg.run_dir}/metrics.csv")
    first, last = float(rows[0]["eval_headline_return"]), float(rows[-1]["eval_headline_return"])
    assert last > -2.5 and last > first + 2.0, (first, last)
    if algo == "ebeac":
        assert float(rows[-1]["eval_pi_z_return"]) > -2.5
        assert float(rows[-1]["eval_pi_z_success"]) >= 0.8
