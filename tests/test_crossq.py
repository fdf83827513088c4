"""CrossQ (``--algo crossq``): its loss against a hand computation, batch renormalisation, one joint critic pass per
update, no targets, and the trainer, checkpoints, resume, collectors and evaluation through the Learner seam."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from numpy.testing import assert_allclose

from ebeac.algos import losses, registry
from ebeac.algos.crossq import BRN_MOMENTUM, BRN_WARMUP_UPDATES, BatchRenorm, CrossQ, RenormCritic
from ebeac.algos.learner import Learner, make_learner
from ebeac.config import TrainConfig
from ebeac.files import read_metrics
from ebeac.rollout.buffer import ReplayBuffer
from ebeac.run.trainer import Trainer


def test_critic_loss_bootstraps_from_the_joint_pass_under_a_stop_gradient():
    g = torch.Generator().manual_seed(0)
    b = 5
    q_joint = torch.randn(2, 2 * b, generator=g, requires_grad=True)
    r, term = torch.randn(b, generator=g), (torch.rand(b, generator=g) < 0.3).float()
    next_log_pi, alpha, gamma = torch.randn(b, generator=g), torch.tensor(0.2), 0.9
    loss, info = losses.crossq_critic_loss(q_joint, r, term, gamma, next_log_pi, alpha)
    q, q_next = q_joint.detach()[:, :b].numpy(), q_joint.detach()[:, b:].numpy()
    y = r.numpy() + gamma * (1 - term.numpy()) * (q_next.min(axis=0) - 0.2 * next_log_pi.numpy())
    expected = sum(0.5 * np.mean((q[k] - y) ** 2) for k in range(2))
    assert_allclose(loss.item(), expected, rtol=1e-6)
    assert_allclose(info["q_mean"].item(), q.mean(), rtol=1e-6)
    loss.backward()
    assert torch.count_nonzero(q_joint.grad[:, b:]) == 0 and torch.count_nonzero(q_joint.grad[:, :b]) == 2 * b


def test_batch_renorm_normalises_a_batch_and_tracks_running_statistics():
    norm = BatchRenorm(3)
    x = torch.randn(64, 3) * torch.tensor([1.0, 5.0, 0.1]) + torch.tensor([2.0, -1.0, 0.5])
    y = norm(x, train=True)
    assert_allclose(y.mean(0).detach().numpy(), 0.0, atol=1e-5)
    assert_allclose(y.std(0, unbiased=False).detach().numpy(), 1.0, rtol=2e-3, atol=0.06)  # eps = 1e-3
    assert_allclose(norm.mean[0, 0].numpy(), BRN_MOMENTUM * x.mean(0).numpy(), rtol=1e-5)
    assert_allclose(norm.var[0, 0].numpy(), 1 - BRN_MOMENTUM + BRN_MOMENTUM * x.var(0).numpy(), rtol=1e-5)
    with torch.no_grad():
        expected = (x - norm.mean[0]) / torch.sqrt(norm.var[0] + norm.eps)
    assert_allclose(norm(x, train=False).detach().numpy(), expected.numpy(), rtol=1e-5, atol=1e-6)


def test_batch_renorm_after_warm_up_corrects_by_r_and_d_with_their_clips():
    """After ``BRN_WARMUP_UPDATES`` training calls: x̂ = (x − μ_B)/σ_B · r + d against numpy, with
    r = clip(σ_B/σ, 1/3, 3) and d = clip((μ_B − μ)/σ, −5, 5). The second column hits no clip (r = 0.5, d = 0.3), the
    third both lower ones (r = 0.1 → 1/3, d = −9.5 → −5), the fourth both upper ones (r ≈ 9.5 → 3, d ≈ 9.5 → 5)."""
    norm = BatchRenorm(4)
    mean, var = np.array([0.0, -2.0, 10.0, 0.0]), np.array([1.0, 100.0, 1.0, 0.01])
    with torch.no_grad():
        norm.steps.fill_(BRN_WARMUP_UPDATES)
        norm.mean.copy_(torch.tensor(mean, dtype=torch.float32).view(1, 1, 4))
        norm.var.copy_(torch.tensor(var, dtype=torch.float32).view(1, 1, 4))
    rng = np.random.default_rng(0)
    z = rng.normal(size=(256, 4))
    z = (z - z.mean(0)) / z.std(0)  # exactly mean 0, std 1 per column
    x = z * np.array([1.0, 5.0, 0.1, 1.0]) + np.array([0.5, 1.0, 0.5, 1.0])
    y = norm(torch.tensor(x, dtype=torch.float32), train=True).detach().numpy()
    eps = norm.eps
    std_b, std = np.sqrt(x.var(0) + eps), np.sqrt(var + eps)
    r, d = np.clip(std_b / std, 1 / 3, 3), np.clip((x.mean(0) - mean) / std, -5, 5)
    assert_allclose(r, [1.0, np.sqrt(25 + eps) / np.sqrt(100 + eps), 1 / 3, 3.0], rtol=1e-6)
    assert_allclose(d[1:], [3 / np.sqrt(100 + eps), -5.0, 5.0], rtol=1e-6)
    assert std_b[3] / std[3] > 9 and (x.mean(0)[3] - mean[3]) / std[3] > 9  # the upper clips are needed
    assert_allclose(y, (x - x.mean(0)) / std_b * r + d, rtol=1e-4, atol=1e-5)
    # the plain batch normalisation of the warm-up would differ by far more than that
    assert np.abs(y - (x - x.mean(0)) / std_b).max() > 1.0


def test_the_renormalised_twin_critics_are_independent():
    critic = RenormCritic(4, 2, 8, 2)
    x, a = torch.randn(10, 4), torch.randn(10, 2)
    q = critic(x, a, train=True)
    assert q.shape == (2, 10)
    q[0].sum().backward()
    assert all(torch.count_nonzero(w.grad[1]) == 0 for w in critic.weights)


def _learner(**overrides) -> CrossQ:
    config = TrainConfig(algo="crossq", hidden=16, batch_size=8, heuristics="", **overrides)
    learner = make_learner(config, 3, 0, -np.ones(2, np.float32), np.ones(2, np.float32))
    assert isinstance(learner, CrossQ) and isinstance(learner, Learner)
    return learner


def _batch(n: int = 8):
    rng = np.random.default_rng(0)
    buf = ReplayBuffer(64, 3, 0, 2, seed=0)
    buf.add(m=np.zeros(64, np.int64), s=rng.normal(size=(64, 3)), z=np.zeros((64, 0)), a=rng.uniform(-1, 1, (64, 2)),
            r=rng.normal(size=64), next_s=rng.normal(size=(64, 3)), next_z=np.zeros((64, 0)),
            terminated=np.zeros(64), skill=np.zeros(64, np.int64))  # fmt: skip
    return buf.sample(n)


def test_one_joint_critic_pass_per_update_and_no_target_networks():
    learner = _learner()
    calls = []
    learner.critic.register_forward_hook(
        lambda mod, args, kwargs, out: calls.append((args[0].shape[0], kwargs["train"])), with_kwargs=True
    )
    names = [n for n, _ in learner.named_modules()]
    assert not any("target" in n for n in names)
    learner.update(_batch())  # update 0: critic and actor
    assert calls[0] == (16, True)  # (s, a) and (s', a') in one training-mode pass
    assert calls[1:] == [(8, False)]  # the actor's loss reads the critic's running statistics
    calls.clear()
    info = learner.update(_batch())  # update 1: critic only
    assert calls == [(16, True)] and set(info) == set(learner.info_keys())
    assert registry.get("crossq").label(0.0, None) == "CrossQ" and not registry.get("crossq").needs_z


def test_actor_steps_every_third_update_with_beta1_one_half():
    learner = _learner()
    assert all(g["betas"] == (0.5, 0.999) for o in learner.optimizers().values() for g in o.param_groups)
    before = [p.detach().clone() for p in learner.actor.parameters()]
    changed = []
    for _ in range(4):
        learner.update(_batch())
        now = [p.detach().clone() for p in learner.actor.parameters()]
        changed.append(any(not torch.equal(a, b) for a, b in zip(before, now, strict=True)))
        before = now
    assert changed == [True, False, False, True]


def test_crossq_trains_resumes_exactly_and_evaluates(fake_heuristics, tiny):
    whole = tiny(algo="crossq", total_steps=300)
    row = Trainer(whole).train()
    assert row["env_steps"] == 300 and math.isfinite(row["q_loss_pi_s"]) and math.isnan(row["w_z"])
    part = tiny(algo="crossq", total_steps=200)
    Trainer(part).train()
    resumed = Trainer.resume(part.run_dir, overrides={"total_steps": 300}).train()
    a, b = read_metrics(whole.run_dir + "/metrics.csv"), read_metrics(part.run_dir + "/metrics.csv")
    drop = {"wall_s", "env_steps_per_s", "updates_per_s"}
    assert [{k: v for k, v in r.items() if k not in drop} for r in a] == [
        {k: v for k, v in r.items() if k not in drop} for r in b
    ]
    assert resumed["eval_headline_return"] == row["eval_headline_return"]


@pytest.mark.parametrize("extra", [{"collectors": 2, "collect_chunk": 10}, {"overlap": True}])
def test_crossq_collects_through_every_path(fake_heuristics, tiny, extra):
    row = Trainer(tiny(algo="crossq", total_steps=200, **extra)).train()
    assert row["env_steps"] == 200 and math.isfinite(row["q_loss_pi_s"])


def test_crossq_in_sweeps_and_reports():
    from ebeac.analysis.runs import algo_label
    from ebeac.run.sweep_grid import SweepSpec, grid

    trials = grid(SweepSpec(algos=["crossq", "sac"], heuristics=["distance"], seeds=[0, 1], config={}))
    assert [n for n, _ in trials] == ["crossq-s0", "sac-s0", "crossq-s1", "sac-s1"]  # seed-major
    assert trials[0][1].epsilon == 0.0 and trials[0][1].effective_heuristics == ""
    assert algo_label({"algo": "crossq", "epsilon": 0.0}) == "CrossQ"
