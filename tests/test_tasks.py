"""The v1 task layer: every v1 task passes Gymnasium's checker, is deterministic, documents itself, and refuses bad
options and bad objects in one line."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import drake_env
from drake_env.objects import GoalSpec, ObjectSpec
from models.observation import OBSERVATION_LAYOUT

V1 = [task_id for task_id, _, _ in drake_env.TASKS if task_id.endswith("-v1")]


@pytest.fixture(scope="module", params=V1)
def env(request):
    env = gym.make(request.param)
    yield env
    env.close()


def test_check_env_passes_without_warnings(env):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    assert [str(w.message) for w in caught] == []


def test_seeded_rollouts_are_deterministic(env):
    def rollout(seed):
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        out = [obs]
        for _ in range(10):
            obs, *_ = env.step(rng.uniform(-1, 1, 4).astype(np.float32))
            out.append(obs)
        return np.stack(out)

    np.testing.assert_array_equal(rollout(4), rollout(4))


def test_layout_has_per_object_slices_and_docstring_sections(env):
    base = env.unwrapped
    layout = base.observation_layout
    for spec in base.objects:
        for part, n in (("pos", 3), ("quat", 4), ("vel", 3), ("angvel", 3), ("com", 3)):
            sl = layout[f"{spec.name}_{part}"]
            assert sl.stop - sl.start == n
    assert max(s.stop for s in layout.values()) == env.observation_space.shape[0]
    for section in ("## Rewards", "## Starting State", "## Episode End", "## Version History"):
        assert section in type(base).__doc__


def test_pick_and_lift_v1_starts_where_v0_does():
    v0, v1 = gym.make("drake_env/PickAndLift-v0"), gym.make("drake_env/PickAndLift-v1")
    layout = v1.unwrapped.observation_layout
    assert {k: layout[k] for k in OBSERVATION_LAYOUT} == OBSERVATION_LAYOUT
    for seed in (0, 5):
        np.testing.assert_array_equal(v0.reset(seed=seed)[0], v1.reset(seed=seed)[0][:39])
    v0.close()
    v1.close()


def test_unknown_task_option_is_one_line():
    with pytest.raises(ValueError, match=r"unknown option 'colour'; valid: action_mode, render_mode") as exc:
        gym.make("drake_env/PickAndLift-v1", colour="blue")
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(size=(0.04, 0.0, 0.04)), "size must be 3 positive extents"),
        (dict(size=(0.04, -0.01, 0.04)), "size must be 3 positive extents"),
        (dict(mass=0.0), "mass must be a positive number"),
        (dict(mass=-1.0), "mass must be a positive number"),
        (dict(shape="sphere"), "unknown shape 'sphere'; valid: box"),
        (dict(com=(0.03, 0, 0)), "must lie inside the box"),
        (dict(friction=0.0), "friction must be positive"),
    ],
)
def test_bad_object_is_one_line(kwargs, match):
    with pytest.raises(ValueError, match=match) as exc:
        ObjectSpec("box", **kwargs)
    assert "\n" not in str(exc.value)


def test_bad_goal_is_one_line():
    with pytest.raises(ValueError, match="radius must be positive"):
        GoalSpec("goal", radius=0.0)


def test_expert_solves_the_task_from_the_observation(env):
    """The scripted expert (drake_env.scripted.Expert) on 10 seeds (the 100-seed rates are in the README)."""
    from drake_env.scripted import Expert, run_episodes

    results = run_episodes(env, Expert(env), 10, seed=1000)
    assert sum(r["success"] for r in results) >= 9, results
    assert all(r["return"] > 100 for r in results if r["success"])


def test_off_centre_load_swings_when_grasped_at_its_centre():
    """The task's point: grasped at the geometric centre the box swings out of level; at its CoM it stays level."""
    from drake_env.scripted import Expert

    env = gym.make("drake_env/OffCentreLift-v1")
    max_tilt = {}
    for grasp_at in ("centre", "com"):
        expert, tilts = Expert(env, grasp_at=grasp_at), []
        for seed in range(3):
            obs, info = env.reset(seed=seed)
            worst = 0.0
            for _ in range(40):
                obs, _, terminated, truncated, info = env.step(expert(obs))
                if info["stage"] == 2:
                    worst = max(worst, info["tilt_rad"])
                if terminated or truncated:
                    break
            tilts.append(worst)
        max_tilt[grasp_at] = tilts
    env.close()
    assert min(max_tilt["centre"]) > np.radians(20) and max(max_tilt["com"]) < np.radians(10), max_tilt


def test_task_options_are_checked():
    with pytest.raises(ValueError, match="unknown option 'com_limit'; valid: .*com_offset_m"):
        gym.make("drake_env/OffCentreLift-v1", com_limit=0.05)
    with pytest.raises(ValueError, match="com_offset_m must be"):
        gym.make("drake_env/OffCentreLift-v1", com_offset_m=(0.05, 0.2))
    env = gym.make("drake_env/OffCentreLift-v1", com_offset_m=(0.0, 0.0))
    obs, _ = env.reset(seed=0)
    assert not obs[env.unwrapped.observation_layout["box_com"]].any()
    env.close()
