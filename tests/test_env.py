"""Env API checks for drake_env: spaces, determinism, reward ranges, grasp detection, failure paths."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import drake_env  # noqa: F401
from drake_env.scripted import Expert, run_episodes
from models import robot as robot_model

ENVS = ["drake_env/PickAndLift-v0", "drake_env/Reach-v0"]


@pytest.fixture(scope="module")
def pick():
    env = gym.make("drake_env/PickAndLift-v0")
    yield env
    env.close()


@pytest.mark.parametrize("env_id", ENVS)
@pytest.mark.parametrize("mode", ["ee_delta", "joint_delta"])
def test_check_env_passes_without_warnings(env_id, mode):
    env = gym.make(env_id, action_mode=mode)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    assert [str(w.message) for w in caught] == []
    assert env.action_space.shape == ((4,) if mode == "ee_delta" else (7,))
    assert np.all(np.isfinite(env.observation_space.low)) and np.all(np.isfinite(env.observation_space.high))
    env.close()


def test_layout_names_and_units(pick):
    layout = pick.unwrapped.observation_layout
    for name, size in (("joint_pos", 6), ("joint_vel", 6), ("finger_pos", 2), ("tcp_pos", 3), ("cube_pos", 3)):
        assert layout[name].stop - layout[name].start == size
    assert layout["cube_quat"].stop - layout["cube_quat"].start == 4
    obs, _ = pick.reset(seed=3)
    q = obs[layout["cube_quat"]]
    assert np.isclose(np.linalg.norm(q), 1.0, atol=1e-5)
    assert np.isclose(obs[layout["cube_pos"]][2], 0.02, atol=2e-3)  # a 4 cm cube resting on the table (z = 0)


def _rollout(env, seed):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [obs]
    for _ in range(20):
        obs, *_ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        out.append(obs)
    return np.stack(out)


def test_seeded_reset_and_steps_are_deterministic(pick):
    a, b = _rollout(pick, 7), _rollout(pick, 7)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, _rollout(pick, 8))


def test_expert_solves_pick_and_lift(pick):
    results = run_episodes(pick, Expert(pick), 20, seed=100)
    successes = [r for r in results if r["success"]]
    assert len(successes) >= 19, results
    assert all(r["return"] > 100 for r in successes)


def test_do_nothing_return_is_negative(pick):
    (result,) = run_episodes(pick, lambda obs: np.array([0, 0, 0, -1], np.float32), 1, seed=5)
    assert result["return"] < 0 and result["stage"] == 0 and result["steps"] == 100


def test_grasp_and_hold_lands_between_0_and_100(pick):
    results = run_episodes(pick, Expert(pick, hold=True), 3, seed=11)
    for r in results:
        assert 0 < r["return"] < 100 and not r["success"] and r["stage"] >= 1, r


def _place(env, q_offset_xy, finger, seed=0):
    """Put the TCP over the cube centre (offset in xy), fingers at ``finger``, then settle one step."""
    base = env.unwrapped
    env.reset(seed=seed)
    cube = np.array([0.27, 0.10, 0.02])
    q = base._home_q.copy()
    for _ in range(60):
        q = base._ik_step(q, cube + np.r_[q_offset_xy, 0.0])
    base._set_state(q, [finger, finger], cube, 0.0, cube + [0, 0, 0.15])
    return base


def test_grasp_detection_constructed_cases(pick):
    base = _place(pick, [0.0, 0.0], robot_model.FINGER_OPEN_M)
    _, _, _, _, info = pick.step(np.array([0, 0, 0, -1], np.float32))
    assert not info["is_grasped"]  # open fingers around the cube
    for _ in range(6):
        _, _, _, _, info = pick.step(np.array([0, 0, 0, 1], np.float32))
    assert info["is_grasped"] and np.all(base.finger_cube_forces() >= 1.0)
    base = _place(pick, [0.15, 0.0], robot_model.FINGER_OPEN_M)
    for _ in range(8):
        _, _, _, _, info = pick.step(np.array([0, 0, 0, 1], np.float32))
    assert not info["is_grasped"] and np.all(base.finger_cube_forces() == 0.0)  # closed on air


def test_non_finite_or_misshaped_action_raises(pick):
    pick.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        pick.step(np.array([np.nan, 0, 0, 0], np.float32))
    with pytest.raises(ValueError, match="shape"):
        pick.step(np.zeros(3, np.float32))


def test_cube_leaving_workspace_is_a_sim_failure(pick):
    from pydrake.math import RigidTransform

    pick.reset(seed=0)
    base = pick.unwrapped
    base.scene.plant.SetFreeBodyPose(base.scene.plant_context, base.scene.cube_body, RigidTransform([3.0, 0, 0.5]))
    obs, reward, terminated, truncated, info = pick.step(np.zeros(4, np.float32))
    assert truncated and not terminated and info["sim_failure"] and "workspace" in info["sim_failure_reason"]
    assert np.all(np.isfinite(obs))


def test_solver_exception_is_a_sim_failure(pick, monkeypatch):
    pick.reset(seed=0)
    sim = pick.unwrapped.scene.simulator

    class Broken:
        def __getattr__(self, name):
            return getattr(sim, name)

        def AdvanceTo(self, t):
            raise RuntimeError("SAP solver failed to converge")

    monkeypatch.setattr(pick.unwrapped.scene, "simulator", Broken())
    obs, reward, terminated, truncated, info = pick.step(np.zeros(4, np.float32))
    assert truncated and info["sim_failure"] and "solver" in info["sim_failure_reason"]


def test_reach_expert_succeeds():
    env = gym.make("drake_env/Reach-v0")
    results = run_episodes(env, Expert(env), 5, seed=0)
    assert all(r["success"] for r in results)
    env.close()


def test_rgb_array_render_shows_the_scene():
    env = gym.make("drake_env/PickAndLift-v0", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # not a blank image
    env.close()


def test_bad_constructor_arguments():
    with pytest.raises(ValueError, match="action_mode"):
        gym.make("drake_env/PickAndLift-v0", action_mode="torque")


def test_step_reuses_no_caller_visible_buffer(pick):
    """The hot path reuses preallocated buffers: returned observations must still be fresh arrays, and the
    caller's action is clipped into a copy, never in place."""
    pick.reset(seed=1)
    action = np.array([2.0, -3.0, 0.5, 1.0])  # float64 and out of bounds: np.asarray would alias it
    before = action.copy()
    obs1, *_ = pick.step(action)
    obs2, *_ = pick.step(action)
    np.testing.assert_array_equal(action, before)
    assert not np.shares_memory(obs1, obs2) and not np.array_equal(obs1, obs2)
    assert not np.shares_memory(obs2, pick.unwrapped._obs)
