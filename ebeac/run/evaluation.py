"""The evaluation at the end of each training segment: the metrics row, the evaluation episodes and the replays."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ebeac.eval.evaluate import evaluate_policy, summarise
from ebeac.rollout.envs import make_env
from ebeac.run.logs import nanmean

if TYPE_CHECKING:
    from ebeac.config import TrainConfig
    from ebeac.eval.policy import Policy
    from ebeac.run.tally import SegmentTally


def segment_row(counters: dict[str, Any], seg: SegmentTally, seg_wall: float) -> dict[str, float]:
    """The training columns of a segment's metrics row (``wall_s`` is filled in by the trainer)."""
    row: dict[str, float] = {
        "env_steps": counters["env_steps"],
        "episodes": counters["episodes"],
        "updates": counters["updates"],
        "wall_s": 0.0,
    }
    row["env_steps_per_s"] = seg.steps / seg_wall if seg_wall > 0 else math.nan
    row["updates_per_s"] = seg.updates / seg_wall if seg_wall > 0 else math.nan
    row["train_return"] = float(np.mean(seg.returns)) if seg.returns else math.nan
    row["train_success"] = nanmean(seg.successes)
    row["pi_z_fraction"] = seg.m_total / seg.steps if seg.steps else math.nan
    return row


class SegmentEvaluation:
    """The evaluation env (made at first use), the recording env, and what they produce for one run."""

    def __init__(self, config: TrainConfig, run_dir: Path) -> None:
        self.config, self.run_dir = config, run_dir
        self.eval_env = None
        self.record_env = None

    def evaluate(self, policy: Policy, env_steps: int) -> dict[str, float]:
        """The ``eval_*`` columns: every policy's deterministic episodes (:func:`ebeac.eval.evaluate.evaluate_policy`),
        then the replay (and video) of the headline policy's first episode."""
        cfg = self.config
        if cfg.eval_episodes <= 0:
            return {}
        if self.eval_env is None:
            self.eval_env = make_env(cfg.env_id, cfg.effective_heuristics)
        learner = policy.agent
        learner.eval()
        results = evaluate_policy(policy, self.eval_env, cfg.eval_episodes, cfg.seed + cfg.eval_seed_offset)
        learner.train()
        row = summarise(results, learner.policies, learner.n_skills, cfg.algo)
        self.record_first_episode(policy, env_steps)
        return row

    def record_first_episode(self, policy: Policy, env_steps: int) -> None:
        """Replay (and video) of the headline policy's first evaluation episode (same seed, so the same episode)."""
        cfg = self.config
        replay, video = cfg.replays, cfg.eval_video
        if not (replay or video) or not cfg.env_id.startswith("drake_env/"):
            return
        from ebeac.eval.recording import VideoWriter, record_episode

        if self.record_env is None:
            render_mode = "rgb_array" if video else None
            self.record_env = make_env(cfg.env_id, cfg.effective_heuristics, render_mode=render_mode, record=replay)
        head = cfg.spec.headline_policy
        replay_path = record_path(self.run_dir / "replays", env_steps, ".html", cfg.replay_keep) if replay else None
        writer = VideoWriter() if video else None
        policy.agent.eval()
        record_episode(
            self.record_env, lambda o: policy.act(o, True, head, 0), cfg.seed + cfg.eval_seed_offset, writer,
            replay_path,
        )  # fmt: skip
        policy.agent.train()
        if writer is not None:
            writer.save(record_path(self.run_dir / "videos", env_steps, ".mp4", 0))

    def close(self) -> None:
        for env in (self.eval_env, self.record_env):
            if env is not None:
                env.close()
        self.eval_env = self.record_env = None


def record_path(folder: Path, env_steps: int, suffix: str, keep: int) -> Path:
    """``folder/step_<env_steps>.<suffix>``, deleting older files so that ``keep`` remain with it (0 keeps all)."""
    folder.mkdir(parents=True, exist_ok=True)
    if keep > 0:
        old = sorted(folder.glob(f"step_*{suffix}"))
        for stale in old[: max(0, len(old) - keep + 1)]:
            stale.unlink()
    return folder / f"step_{env_steps:09d}{suffix}"
