"""A scripted expert for ``ee_delta`` mode that solves both tasks from the observation alone.

``ebeac-expert --env ID --episodes 100`` (or ``python -m drake_env.scripted``) runs it on any registered task and
prints its success rate.
"""

from __future__ import annotations

import argparse
import logging
import sys

import gymnasium as gym
import numpy as np

from models import robot as robot_model
from models.observation import OBSERVATION_LAYOUT as L

from .base import MAX_TCP_STEP_M
from .task_expert import TaskExpert

log = logging.getLogger(__name__)

HOVER_M = 0.06
"""Approach height of the TCP above the cube centre before descending."""
GRASP_DEPTH_M = 0.008
"""The TCP closes this far below the cube centre (the pads then cover most of the cube's height)."""
SQUEEZE_STEPS = 2
"""Steps to keep squeezing after the pads reach the cube, before lifting."""


class Expert:
    """A small state machine ``obs -> action``; the phase is read from ``obs`` (its one counter, the squeeze
    steps, resets itself whenever the pads are not on the cube, so it needs no reset between episodes).

    A v1 task (:class:`~drake_env.task_env.TaskEnv`) gets its :class:`~drake_env.task_expert.TaskExpert`
    (``grasp_at``: ``"com"`` or ``"centre"``); what follows is the v0 expert, unchanged.

    Phases: approach above the cube (open) → descend to the cube centre → close → carry to the target
    (Pick-and-Lift), or straight to the target (Reach). ``hold=True`` stops moving once grasped (the
    "grasp and hold still" policy used to test the reward's middle range).
    """

    def __init__(self, env: gym.Env, hold: bool = False, gain: float = 1.0, grasp_at: str | None = None):
        from .task_env import TaskEnv

        base = env.unwrapped
        if getattr(base, "action_mode", None) != "ee_delta":
            raise ValueError("Expert needs action_mode='ee_delta'")
        self._task = TaskExpert(env, grasp_at=grasp_at, gain=gain) if isinstance(base, TaskEnv) else None
        self.reach_only = type(base).__name__ == "ReachEnv"
        self.hold = hold
        self.gain = gain
        self._closed_steps = 0

    def _move(self, tcp, goal, gripper):
        delta = np.clip(self.gain * (goal - tcp) / MAX_TCP_STEP_M, -1.0, 1.0)
        return np.r_[delta, gripper].astype(np.float32)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if self._task is not None:
            return self._task(obs)
        tcp, cube, target = obs[L["tcp_pos"]], obs[L["cube_pos"]], obs[L["target_pos"]]
        fingers = obs[L["finger_pos"]]
        if self.reach_only:
            return self._move(tcp, target, -1.0)
        grasp_point = cube - np.array([0.0, 0.0, GRASP_DEPTH_M])
        err = grasp_point - tcp
        xy_err, z_err = np.linalg.norm(err[:2]), abs(err[2])
        half_width = 0.5 * np.sqrt(2) * 0.04 + 0.002
        near = np.linalg.norm((cube - tcp)[:2]) < 0.02 and abs(cube[2] - tcp[2]) < 0.025
        closed_on_cube = np.all(fingers < half_width) and np.all(fingers > 0.015) and near
        self._closed_steps = self._closed_steps + 1 if closed_on_cube else 0
        if self._closed_steps > SQUEEZE_STEPS:  # squeezed long enough for the grip force to build up
            if self.hold:
                return np.array([0, 0, 0, 1.0], np.float32)
            return self._move(tcp, target, 1.0)
        if closed_on_cube or (xy_err < 0.008 and z_err < 0.008):
            return np.array([0, 0, 0, 1.0], np.float32)  # close (and keep squeezing)
        if np.all(fingers < robot_model.FINGER_OPEN_M - 0.005):
            return self._move(tcp, tcp + np.array([0, 0, 0.02]), -1.0)  # re-open while backing off
        if xy_err < 0.01:
            return self._move(tcp, grasp_point, -1.0)  # descend
        return self._move(tcp, np.r_[cube[:2], cube[2] + HOVER_M], -1.0)  # approach from above


def run_episodes(env: gym.Env, policy, episodes: int, seed: int = 0) -> list[dict]:
    """Run ``episodes`` seeded episodes; returns per-episode ``{return, success, steps, stage}``."""
    out = []
    for i in range(episodes):
        obs, info = env.reset(seed=seed + i)
        total, stage, done, steps = 0.0, 0, False, 0
        while not done:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            total += reward
            steps += 1
            stage = max(stage, info.get("stage", 0))
            done = terminated or truncated
        out.append({"return": total, "success": bool(info["is_success"]), "steps": steps, "stage": stage})
    return out


def main(argv: list[str] | None = None) -> int:
    import drake_env  # noqa: F401  (registers the envs)

    class Parser(argparse.ArgumentParser):
        def error(self, message: str):  # one line, as the other programs' (argparse prints its usage too)
            self.exit(2, f"{self.prog}: error: {message}\n")

    parser = Parser(prog="ebeac-expert", description="Run the scripted expert and print its success rate.")
    parser.add_argument(
        "--env",
        default="drake_env/PickAndLift-v1",
        choices=[t[0] for t in drake_env.TASKS],
        help="task id (default: drake_env/PickAndLift-v1, ebeac-train's default env)",
    )
    parser.add_argument("--grasp-at", choices=["com", "centre"], help="v1 tasks: grasp at the CoM or the centre")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    problem = (
        "--episodes must be at least 1" if args.episodes < 1
        else f"--seed must be >= 0, got {args.seed}" if args.seed < 0
        else f"--grasp-at applies to the v1 tasks only, not {args.env}" if args.grasp_at and args.env.endswith("-v0")
        else ""
    )  # fmt: skip
    if problem:
        print(f"ebeac-expert: error: {problem}", file=sys.stderr)
        return 2
    env = gym.make(args.env)
    results = run_episodes(env, Expert(env, grasp_at=args.grasp_at), args.episodes, args.seed)
    env.close()
    rate = np.mean([r["success"] for r in results])
    mean_return = np.mean([r["return"] for r in results])
    print(f"{args.env}: expert success rate {rate:.0%} over {args.episodes} episodes, mean return {mean_return:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
