"""The Meshcat HTML replay plays in a real headless browser with no server, and shows the scene."""

from __future__ import annotations

import gymnasium as gym
import imageio.v2 as imageio
import numpy as np

import drake_env  # noqa: F401
from drake_env.scripted import Expert
from tests.browser import screenshot


def scene_pixels(png) -> dict:
    """Counts of table-coloured (tan), cube-coloured (red) and robot-coloured (light grey) pixels."""
    img = imageio.imread(png)[:, :, :3].astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    return {
        "table": int(np.sum((r > 120) & (r - b > 50) & (g > 80) & (g < r))),
        "cube": int(np.sum((r > 150) & (g < 70) & (b < 70))),
        "robot": int(np.sum((abs(r - g) < 12) & (abs(g - b) < 12) & (r > 200) & (r < 250))),
        "total": int(r.size),
    }


def test_html_replay_shows_the_scene_in_chromium(tmp_path):
    env = gym.make("drake_env/PickAndLift-v0", record=True)
    expert = Expert(env)
    obs, _ = env.reset(seed=1)
    env.unwrapped.start_recording()
    for _ in range(40):
        obs, _, terminated, truncated, _ = env.step(expert(obs))
        if terminated or truncated:
            break
    html = tmp_path / "episode.html"
    env.unwrapped.save_recording(html)
    env.close()
    text = html.read_text()
    assert text.lstrip().startswith("<!DOCTYPE html>")
    assert "ws://" not in text.split("<script")[0]  # no server needed
    counts = scene_pixels(screenshot(html, tmp_path / "shot.png"))
    if counts["table"] < 0.05 * counts["total"]:  # a loaded machine can outrun the page: one slower retry
        counts = scene_pixels(screenshot(html, tmp_path / "shot2.png", budget_ms=20000))
    assert counts["table"] > 0.05 * counts["total"], counts
    assert counts["cube"] > 30, counts
    assert counts["robot"] > 500, counts


def test_blank_page_fails_the_pixel_check(tmp_path):
    """The pixel check can fail: a page without the scene has no table or cube pixels."""
    html = tmp_path / "blank.html"
    html.write_text("<!DOCTYPE html><html><body style='background:#ddd'>nothing</body></html>")
    counts = scene_pixels(screenshot(html, tmp_path / "shot.png", budget_ms=500))
    assert counts["table"] < 100 and counts["cube"] < 30
