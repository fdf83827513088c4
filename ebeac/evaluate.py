"""Deterministic evaluation of each policy separately, and the ``ebeac-eval`` command.

Evaluation episode k is reset with seed ``base_seed + k`` (by default ``seed + 10**6 + k``), so every evaluation
sees the same starting states. Each policy (π_s; π_z for EBE-AC; every skill with DIAYN) is run on its own with
tanh(mean) actions. Headline (fixed before the run, :data:`ebeac.config.HEADLINE_POLICY`): π_s, averaged over
skills with DIAYN.

:func:`run_episode` takes an ``on_step`` callback so video or replay recording can be added without touching
the episode loop. :func:`q_check` (``ebeac-eval --q-check``) tests each policy's critic against the discounted
return its own episodes collect.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from ebeac.config import HEADLINE_POLICY

log = logging.getLogger(__name__)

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
    from ebeac.envs import episode_success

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
    """Deterministic episodes for every policy (and skill) of a :class:`ebeac.policy.Policy`, each on its own.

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
    head = HEADLINE_POLICY[algo]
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


@contextlib.contextmanager
def run_numerics(config):
    """Within: the run's torch thread count and float32 matmul precision, as in training; restored on exit.

    Evaluations in a contact-rich simulation can turn on rounding: the final checkpoint of the 100k-step
    comparison's SAC seed 0 succeeds in 7 of its 10 evaluation episodes with the run's 1 thread and bf16 matmul
    inputs (its training log's figure, to every digit) but in 5 with 2 threads or float32. ``ebeac-eval``
    evaluates under this, so that it reproduces a run's own evaluations.
    """
    import torch

    threads, precision = torch.get_num_threads(), torch.get_float32_matmul_precision()
    try:
        if config.torch_threads:
            torch.set_num_threads(config.torch_threads)
        torch.set_float32_matmul_precision(config.matmul_precision)
        yield
    finally:
        torch.set_num_threads(threads)
        torch.set_float32_matmul_precision(precision)


def main(argv: Sequence[str] | None = None) -> int:
    """``ebeac-eval RUN_DIR_OR_CHECKPOINT --episodes N``: print success rate and return per policy."""
    from ebeac.envs import EnvSpecError, make_env
    from ebeac.policy import load_agent
    from ebeac.runio import UserInputError

    parser = argparse.ArgumentParser(prog="ebeac-eval", description=main.__doc__)
    parser.add_argument("checkpoint", help="run directory or checkpoint file")
    parser.add_argument("--episodes", type=int, default=10, help="deterministic episodes per policy (per skill)")
    parser.add_argument("--seed", type=int, default=None, help="first episode seed (default: run seed + 10**6)")
    parser.add_argument("--policy", default=None, help="evaluate only this policy (pi_s or pi_z)")
    parser.add_argument("--device", default="cpu", help="torch device: cpu (default), cuda, cuda:N, auto")
    parser.add_argument("--video", metavar="PATH.mp4", help="write each policy's first episode as an mp4")
    parser.add_argument("--replay", metavar="PATH.html", help="write the first episode as a self-contained HTML replay")
    parser.add_argument("--meshcat", action="store_true", help="watch live in Meshcat (real time; prints the URL)")
    parser.add_argument(
        "--q-check",
        action="store_true",
        help="also compare each policy's critic Q(s,a) with the discounted return that followed along its episodes "
        "(overestimation shows as Q - G > 0; not for DIAYN agents)",
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        if args.episodes < 1:
            raise UserInputError(f"--episodes must be >= 1, got {args.episodes}")
        if args.seed is not None and args.seed < 0:
            raise UserInputError(f"--seed must be >= 0 (episode k uses seed + k), got {args.seed}")
        from ebeac.train import resolve_device

        device = resolve_device(args.device)  # a bad or unavailable --device is said as such, not as a bad checkpoint
        policy = load_agent(args.checkpoint, device=str(device))
        cfg = policy.config
        if args.policy is not None and args.policy not in policy.policies:
            raise UserInputError(f"unknown --policy {args.policy!r}; valid: {', '.join(policy.policies)}")
        for flag, suffix in (("video", ".mp4"), ("replay", ".html")):
            value = getattr(args, flag)
            if value is not None and not value.endswith(suffix):
                raise UserInputError(f"--{flag} must name a {suffix} file, got {value!r}")
        if args.q_check and policy.skills:
            raise UserInputError(f"--q-check: {Q_CHECK_REFUSES_DIAYN}")
        visual = args.video is not None or args.replay is not None or args.meshcat
        if visual and not cfg.env_id.startswith("drake_env/"):
            raise UserInputError(f"--video/--replay/--meshcat need a drake_env environment, not {cfg.env_id}")
        kwargs = {"record": True} if args.replay else {}
        render_mode = "human" if args.meshcat else ("rgb_array" if args.video else None)
        env = make_env(cfg.env_id, cfg.effective_heuristics, render_mode=render_mode, **kwargs)
    except (UserInputError, EnvSpecError) as exc:
        print(f"ebeac-eval: error: {exc}", file=sys.stderr)
        return 2
    base_seed = cfg.seed + cfg.eval_seed_offset if args.seed is None else args.seed
    if args.meshcat:
        env.unwrapped.scene.simulator.set_target_realtime_rate(1.0)
        print(f"Meshcat: {env.unwrapped.scene.meshcat.web_url()}")
    with run_numerics(cfg):
        if args.video or args.replay:
            _record(policy, env, base_seed, args)
        results = evaluate_policy(policy, env, args.episodes, base_seed, only=args.policy)
        print(format_table(results))
        if args.q_check:
            print(
                f"\ncritic check (γ = {cfg.gamma:g}; G: the discounted return that followed, episodes run on past"
                " the time limit)"
            )
            horizon = env.spec.max_episode_steps if env.spec and env.spec.max_episode_steps else 1000
            steps = q_check_steps(cfg.gamma, horizon)
            long_env = make_env(cfg.env_id, cfg.effective_heuristics, max_episode_steps=steps)
            print(format_q_check(q_check(policy, long_env, args.episodes, base_seed, horizon, only=args.policy)))
            long_env.close()
    env.close()
    return 0


def _record(policy, env, base_seed: int, args) -> None:
    """The first episode of each evaluated policy into ``--video`` (one mp4); that of the first into ``--replay``."""
    from ebeac.recording import VideoWriter, record_episode

    names = [(n, p, c) for n, p, c in evaluation_names(policy.policies, policy.skills) if args.policy in (None, p)]
    video = VideoWriter() if args.video else None
    for i, (name, pol, skill) in enumerate(names):
        replay = args.replay if i == 0 else None
        record_episode(env, lambda o, p=pol, c=skill: policy.act(o, True, p, c), base_seed, video, replay)
        if replay:
            print(f"replay ({name}): {replay}")
    if video is not None:
        print(f"video ({', '.join(n for n, _, _ in names)}): {video.save(args.video)}")


if __name__ == "__main__":
    raise SystemExit(main())
