"""Recording episodes: rgb_array videos (imageio + its bundled ffmpeg) and Meshcat HTML replays.

Both wrap :func:`ebeac.eval.evaluate.run_episode`: a :class:`VideoWriter` collects ``env.render()`` frames through
the ``on_step`` hook; a replay starts Meshcat recording on the unwrapped Drake env before the episode and saves
one self-contained HTML file after it (``drake_env.ArmCubeEnv.save_recording``). Files are written atomically.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np

from ebeac.eval.evaluate import run_episode


def supports_replay(env: gym.Env) -> bool:
    """Whether ``env`` is a Drake env made with ``record=True`` (or ``render_mode="human"``)."""
    base = env.unwrapped
    return hasattr(base, "start_recording") and getattr(base.scene, "meshcat", None) is not None


class VideoWriter:
    """Collects rgb frames; ``save(path)`` encodes an mp4 (H.264 via imageio-ffmpeg) atomically."""

    def __init__(self, fps: int = 20):
        self.fps = fps
        self.frames: list[np.ndarray] = []

    def add(self, env: gym.Env) -> None:
        frame = env.render()
        if frame is None:
            raise RuntimeError("video needs an env made with render_mode='rgb_array'")
        self.frames.append(np.asarray(frame, dtype=np.uint8))

    def on_step(self, env, obs, reward, info) -> None:
        self.add(env)

    def save(self, path: str | os.PathLike) -> Path:
        import imageio.v2 as imageio

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=path.suffix)
        os.close(fd)
        try:
            with imageio.get_writer(tmp, fps=self.fps, codec="libx264", macro_block_size=8) as writer:
                for frame in self.frames:
                    writer.append_data(frame)
            os.chmod(tmp, 0o644)
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        return path


def record_episode(env: gym.Env, act, seed: int, video: VideoWriter | None = None, replay_path=None):
    """Run one episode with optional video frames and an HTML replay; returns ``(return, success, length, stage)``."""
    if replay_path is not None:
        if not supports_replay(env):
            raise ValueError("replays need a drake_env environment made with record=True")
        env.unwrapped.start_recording()
    hooks = []
    if video is not None:
        hooks.append(video.on_step)

    def on_step(e, obs, reward, info):
        for hook in hooks:
            hook(e, obs, reward, info)

    first = {"done": False}

    def act_and_grab(obs):
        if video is not None and not first["done"]:
            video.add(env)  # the frame after reset
            first["done"] = True
        return act(obs)

    result = run_episode(env, act_and_grab, seed, on_step)
    if replay_path is not None:
        env.unwrapped.save_recording(replay_path)
    return result
