"""Does a hand-written backward pay for our learners on this CPU? Autograd ``Agent.update`` vs the same step with
every reverse pass written out by hand (no autograd graph), in one run.

    python benchmarks/hand_backward.py [--algos sac,ebeac] [--precision medium] [--updates 200] [--rounds 3]

The hand-written step (:func:`hand_update`) does what ``Agent.update`` does for SAC and EBE-AC (no DIAYN): the
critics' gradient (q − y)/B back through the stacked MLP (ReLU' where the activation is > 0), then the actors'
through the updated, frozen critics to the action and through the reparameterised tanh-Gaussian sample
(∂ log π/∂μ = 2τ, ∂ log π/∂ log σ = 2τσε − 1, τ = tanh u), the temperatures' in closed form, the same fused Adam
steps and Polyak update. Before timing, both learners start from the same weights and take one step on the same
minibatch and noise: ``max_rel_grad_diff`` is the largest difference of any parameter's gradient relative to its
largest entry (float rounding: ~1e-7 at precision highest, ~1e-4 with medium's bfloat16 matmul inputs). Then
they are timed in turns, ``--rounds`` times, on one torch thread; the median round counts. JSON on the last
line: per algorithm ``autograd_updates_per_s``, ``hand_updates_per_s``, ``hand_over_autograd``
and ``max_rel_grad_diff``.

Measured on this machine (`results/hand_backward.txt`, 7 rounds at medium): 1.04× for SAC and for EBE-AC, within the
rounds' spread: no gain beyond noise, so the learner keeps autograd.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
import torch
from learner_throughput import ACTION_DIM, BATCH, HEURISTIC_DIM, STATE_DIM, _random_rows

from ebeac.algos import losses, registry
from ebeac.algos.agent import Agent
from ebeac.algos.networks import LOG_STD_MAX, LOG_STD_MIN, polyak_update, squashed_gaussian_log_prob
from ebeac.config import TrainConfig
from ebeac.rollout.buffer import ReplayBuffer


def _forward(net, x, extra=None):
    """A StackedMLP forward keeping what the reverse pass needs: output, inputs, each hidden ReLU output."""
    x = x.expand(net.n, -1, -1) if x.dim() == 2 else x
    h = torch.baddbmm(net.biases[0], x, net.w_in)
    if extra is not None:
        h = h.baddbmm_(extra, net.w_extra)
    hidden = []
    for w, b in zip(net.weights, net.biases[1:], strict=True):
        hidden.append(torch.relu_(h))
        h = torch.baddbmm(b, hidden[-1], w)
    return h, x, hidden


def _backward(net, g, x, hidden, extra=None, param_grads=True, extra_grad=False):
    """Reverse pass of :func:`_forward` for ∂L/∂out = ``g``: sets the parameters' ``.grad``; returns ∂L/∂extra."""
    weights = list(net.weights)
    for i in range(len(weights) - 1, -1, -1):
        if param_grads:
            weights[i].grad = torch.bmm(hidden[i].transpose(1, 2), g)
            net.biases[i + 1].grad = g.sum(1, keepdim=True)
        g = torch.ops.aten.threshold_backward(torch.bmm(g, weights[i].transpose(1, 2)), hidden[i], 0.0)
    if param_grads:
        net.w_in.grad = torch.bmm(x.transpose(1, 2), g)
        if net.masked:
            net.w_in.grad.mul_(net.input_mask)
        if extra is not None:
            net.w_extra.grad = torch.bmm(extra.transpose(1, 2), g)
        net.biases[0].grad = g.sum(1, keepdim=True)
    return torch.bmm(g, net.w_extra.transpose(1, 2)) if extra_grad else None


@torch.no_grad()
def hand_update(agent: Agent, batch) -> None:
    """``agent.update(batch)`` (SAC or EBE-AC) with hand-written reverse passes; same random draws."""
    n_pol, b, n_act = len(agent.policies), batch.r.shape[0], agent.action_dim
    coef = agent.entropy_coefficients().unsqueeze(-1)
    x = agent.joint_input(batch.s, batch.z, None)
    next_x = agent.joint_input(batch.next_s, batch.next_z, None)
    noise = torch.empty(2, n_pol, b, n_act)
    for i in range(2):
        for k in range(n_pol):
            noise[i, k].normal_()
    next_a, next_log_pi = agent.actors.sample(next_x, noise[0])
    min_q_next = agent.targets(next_x, next_a.repeat_interleave(2, dim=0)).view(n_pol, 2, b).min(dim=1).values
    y = losses.soft_q_target(batch.r, batch.terminated, agent.config.gamma, min_q_next, next_log_pi, coef)
    a_in = batch.a.expand(2 * n_pol, -1, -1)
    out, xe, hidden = _forward(agent.critics, x, a_in)
    _backward(agent.critics, (out.view(n_pol, 2, b) - y.unsqueeze(-2)).mul_(1.0 / b).view(2 * n_pol, b, 1), xe,
              hidden, a_in)  # fmt: skip
    agent.critic_opt.step()

    trunk = agent.actors.trunk
    out, axe, ahidden = _forward(trunk, x)
    mean, raw = out.chunk(2, dim=-1)
    t = torch.tanh(raw)
    log_std = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (t + 1.0)
    std = log_std.exp()
    u = mean + std * noise[1]
    tau = torch.tanh(u)
    scale = agent.actors.action_scale
    log_pi = squashed_gaussian_log_prob(mean, log_std, u, scale.log())
    a2 = (agent.actors.action_bias + scale * tau).repeat_interleave(2, dim=0)
    out, cxe, chidden = _forward(agent.critics, x, a2)
    q = out.view(n_pol, 2, b)
    twin = q.min(dim=1).indices
    grad_q = torch.zeros_like(q).scatter_(1, twin.unsqueeze(1), -1.0 / b)
    grad_a = _backward(agent.critics, grad_q.view(2 * n_pol, b, 1), cxe, chidden, a2, param_grads=False,
                       extra_grad=True).view(n_pol, 2, b, n_act).sum(1)  # fmt: skip
    g_log_pi = (coef / b).unsqueeze(-1)
    g_mean = 2.0 * tau * g_log_pi + (1.0 - tau * tau) * (scale * grad_a)
    g_raw = (g_mean * std * noise[1] - g_log_pi) * (0.5 * (LOG_STD_MAX - LOG_STD_MIN)) * (1.0 - t * t)
    _backward(trunk, torch.cat([g_mean, g_raw], dim=-1), axe, ahidden)
    h = -log_pi
    w = agent.log_w.exp()
    if n_pol == 1:  # ∂/∂log α of mean(−α(log π + H̄)) is the loss itself
        agent.log_w.grad = (-w * (-h[0] + agent.target_entropy)).mean().reshape(1)
    else:  # ∂J_w/∂log w = w · (mean(h_s − h_z − δ), mean(h_z − H_z))
        d = torch.stack([(h[0] - h[1] - agent.config.delta).mean(), (h[1] - agent.config.h_z_min).mean()])
        agent.log_w.grad = w * d
    agent.actor_opt.step()
    agent.temp_opt.step()
    polyak_update(*agent._polyak_lists, agent.config.tau)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--algos", default="sac,ebeac")
    parser.add_argument("--precision", default="medium", help="torch.set_float32_matmul_precision value")
    parser.add_argument("--updates", type=int, default=200, help="timed updates per learner per round")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    torch.set_float32_matmul_precision(args.precision)
    out: dict = {"precision": args.precision, "threads": 1, "updates": args.updates, "rounds": args.rounds}
    for algo in args.algos.split(","):
        dz = HEURISTIC_DIM if registry.get(algo).needs_z else 0
        config = TrainConfig(algo=algo, heuristics="distance,alignment,grasp", batch_size=BATCH)
        buf = ReplayBuffer(20_000, STATE_DIM, dz, ACTION_DIM, seed=0)
        buf.add(**_random_rows(20_000, dz))
        low, high = -np.ones(ACTION_DIM, np.float32), np.ones(ACTION_DIM, np.float32)
        agents = []
        for _ in range(2):
            torch.manual_seed(0)
            agents.append(Agent(config, STATE_DIM, dz, low, high))
        batch = buf.sample(BATCH)
        torch.manual_seed(1)
        agents[0].update(batch)
        torch.manual_seed(1)
        hand_update(agents[1], batch)
        rel = max(
            ((p.grad - q.grad).abs().max() / p.grad.abs().max().clamp_min(1e-12)).item()
            for p, q in zip(agents[0].parameters(), agents[1].parameters(), strict=True)
            if p.grad is not None
        )
        steps = [
            lambda agent=agents[0], buf=buf: agent.update(buf.sample(BATCH)),
            lambda agent=agents[1], buf=buf: hand_update(agent, buf.sample(BATCH)),
        ]
        for step in steps:
            for _ in range(20):
                step()
        rates: list[list[float]] = [[], []]
        for _ in range(args.rounds):
            for i, step in enumerate(steps):
                t0 = time.perf_counter()
                for _ in range(args.updates):
                    step()
                rates[i].append(args.updates / (time.perf_counter() - t0))
        auto, hand = (statistics.median(r) for r in rates)
        out[algo] = {
            "autograd_updates_per_s": round(auto, 1),
            "hand_updates_per_s": round(hand, 1),
            "hand_over_autograd": round(hand / auto, 3),
            "max_rel_grad_diff": float(f"{rel:.2g}"),
            "rounds": {"autograd": [round(r, 1) for r in rates[0]], "hand": [round(r, 1) for r in rates[1]]},
        }
        print(algo, json.dumps(out[algo]), flush=True)
    out["torch"] = str(torch.__version__)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
