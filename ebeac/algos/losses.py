"""Every loss as a pure function of tensors returning ``(loss, info)``; ``info`` holds detached tensors.

Paper: Kim et al., "Stochastic Policy Optimization with Heuristic Information for Robot Learning" (EBE-AC).
SAC: Haarnoja et al. 2018b, "Soft Actor-Critic Algorithms and Applications", arXiv:1812.05905.
DIAYN: Eysenbach et al. 2019, "Diversity is All You Need", arXiv:1802.06070.
CrossQ: Bhatt et al. 2024, "CrossQ: Batch Normalization in Deep Reinforcement Learning for Greater Sample Efficiency
and Simplicity", ICLR 2024 (openreview PczQtTsTIX).
Shapes: ``B`` batch, ``K`` skills; twin critics give ``q: (2, B)``.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor
from torch.nn import functional as F

Info = dict[str, Tensor]


def soft_q_target(
    reward: Tensor, terminated: Tensor, gamma: float, min_q_next_target: Tensor, next_log_pi: Tensor, weight: Tensor
) -> Tensor:
    """Soft Bellman target of Eq. 20: y = r + γ (1 − terminated) [min Q̄(s', a') − weight · log π(a'|s')].

    ``weight`` is w_s for π_s (Eq. 10), (w_z − w_s) for π_z (Eq. 12, may be negative) and α for SAC, a' ~ π(·|s').
    All inputs ``(B,)`` (``weight`` a scalar tensor); or ``min_q_next_target, next_log_pi: (P, B)`` and
    ``weight: (P, 1)`` for P policies at once. Truncated transitions have ``terminated = 0``: they bootstrap.
    """
    next_v = min_q_next_target - weight * next_log_pi
    return reward + gamma * (1.0 - terminated) * next_v


def crossq_critic_loss(
    q_joint: Tensor, reward: Tensor, terminated: Tensor, gamma: float, next_log_pi: Tensor, alpha: Tensor
) -> tuple[Tensor, Info]:
    """CrossQ's critic loss (Bhatt et al. 2024, Sec. 3): SAC's soft Bellman error (Haarnoja 2018b Eq. 5, with the
    target of Eq. 3 as :func:`soft_q_target`) with no target network: the bootstrap value is the online critic's own
    estimate Q_θ(s', a'), a' ~ π(·|s'), under a stop-gradient.

    The critic is evaluated once on the joint batch [(s, a); (s', a')], as the paper prescribes for batch
    normalisation (its Sec. 3.2: the statistics then cover both the replayed and the policy's actions), so
    ``q_joint: (2, 2B)`` holds both twins' Q over the B rows of (s, a) then the B rows of (s', a'). ``reward,
    terminated, next_log_pi: (B,)``; ``alpha`` a detached scalar tensor. Returns the loss of :func:`critic_loss`
    (summed over the twins) and its info.
    """
    b = q_joint.shape[-1] // 2
    q, q_next = q_joint[..., :b], q_joint[..., b:].detach()
    min_q_next = q_next.min(dim=-2).values
    target = soft_q_target(reward, terminated, gamma, min_q_next, next_log_pi, alpha)
    return critic_loss(q, target)


def critic_loss(q: Tensor, target: Tensor) -> tuple[Tensor, Info]:
    """Eq. 20: J_θ = E[½ (Q_θ(s, a) − y)²], summed over the two twin critics.

    ``q: (2, B)`` from :class:`ebeac.algos.networks.TwinQ`; ``target: (B,)`` from :func:`soft_q_target` (no grad).
    Stacked: ``q: (P, 2, B)``, ``target: (P, B)`` give one loss per policy, ``(P,)`` (and ``(P,)`` info).
    """
    td = q - target.unsqueeze(-2)
    loss = 0.5 * td.pow(2).mean(dim=-1).sum(dim=-1)
    return loss, {"q_loss": loss.detach(), "q_mean": q.detach().mean(dim=(-2, -1))}


def actor_loss(log_pi: Tensor, min_q: Tensor, weight: Tensor) -> tuple[Tensor, Info]:
    """Policy loss E[weight · log π(a|x) − min Q(x, a)], a ~ π(·|x) reparameterised.

    Eq. 10 with weight = w_s (π_s, x = s); Eq. 12 with weight = (w_z − w_s) (π_z, x = (s, z)): a negative weight
    penalises entropy ("bounded exploration"); SAC (Haarnoja 2018b Eq. 7) with weight = α.
    ``log_pi, min_q: (B,)``; ``weight`` a detached scalar. ``entropy`` in info is the estimate −mean log π.
    Stacked: ``log_pi, min_q: (P, B)`` and ``weight: (P, 1)`` give one loss per policy, ``(P,)``.
    """
    loss = (weight * log_pi - min_q).mean(dim=-1)
    return loss, {"pi_loss": loss.detach(), "entropy": -log_pi.detach().mean(dim=-1)}


def sac_temperature_loss(log_alpha: Tensor, log_pi: Tensor, target_entropy: float) -> tuple[Tensor, Info]:
    """SAC automatic temperature (Haarnoja 2018b Eq. 18): J(α) = E[−α (log π(a|s) + H̄)], H̄ = −dim(A) by default.

    Deviation (as SB3 and CleanRL): gradient descent on log α instead of α, so α stays positive.
    ``log_alpha``: shape ``(1,)`` parameter; ``log_pi: (B,)`` is detached here.
    """
    alpha = log_alpha.exp()
    loss = (-alpha * (log_pi.detach() + target_entropy)).mean()
    return loss, {"alpha_loss": loss.detach(), "alpha": alpha.detach().squeeze()}


def ebeac_temperature_loss(
    log_w: Tensor, h_s: Tensor, h_z: Tensor, delta: float = 0.0, h_z_min: float = 0.0
) -> tuple[Tensor, Info]:
    """Eq. 15–19: J_w = E[w_s (h_s − h_z − δ) + w_z (h_z − H_z)], minimised by gradient descent on log w.

    With δ = H_z = 0 this is Eq. 19, E[w_s h_s + (w_z − w_s) h_z], the dual of constraints Eq. 15 (h_s − h_z ≥ δ) and
    Eq. 16 (h_z ≥ H_z): w_s falls while h_s > h_z + δ and rises otherwise; w_z likewise against H_z.
    ``log_w: (2,)`` = (log w_s, log w_z); ``h_s = −log π_s(a|s)``, ``h_z = −log π_z(a|s,z)``, ``(B,)``, each with a
    sampled from its own policy; both are detached here.
    Deviation: log-parameterisation (as SAC's log α) keeps w_s, w_z > 0 as the paper requires.
    """
    w = log_w.exp()
    h_s, h_z = h_s.detach(), h_z.detach()
    loss = (w[0] * (h_s - h_z - delta) + w[1] * (h_z - h_z_min)).mean()
    return loss, {"w_loss": loss.detach(), "w_s": w[0].detach(), "w_z": w[1].detach()}


def discriminator_loss(logits: Tensor, skill: Tensor) -> tuple[Tensor, Info]:
    """DIAYN discriminator: cross-entropy −E[log q(c|s')] on replayed next states.

    ``logits: (B, K)``, ``skill: (B,)``.
    """
    loss = F.cross_entropy(logits, skill)
    accuracy = (logits.detach().argmax(-1) == skill).float().mean()
    return loss, {"disc_loss": loss.detach(), "disc_accuracy": accuracy}


def diayn_reward(reward: Tensor, logits_next: Tensor, skill: Tensor, skills: int, lam: float) -> Tensor:
    """Reward used in the critic targets: r + λ (log q(c|s') − log p(c)), p(c) = 1/K (DIAYN Eq. 3 plus task reward).

    Computed at sample time with the current discriminator (no gradient). ``logits_next: (B, K)``; returns ``(B,)``.
    """
    log_q = torch.log_softmax(logits_next.detach(), dim=-1).gather(-1, skill.unsqueeze(-1)).squeeze(-1)
    return reward + lam * (log_q + math.log(skills))
