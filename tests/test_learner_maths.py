"""Maths cross-checks for the learner: log-probs, entropies, fused critic, every loss against a hand computation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from numpy.testing import assert_allclose
from torch import distributions as D

from ebeac.algos import losses
from ebeac.algos.agent import Agent
from ebeac.algos.networks import Actor, TwinQ, polyak_update, squashed_gaussian_log_prob
from ebeac.config import TrainConfig
from ebeac.rollout.buffer import Batch
from tests.hardware import BF16_EFFECT, bf16_matmul_hardware, cpu_name, medium_matmul_effect


def _torch_squashed(mean, std, low, high):
    scale, bias = (high - low) / 2, (high + low) / 2
    transforms = [D.TanhTransform(), D.AffineTransform(bias, scale)]
    return D.Independent(D.TransformedDistribution(D.Normal(mean, std), transforms), 1)


@pytest.mark.parametrize("low,high", [(-1.0, 1.0), (-2.0, 2.0), (0.0, 3.0)])
def test_log_prob_matches_torch_transformed_distribution(low, high):
    g = torch.Generator().manual_seed(0)
    mean = torch.randn(64, 3, generator=g, dtype=torch.float64)
    log_std = torch.empty(64, 3, dtype=torch.float64).uniform_(-1.5, 0.5, generator=g)
    u = (mean + log_std.exp() * torch.randn(64, 3, generator=g, dtype=torch.float64)).clamp(-2.5, 2.5)
    lo, hi = torch.full((3,), low, dtype=torch.float64), torch.full((3,), high, dtype=torch.float64)
    action = (hi + lo) / 2 + (hi - lo) / 2 * torch.tanh(u)
    ours = squashed_gaussian_log_prob(mean, log_std, u, ((hi - lo) / 2).log())
    reference = _torch_squashed(mean, log_std.exp(), lo, hi).log_prob(action)
    assert_allclose(ours.numpy(), reference.numpy(), rtol=1e-7, atol=1e-7)


def test_actor_sample_log_prob_consistent_and_in_bounds():
    torch.manual_seed(0)
    actor = Actor(4, [-2.0, 0.0], [2.0, 1.0], hidden=16, depth=2)
    with torch.no_grad():
        actor.trunk[-1].bias[:2] = torch.tensor([30.0, -30.0])  # means far into the tanh tails
    x = torch.randn(512, 4)
    action, log_pi = actor.sample(x)
    assert action.shape == (512, 2) and log_pi.shape == (512,)
    assert (action[:, 0] >= -2).all() and (action[:, 0] <= 2).all()
    assert (action[:, 1] >= 0).all() and (action[:, 1] <= 1).all()
    assert torch.isfinite(log_pi).all()
    det = actor.deterministic(x)
    assert (det[:, 0] <= 2).all() and (det[:, 1] >= 0).all()
    # Away from the tails, re-evaluating the sampled action gives the same log-prob (one implementation).
    with torch.no_grad():
        actor.trunk[-1].bias.zero_()
    action, log_pi = actor.sample(x)
    assert_allclose(actor.log_prob(x, action).detach().numpy(), log_pi.detach().numpy(), rtol=1e-3, atol=1e-3)


def test_entropy_is_minus_mean_log_prob():
    """Monte Carlo −E[log π(a)] equals the differential entropy of the squashed density integrated on a grid."""
    mean, log_std = torch.tensor([[0.4]], dtype=torch.float64), torch.tensor([[math.log(0.8)]], dtype=torch.float64)
    g = torch.Generator().manual_seed(1)
    u = mean + log_std.exp() * torch.randn(200_000, 1, generator=g, dtype=torch.float64)
    mc_entropy = -squashed_gaussian_log_prob(mean, log_std, u, torch.zeros(1, dtype=torch.float64)).mean().item()
    a = np.linspace(-1 + 1e-9, 1 - 1e-9, 400_001)
    pre = np.arctanh(a)
    density = np.exp(-0.5 * ((pre - 0.4) / 0.8) ** 2) / (0.8 * math.sqrt(2 * math.pi)) / (1 - a**2)
    integrand = np.where(density > 0, -density * np.log(np.maximum(density, 1e-300)), 0.0)
    grid_entropy = float(np.sum((integrand[1:] + integrand[:-1]) / 2 * np.diff(a)))
    assert abs(np.sum((density[1:] + density[:-1]) / 2 * np.diff(a)) - 1) < 1e-3
    assert mc_entropy == pytest.approx(grid_entropy, abs=0.01)


def test_twin_q_equals_two_separate_mlps():
    torch.manual_seed(0)
    q = TwinQ(5, 2, hidden=8, depth=2)
    x, a = torch.randn(7, 5), torch.randn(7, 2)
    out = q(x, a)
    assert out.shape == (2, 7)
    for k in range(2):
        h = torch.cat([x, a], -1)
        for i, (w, b) in enumerate(zip(q.weights, q.biases, strict=True)):
            h = h @ w[k] + b[k, 0]
            h = torch.relu(h) if i < len(q.weights) - 1 else h
        assert_allclose(out[k].detach().numpy(), h.squeeze(-1).detach().numpy(), rtol=1e-5, atol=1e-6)
    assert not torch.allclose(out[0], out[1])  # the two members are initialised independently


def test_soft_q_target_by_hand():
    r, term = torch.tensor([1.0, 2.0]), torch.tensor([0.0, 1.0])
    min_q, log_pi = torch.tensor([4.0, 6.0]), torch.tensor([-1.0, 2.0])
    y = losses.soft_q_target(r, term, 0.5, min_q, log_pi, torch.tensor(0.5))
    assert_allclose(y.numpy(), [1 + 0.5 * (4 + 0.5), 2.0])
    # Eq. 12/20 weight (w_z - w_s) < 0: the entropy term flips sign.
    y = losses.soft_q_target(r, term, 0.5, min_q, log_pi, torch.tensor(-0.5))
    assert_allclose(y.numpy(), [1 + 0.5 * (4 - 0.5), 2.0])


def test_critic_loss_by_hand():
    q = torch.tensor([[1.0, 2.0], [3.0, 4.0]], requires_grad=True)
    loss, info = losses.critic_loss(q, torch.tensor([0.0, 1.0]))
    assert loss.item() == pytest.approx(0.5 * ((1 + 1) / 2 + (9 + 9) / 2))
    loss.backward()
    assert_allclose(q.grad.numpy(), [[0.5, 0.5], [1.5, 1.5]])  # d/dq of ½ mean (q − y)² = (q − y)/B
    assert info["q_mean"].item() == pytest.approx(2.5)


def test_actor_loss_by_hand():
    log_pi, min_q = torch.tensor([-1.0, 2.0]), torch.tensor([3.0, 5.0])
    loss, info = losses.actor_loss(log_pi, min_q, torch.tensor(-0.25))
    assert loss.item() == pytest.approx(((0.25 - 3) + (-0.5 - 5)) / 2)
    assert info["entropy"].item() == pytest.approx(-0.5)


def test_sac_temperature_loss_by_hand():
    log_alpha = torch.tensor([math.log(0.5)], requires_grad=True)
    loss, info = losses.sac_temperature_loss(log_alpha, torch.tensor([-1.0, -3.0]), target_entropy=-1.0)
    assert loss.item() == pytest.approx(-0.5 * ((-1 - 1) + (-3 - 1)) / 2)
    loss.backward()
    assert log_alpha.grad.item() == pytest.approx(1.5)  # entropy 2 > target −1: descent lowers α
    assert info["alpha"].item() == pytest.approx(0.5)


def test_ebeac_temperature_loss_by_hand():
    log_w = torch.tensor([math.log(0.5), math.log(2.0)], requires_grad=True)
    h_s, h_z = torch.tensor([1.0, 3.0]), torch.tensor([0.5, 0.5])
    loss, info = losses.ebeac_temperature_loss(log_w, h_s, h_z, delta=0.25, h_z_min=0.1)
    expected = np.mean(0.5 * (np.array([1.0, 3.0]) - 0.5 - 0.25) + 2.0 * (0.5 - 0.1))
    assert loss.item() == pytest.approx(expected)
    loss.backward()
    assert_allclose(log_w.grad.numpy(), [0.5 * 1.25, 2.0 * 0.4], rtol=1e-6)
    # δ = H_z = 0 is Eq. 19: E[w_s h_s + (w_z − w_s) h_z].
    loss19, _ = losses.ebeac_temperature_loss(log_w, h_s, h_z)
    assert loss19.item() == pytest.approx(np.mean(0.5 * np.array([1.0, 3.0]) + (2.0 - 0.5) * 0.5))
    assert info["w_s"].item() == pytest.approx(0.5) and info["w_z"].item() == pytest.approx(2.0)


@pytest.mark.parametrize("h_s,h_z,delta,h_z_min", [(2.0, 0.5, 0.0, 0.0), (0.0, 0.5, 0.0, 0.0), (1.0, 0.5, 1.0, 1.0)])
def test_temperature_gradient_signs(h_s, h_z, delta, h_z_min):
    log_w = torch.nn.Parameter(torch.zeros(2))
    opt = torch.optim.SGD([log_w], lr=0.1)
    loss, _ = losses.ebeac_temperature_loss(log_w, torch.full((4,), h_s), torch.full((4,), h_z), delta, h_z_min)
    loss.backward()
    opt.step()
    w_s, w_z = log_w.detach().exp().tolist()
    assert (w_s < 1.0) == (h_s > h_z + delta)  # w_s falls when h_s > h_z + δ, rises otherwise
    assert (w_z < 1.0) == (h_z > h_z_min)  # w_z falls when h_z > H_z, rises otherwise
    assert w_s != 1.0 and w_z != 1.0


def test_discriminator_loss_and_diayn_reward_by_hand():
    logits = torch.tensor([[0.0, math.log(3.0)], [math.log(3.0), 0.0]])  # q(c|s') = (1/4, 3/4) and (3/4, 1/4)
    skill = torch.tensor([1, 1])
    loss, info = losses.discriminator_loss(logits, skill)
    assert loss.item() == pytest.approx(-(math.log(0.75) + math.log(0.25)) / 2)
    assert info["disc_accuracy"].item() == pytest.approx(0.5)
    reward = losses.diayn_reward(torch.tensor([1.0, -1.0]), logits, skill, skills=2, lam=0.5)
    assert_allclose(
        reward.numpy(), [1 + 0.5 * (math.log(0.75) + math.log(2)), -1 + 0.5 * (math.log(0.25) + math.log(2))]
    )


def test_polyak_update_by_hand():
    src, tgt = torch.nn.Linear(2, 1), torch.nn.Linear(2, 1)
    with torch.no_grad():
        src.weight.fill_(1.0), src.bias.fill_(2.0), tgt.weight.fill_(0.0), tgt.bias.fill_(4.0)
    polyak_update(tgt, src, 0.25)
    assert_allclose(tgt.weight.detach().numpy(), [[0.25, 0.25]])
    assert_allclose(tgt.bias.detach().numpy(), [0.25 * 2 + 0.75 * 4])


def _batch(ds=3, dz=2, a=2, n=8, skills=2):
    g = torch.Generator().manual_seed(3)
    return Batch(
        m=torch.randint(0, 2, (n,), generator=g),
        s=torch.randn(n, ds, generator=g),
        z=torch.randn(n, dz, generator=g),
        a=torch.rand(n, a, generator=g) * 2 - 1,
        r=torch.randn(n, generator=g),
        next_s=torch.randn(n, ds, generator=g),
        next_z=torch.randn(n, dz, generator=g),
        terminated=torch.tensor([0.0, 1.0] * (n // 2)),
        skill=torch.randint(0, skills, (n,), generator=g),
    )


@pytest.mark.parametrize("algo", ["sac", "ebeac", "diayn", "ebeac-diayn"])
def test_update_info_keys_tensors_and_critic_untouched_by_actor_loss(algo):
    torch.manual_seed(0)
    cfg = TrainConfig(algo=algo, hidden=8, skills=2, heuristics="x")
    dz = 2 if algo.startswith("ebeac") else 0
    agent = Agent(cfg, 3, dz, [-1.0, -1.0], [1.0, 1.0])
    grads_seen = {"count": 0}
    for p in agent.critics.parameters():
        p.register_hook(lambda g: grads_seen.__setitem__("count", grads_seen["count"] + 1))
    n_critic_params = len(list(agent.critics.parameters()))
    targets_before = [p.clone() for p in agent.targets.parameters()]
    info = agent.update(_batch(dz=dz))
    assert sorted(info) == sorted(agent.info_keys())
    assert all(isinstance(v, torch.Tensor) and v.ndim == 0 and not v.requires_grad for v in info.values())
    assert grads_seen["count"] == n_critic_params  # one backward into the critics: the critic loss only
    assert all(not torch.equal(a, b) for a, b in zip(targets_before, agent.targets.parameters(), strict=True))
    assert not bool(agent.nonfinite)


def test_ebeac_entropy_weights_follow_eq_10_and_12():
    cfg = TrainConfig(algo="ebeac", hidden=8, heuristics="x")
    agent = Agent(cfg, 3, 2, [-1.0], [1.0])
    with torch.no_grad():
        agent.log_w.copy_(torch.tensor([math.log(0.3), math.log(0.1)]))
    w = agent.entropy_weights()
    assert w["pi_s"].item() == pytest.approx(0.3)
    assert w["pi_z"].item() == pytest.approx(0.1 - 0.3)  # may be negative: bounded exploration


def test_losses_match_the_recording():
    """Issue 5: the fast learner reproduces the eager learner's recorded updates (tests/loss_regression.py): 200 in
    float64, the first 50 in float32 (later float32 updates amplify rounding differences past any tight tolerance).

    Tolerance rtol 1e-4, atol 1e-5: fused kernels and batched matmuls reorder floating-point sums; a change of the
    maths or of the order of random draws gives deviations of order one within a few updates.
    """
    from tests import loss_regression

    try:
        from heuristics import HeuristicSet

        assert HeuristicSet.parse("distance,alignment,grasp").dim == loss_regression.SIZES["heuristic_dim"]
    except ImportError:  # the learner tests do not need the heuristics package; the sizes are still Pick-and-Lift's
        pass
    result = loss_regression.compare()
    assert all(r["excess"] <= 0 for r in result.values()), result


def test_medium_matmul_precision_stays_near_the_recording():
    """``matmul_precision=medium`` (bfloat16 matmul inputs) changes rounding, not maths: over the first 20 float32
    updates every diagnostic stays within 10% of its own scale (max |recorded|) of the fp32 recording (measured:
    0.06–7%; a maths change gives order-one errors), and on a CPU with bfloat16 support the setting takes effect
    (deviations far above float32 rounding, which is 1e-6 here)."""
    import json

    from tests import loss_regression

    recording = json.loads(loss_regression.RECORDING.read_text())["float32"]
    previous = torch.get_float32_matmul_precision()
    torch.set_float32_matmul_precision("medium")
    try:
        worst = {}
        for algo in loss_regression.ALGOS:
            new = loss_regression.run_updates(algo, 20, torch.float32)
            for key, values in recording[algo].items():
                ref, got = np.asarray(values[:20]), np.asarray(new[key])
                assert np.isfinite(got).all(), (algo, key, got)  # max() over a NaN depends on the order
                worst[f"{algo}/{key}"] = float(np.max(np.abs(got - ref)) / (np.max(np.abs(ref)) + 1e-3))
    finally:
        torch.set_float32_matmul_precision(previous)
    assert max(worst.values()) < 0.1, sorted(worst.items(), key=lambda kv: -kv[1])[:3]
    if bf16_matmul_hardware():
        assert max(worst.values()) > 1e-4, "matmul_precision=medium had no effect"
        return
    # No bfloat16 matmuls here: medium is float32, bit for bit where it keeps the kernel (AVX2-only EPYC), within
    # float32 rounding where it picks another float32 kernel (AVX512-BF16 EPYC: machine.medium_matmul_effect).
    try:
        torch.set_float32_matmul_precision("medium")
        medium = loss_regression.run_updates("ebeac", 5, torch.float32)
        torch.set_float32_matmul_precision("highest")
        highest = loss_regression.run_updates("ebeac", 5, torch.float32)
    finally:
        torch.set_float32_matmul_precision(previous)
    if medium_matmul_effect() == 0.0:
        assert medium == highest, f"medium changed ebeac's updates on {cpu_name()}, where it changes no matmul"
    else:
        for key in highest:
            a, b = np.asarray(medium[key]), np.asarray(highest[key])
            assert np.max(np.abs(a - b)) <= BF16_EFFECT * (np.max(np.abs(b)) + 1e-3), (key, a, b, cpu_name())


def test_stacked_members_equal_the_one_network_modules():
    """Agent's stacked actor/critic members compute what the Actor/TwinQ they were initialised from compute."""
    from ebeac.algos.networks import StackedActor, StackedMLP

    torch.manual_seed(0)
    ds, dz, a_dim = 3, 2, 2
    rows = {"pi_s": torch.tensor([0, 1, 2]), "pi_z": torch.arange(5)}
    actors = [Actor(len(rows[p]), [-1.0] * a_dim, [2.0] * a_dim, 8, 2) for p in rows]
    twins = [TwinQ(len(rows[p]), a_dim, 8, 2) for p in rows]
    mask = torch.tensor([[1.0, 1, 1, 0, 0], [1, 1, 1, 1, 1]])
    stacked_actor = StackedActor(2, ds + dz, [-1.0] * a_dim, [2.0] * a_dim, 8, 2, input_mask=mask)
    stacked_q = StackedMLP(4, ds + dz, 1, 8, 2, extra_dim=a_dim, input_mask=mask.repeat_interleave(2, 0))
    for i, p in enumerate(rows):
        stacked_actor.set_member(i, actors[i], rows[p])
        for t in range(2):
            stacked_q.set_member(
                2 * i + t, [w[t] for w in twins[i].weights], [b[t, 0] for b in twins[i].biases], rows[p]
            )
    x, action, noise = torch.randn(6, ds + dz), torch.rand(6, a_dim), torch.randn(2, 6, a_dim)
    got_a, got_log_pi = stacked_actor.sample(x, noise)
    q = stacked_q(x, action.expand(4, -1, -1)).squeeze(-1)
    for i, p in enumerate(rows):
        xi = x[:, rows[p]]
        mean, log_std = actors[i].dist_params(xi)
        u = mean + log_std.exp() * noise[i]
        assert_allclose(got_a[i].detach(), (actors[i].action_bias + actors[i].action_scale * torch.tanh(u)).detach(),
                        rtol=1e-5, atol=1e-6)  # fmt: skip
        assert_allclose(got_log_pi[i].detach(), actors[i].log_prob(xi, got_a[i]).detach(), rtol=1e-3, atol=1e-3)
        assert_allclose(q[2 * i : 2 * i + 2].detach(), twins[i](xi, action).detach(), rtol=1e-5, atol=1e-6)


def test_pi_s_and_q_s_never_see_z():
    """π_s and Q_s read the joint input (s, z) with z masked: after updates their z weights are still exactly zero,
    and changing z changes neither π_s's actions nor Q_s."""
    torch.manual_seed(0)
    agent = Agent(TrainConfig(algo="ebeac", hidden=8, heuristics="x"), 3, 2, [-1.0, -1.0], [1.0, 1.0])
    for _ in range(5):
        agent.update(_batch(dz=2))
    assert torch.count_nonzero(agent.actors.trunk.w_in[0, 3:5]) == 0
    assert (
        torch.count_nonzero(agent.critics.w_in[0:2, 3:5]) == 0
        and torch.count_nonzero(agent.targets.w_in[0:2, 3:5]) == 0
    )
    assert torch.count_nonzero(agent.actors.trunk.w_in[1, 3:5]) > 0  # π_z does read z
    s, z = torch.randn(4, 3), torch.randn(4, 2)
    m = torch.zeros(4, dtype=torch.long)
    same = [agent.act(s, zz, None, m, deterministic=True) for zz in (z, 10 * z, torch.zeros(4, 0))]
    assert torch.equal(same[0], same[1]) and torch.equal(same[0], same[2])
    a = torch.rand(4, 2)
    q = [agent.critics(agent.joint_input(s, zz, None), a.expand(4, -1, -1))[0:2] for zz in (z, -z)]
    assert torch.equal(q[0], q[1])


def test_running_observation_statistics_match_numpy_over_all_batches():
    """Agent.observe (parallel Welford in batches) equals numpy's mean/std of all the data at once."""
    from ebeac.algos.agent import Agent
    from ebeac.config import TrainConfig

    rng = np.random.default_rng(0)
    cfg = TrainConfig(algo="ebeac", hidden=8, depth=1)
    agent = Agent(cfg, 3, 2, -np.ones(2, np.float32), np.ones(2, np.float32))
    s_all, z_all = [], []
    for n in (1, 5, 17, 3):
        s = rng.normal(2.0, 3.0, size=(n, 3)).astype(np.float32)
        z = rng.uniform(-1, 4, size=(n, 2)).astype(np.float32)
        agent.observe(s, z)
        s_all.append(s)
        z_all.append(z)
    x = np.concatenate([np.concatenate(s_all), np.concatenate(z_all)], axis=1).astype(np.float64)
    np.testing.assert_allclose(agent.obs_mean.numpy(), x.mean(axis=0), rtol=1e-6)
    np.testing.assert_allclose(agent.obs_std.numpy(), np.sqrt(x.var(axis=0) + 1e-8), rtol=1e-6)
    s_t, z_t = torch.from_numpy(x[:2, :3].astype(np.float32)), torch.from_numpy(x[:2, 3:].astype(np.float32))
    joint = agent.joint_input(s_t, z_t, None)
    expected = (x[:2] - x.mean(axis=0)) / np.sqrt(x.var(axis=0) + 1e-8)
    np.testing.assert_allclose(joint.numpy(), expected, rtol=1e-5, atol=1e-5)
