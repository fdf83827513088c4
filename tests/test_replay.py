"""The Meshcat HTML replay plays in a real headless browser with no server, and shows the scene."""

from __future__ import annotations

import os
import time
from pathlib import Path

import gymnasium as gym
import imageio.v2 as imageio
import numpy as np
import pytest

import drake_env  # noqa: F401
from drake_env.scripted import Expert
from tests.browser import NO_CHROMIUM, REQUIRE_BROWSER_ENV, chromium, screenshot, skip_or_fail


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
        counts = scene_pixels(screenshot(html, tmp_path / "shot2.png", settle_ms=8000))
    assert counts["table"] > 0.05 * counts["total"], counts
    assert counts["cube"] > 30, counts
    assert counts["robot"] > 500, counts


def test_blank_page_fails_the_pixel_check(tmp_path):
    """The pixel check can fail: a page without the scene has no table or cube pixels."""
    html = tmp_path / "blank.html"
    html.write_text("<!DOCTYPE html><html><body style='background:#ddd'>nothing</body></html>")
    counts = scene_pixels(screenshot(html, tmp_path / "shot.png", settle_ms=0))
    assert counts["table"] < 100 and counts["cube"] < 30


def test_a_missing_page_is_an_error_not_a_screenshot_of_chromiums_error_page(tmp_path):
    with pytest.raises(RuntimeError, match="could not open"):
        screenshot(tmp_path / "missing.html", tmp_path / "shot.png", settle_ms=0)
    assert not (tmp_path / "shot.png").exists()


def test_a_page_that_never_loads_is_killed_and_fails_when_the_browser_is_required(tmp_path, monkeypatch):
    """The screenshot helper cannot hang the suite: a page whose script never ends is given up after its time on
    each try, its browser killed, and the check fails (with the browser required) rather than passing or waiting."""
    if chromium() is None:
        skip_or_fail(NO_CHROMIUM)
    html = tmp_path / "busy.html"
    html.write_text("<!DOCTYPE html><html><body><script>while (true) {}</script></body></html>")
    monkeypatch.setenv(REQUIRE_BROWSER_ENV, "1")
    start = time.monotonic()
    with pytest.raises(pytest.fail.Exception, match="hung 2 times for 5 s on busy.html"):
        screenshot(html, tmp_path / "shot.png", timeout_s=5, tries=2)
    assert time.monotonic() - start < 30
    assert not (tmp_path / "shot.png").exists()
    profiles = [str(tmp_path / f"chromium-profile-shot-{k}") for k in (0, 1)]
    assert all(Path(p).is_dir() for p in profiles)  # both tries started a browser
    # chromium's crash handler leaves the process group and exits by itself within a few seconds: wait for it;
    # a browser that was not killed keeps running its page's endless script
    deadline = time.monotonic() + 10
    while (left := _processes_naming(profiles)) and time.monotonic() < deadline:
        time.sleep(0.5)
    assert left == [], f"a killed browser left processes behind: {left}"


def _processes_naming(needles: list[str]) -> list[str]:
    return [pid for pid in os.listdir("/proc") if pid.isdigit() and any(n in _cmdline(pid) for n in needles)]


def _cmdline(pid: str) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
    except OSError:
        return ""


def test_a_closed_recording_env_survives_garbage_collection_on_another_thread():
    """Drake aborts the process (std::terminate) when a Meshcat is destroyed off the thread that made it. A Ray
    worker collects garbage on a background thread, so a recording env left to the collector killed sweep
    trials; ``close()`` now frees the Meshcat on its own thread. Run in a child process: the failure is an abort."""
    import subprocess
    import sys

    script = (
        "import gc, threading\n"
        "from ebeac.rollout.envs import make_env\n"
        "env = make_env('drake_env/PickAndLift-v0', 'distance', record=True)\n"
        "env.reset(seed=0)\n"
        "env.close()\n"
        "del env\n"
        "t = threading.Thread(target=gc.collect)\n"
        "t.start()\n"
        "t.join()\n"
        "print('survived')\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and "survived" in done.stdout, done.stderr[-2000:]


def _listening_addresses(port: int) -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp{,6}) of the sockets listening on ``port``."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table) as f:
            for line in f.read().splitlines()[1:]:
                local, state = line.split()[1], line.split()[3]
                address, hex_port = local.rsplit(":", 1)
                if state == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
                    found.append(address)
    return found


def test_meshcat_says_listening_once_and_listens_on_loopback_only(tmp_path, caplog, monkeypatch):
    """A training run records a replay at every evaluation, a sweep worker makes a recording env per trial: the
    "Meshcat listening" line comes once per process (later ones at DEBUG), and no Meshcat is reachable from
    another machine."""
    import logging

    from drake_env import base
    from ebeac.eval.recording import record_episode
    from ebeac.rollout.envs import make_env

    monkeypatch.setattr(base, "_meshcat_announced", False)  # as in a fresh process
    caplog.set_level(logging.INFO, logger="drake")
    envs = [make_env("drake_env/Reach-v0", "", record=True) for _ in range(2)]
    try:
        for k, env in enumerate(envs):
            for evaluation in range(2):
                record_episode(env, lambda o: np.zeros(4, np.float32), 0, None, tmp_path / f"{k}-{evaluation}.html")
            url = env.unwrapped.scene.meshcat.web_url()
            addresses = _listening_addresses(int(url.rsplit(":", 1)[1]))
            assert addresses and set(addresses) <= {"0100007F", "00000000000000000000000001000000"}, (url, addresses)
    finally:
        for env in envs:
            env.close()
    said = [r for r in caplog.records if r.name == "drake" and "Meshcat listening" in r.getMessage()]
    assert len(said) == 1 and said[0].levelno == logging.INFO, [r.getMessage() for r in said]
    assert len(list(tmp_path.glob("*.html"))) == 4
