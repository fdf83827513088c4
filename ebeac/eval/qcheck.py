"""The critic check of ``ebeac-eval --q-check``: each policy's critic against the discounted return its own
deterministic episodes collect."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from ebeac.eval.evaluate import evaluation_names


def discounted_returns(rewards: Sequence[float], gamma: float, tail: float = 0.0) -> np.ndarray:
    """G_t = r_t + γ G_{t+1} for every step of an episode, with G_T = ``tail`` (the value bootstrapped at a
    truncated episode's last state; 0 when it terminated)."""
    out = np.empty(len(rewards))
    g = float(tail)
    for t in range(len(rewards) - 1, -1, -1):
        g = float(rewards[t]) + gamma * g
        out[t] = g
    return out


@dataclass
class QCheck:
    """A critic's estimates along its own policy's deterministic episodes, against what the episodes returned."""

    q: list[float] = field(default_factory=list)
    """min(Q1, Q2)(s_t, a_t) at every step of every episode."""
    g: list[float] = field(default_factory=list)
    """The discounted return from that step, G_t (bootstrapped with the critic at a truncated episode's end)."""
    start: list[int] = field(default_factory=list)
    """Index into ``q``/``g`` of each episode's first step."""

    def summary(self) -> dict[str, float]:
        q, g = np.asarray(self.q), np.asarray(self.g)
        q0, g0 = q[self.start], g[self.start]
        return {
            "q_mean": float(q.mean()),
            "g_mean": float(g.mean()),
            "bias": float((q - g).mean()),
            "q_start": float(q0.mean()),
            "g_start": float(g0.mean()),
            "bias_start": float((q0 - g0).mean()),
        }


Q_CHECK_REFUSES_DIAYN = "the Q check compares critics with env rewards; DIAYN critics learn r + λ·bonus"


def q_check_steps(gamma: float, horizon: int, tail: float = 0.01) -> int:
    """Episode length for :func:`q_check`: ``horizon`` steps compared, then enough that γ^k ≤ ``tail``."""
    return horizon + math.ceil(math.log(tail) / math.log(gamma))


def q_check(policy, env: gym.Env, episodes: int, base_seed: int, horizon: int, only: str | None = None):
    """For each policy, its critic's estimate Q(s_t, a_t) along its deterministic episodes against the
    discounted return G_t that followed, for the first ``horizon`` steps (the task's time limit). Returns
    ``{name: QCheck}``.

    The critics are trained to the infinite-horizon value (a time-limit truncation is bootstrapped, not an end),
    so ``env`` must run each episode on past ``horizon`` (make it with ``max_episode_steps =``
    :func:`q_check_steps`): G_t of a compared step then holds ≥ log(0.01)/log(γ) further rewards, and an episode
    still going at the extended limit is bootstrapped with the critic, at weight ≤ 1%. A critic that
    overestimates its own policy shows Q > G. Approximations, both small where the entropies are near 0 as in
    trained Pick-and-Lift runs: the soft Q also counts future entropy bonuses, which deterministic episodes do
    not collect; and the actions are the policy's mean, not its samples. DIAYN critics learn r plus the skill
    bonus, so they are refused.
    """
    if policy.skills:
        raise ValueError(Q_CHECK_REFUSES_DIAYN)
    gamma = policy.config.gamma
    out: dict[str, QCheck] = {}
    for name, pol, _ in evaluation_names(policy.policies, 0):
        if only is not None and pol != only:
            continue
        check = out[name] = QCheck()
        for k in range(episodes):
            obs, _ = env.reset(seed=base_seed + k)
            rewards, qs = [], []
            while True:
                action = policy.act(obs, True, pol)
                qs.append(policy.q_value(obs, action, pol))
                obs, reward, terminated, truncated, _ = env.step(action)
                rewards.append(float(reward))
                if terminated or truncated:
                    break
            tail = 0.0 if terminated else policy.q_value(obs, policy.act(obs, True, pol), pol)
            n = min(horizon, len(qs))
            check.start.append(len(check.q))
            check.q += qs[:n]
            check.g += discounted_returns(rewards, gamma, tail)[:n].tolist()
    return out


def format_q_check(checks: dict[str, QCheck]) -> str:
    lines = [f"{'policy':<8} {'steps':>6} {'Q mean':>9} {'G mean':>9} {'Q - G':>9} {'Q(s0)':>9} {'G(s0)':>9}"]
    for name, c in checks.items():
        m = c.summary()
        lines.append(f"{name:<8} {len(c.q):>6d} {m['q_mean']:>9.2f} {m['g_mean']:>9.2f} {m['bias']:>9.2f}"
                     f" {m['q_start']:>9.2f} {m['g_start']:>9.2f}")  # fmt: skip
    return "\n".join(lines)
