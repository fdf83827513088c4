"""Deterministic evaluation of each policy separately.

Evaluation episode k is reset with seed ``base_seed + k`` (by default ``seed + 10**6 + k``), so every evaluation
sees the same starting states. Each policy (π_s; π_z for EBE-AC; every skill with DIAYN) is run on its own with
tanh(mean) actions. Headline (fixed before the run, ``AlgoSpec.headline_policy`` in :mod:`ebeac.algos.registry`):
π_s for every algorithm, averaged over skills with DIAYN.

:func:`run_episode` takes an ``on_step`` callback so video or replay recording can be added without touching
the episode loop. :mod:`ebeac.eval.qcheck` tests each policy's critic; :mod:`ebeac.eval.cli` is ``ebeac-eval``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from ebeac.algos import registry
from ebeac.rollout.envs import episode_success

ActFn = Callable[[Any], np.ndarray]
StepHook = Callable[[gym.Env, Any, float, dict], None]


@dataclass
class EvalResult:
    """Outcome of the deterministic episodes of one policy (one skill)."""

    returns: list[float] = field(default_factory=list)
    """Undiscounted return of each episode."""
    successes: list[float] = field(default_factory=list)
    """``info["is_success"]`` at each episode's end (nan if the env does not report it)."""
    lengths: list[int] = field(default_factory=list)
    """Steps per episode."""
    stages: list[float] = field(default_factory=list)
    """Highest ``info["stage"]`` reached in each episode (0 reach, 1 grasp, 2 move; nan if not reported)."""

    @property
    def mean_return(self) -> float:
        return float(np.mean(self.returns)) if self.returns else math.nan

    @property
    def success_rate(self) -> float:
        return float(np.mean(self.successes)) if self.successes else math.nan

    @property
    def mean_stage(self) -> float:
        return float(np.mean(self.stages)) if self.stages else math.nan


def run_episode(
    env: gym.Env, act: ActFn, seed: int | None, on_step: StepHook | None = None
) -> tuple[float, float, int, float]:
    """One episode; returns (return, success, length, highest stage). ``on_step(env, obs, reward, info)`` is
    called each step."""
    obs, info = env.reset(seed=seed)
    total, length, stage = 0.0, 0, math.nan
    while True:
        obs, reward, terminated, truncated, info = env.step(act(obs))
        total += float(reward)
        length += 1
        if "stage" in info:
            stage = max(float(info["stage"]), stage) if not math.isnan(stage) else float(info["stage"])
        if on_step is not None:
            on_step(env, obs, float(reward), info)
        if terminated or truncated:
            return total, episode_success(info), length, stage


def run_episodes(
    env: gym.Env, act: ActFn, episodes: int, base_seed: int, on_step: StepHook | None = None
) -> EvalResult:
    result = EvalResult()
    for k in range(episodes):
        ret, success, length, stage = run_episode(env, act, base_seed + k, on_step)
        result.returns.append(ret)
        result.successes.append(success)
        result.lengths.append(length)
        result.stages.append(stage)
    return result


def evaluation_names(policies: Sequence[str], skills: int) -> list[tuple[str, str, int]]:
    """(column name, policy, skill) for every evaluated policy: ``pi_s``, ``pi_z``, or ``pi_s_c0``, ... with skills."""
    if not skills:
        return [(p, p, 0) for p in policies]
    return [(f"{p}_c{c}", p, c) for p in policies for c in range(skills)]


def evaluate_policy(
    policy, env: gym.Env, episodes: int, base_seed: int, only: str | None = None
) -> dict[str, EvalResult]:
    """Deterministic episodes for every policy (and skill) of a :class:`ebeac.eval.policy.Policy`, each on its own.

    ``only`` restricts evaluation to one policy name (``pi_s`` or ``pi_z``).
    """
    results: dict[str, EvalResult] = {}
    for name, pol, skill in evaluation_names(policy.policies, policy.skills):
        if only is not None and pol != only:
            continue
        results[name] = run_episodes(env, lambda o, p=pol, c=skill: policy.act(o, True, p, c), episodes, base_seed)
    return results


def summarise(results: dict[str, EvalResult], policies: Sequence[str], skills: int, algo: str) -> dict[str, float]:
    """Flat metrics: ``eval_<name>_success/_return`` per policy (and skill), skill means, and ``eval_headline_*``."""
    row: dict[str, float] = {}
    for name, res in results.items():
        row[f"eval_{name}_success"] = res.success_rate
        row[f"eval_{name}_return"] = res.mean_return
    if skills:
        for p in policies:
            per_skill = [results[f"{p}_c{c}"] for c in range(skills)]
            row[f"eval_{p}_success"] = float(np.mean([r.success_rate for r in per_skill]))
            row[f"eval_{p}_return"] = float(np.mean([r.mean_return for r in per_skill]))
    head = registry.get(algo).headline_policy
    row["eval_headline_success"] = row[f"eval_{head}_success"]
    row["eval_headline_return"] = row[f"eval_{head}_return"]
    return row


def format_table(results: dict[str, EvalResult]) -> str:
    """One row per policy; ``stage`` is the mean over episodes of the highest stage reached (0 reach, 1 grasp,
    2 move; nan for envs without stages)."""
    lines = [f"{'policy':<14} {'episodes':>8} {'success':>8} {'return':>12} {'return sd':>10} {'stage':>6}"]
    for name, res in results.items():
        sd = float(np.std(res.returns)) if res.returns else math.nan
        lines.append(
            f"{name:<14} {len(res.returns):>8d} {res.success_rate:>8.2f} {res.mean_return:>12.2f} {sd:>10.2f}"
            f" {res.mean_stage:>6.2f}"
        )
    return "\n".join(lines)
