"""``ebeac-eval RUN_DIR_OR_CHECKPOINT``: deterministic evaluation of each policy, recordings, the critic check."""

from __future__ import annotations

import logging
import sys
from collections.abc import Sequence

from ebeac.errors import OneLineParser, UserInputError
from ebeac.eval.evaluate import evaluate_policy, evaluation_names, format_table
from ebeac.eval.policy import load_agent
from ebeac.eval.qcheck import Q_CHECK_REFUSES_DIAYN, format_q_check, q_check, q_check_steps
from ebeac.eval.recording import VideoWriter, record_episode
from ebeac.rollout.envs import EnvSpecError, make_env
from ebeac.torch_setup import resolve_device, run_numerics


def main(argv: Sequence[str] | None = None) -> int:
    """``ebeac-eval RUN_DIR_OR_CHECKPOINT --episodes N``: print success rate and return per policy."""
    parser = OneLineParser(prog="ebeac-eval", description=main.__doc__)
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
