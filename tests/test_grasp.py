"""The v1 grasp means holding (drake_env.grasp), tested in Drake: presses, expert grasps, tilted holds, one pad,
pads on each other. v0's permissive test is shown to count the press, as issue 18 found."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from pydrake.math import RigidTransform, RollPitchYaw

import drake_env  # noqa: F401
from drake_env.grasp import GRASP_MAX_ANGLE_DEG, GRASP_MIN_FORCE_N, is_holding, pad_angles_deg
from drake_env.scripted import Expert, run_episodes
from models.observation import OBSERVATION_LAYOUT as L

CLOSE = np.array([0, 0, 0, 1.0], np.float32)


@pytest.fixture(scope="module")
def v1():
    env = gym.make("drake_env/PickAndLift-v1")
    yield env
    env.close()


def press(env, seed, steps=50):
    """Close the gripper in the air above the cube, then push the fingertips 1 cm into its top face."""
    obs, _ = env.reset(seed=seed)
    grasped, rewards = [], []
    for t in range(steps):
        tcp, cube = obs[L["tcp_pos"]], obs[L["cube_pos"]]
        goal = np.r_[cube[:2], cube[2] + (0.01 if t >= 20 else 0.06)]
        action = np.r_[np.clip((goal - tcp) / 0.03, -1, 1), 1.0].astype(np.float32)
        obs, reward, _, _, info = env.step(action)
        grasped.append(info["is_grasped"])
        rewards.append(reward)
    return np.array(grasped), np.array(rewards)


def test_press_from_above_is_never_grasped_in_v1(v1):
    base = v1.unwrapped
    for seed in range(5):
        grasped, rewards = press(v1, seed)
        assert not grasped.any() and (rewards < 0).all()
        f = base.pad_forces.f_P["cube"]
        assert np.all(np.linalg.norm(f, axis=1) > 20.0)  # the pads do press on the cube ...
        assert np.all(pad_angles_deg(f) > 60.0)  # ... on its top face, far from their closing directions


def test_press_from_above_was_grasped_in_v0():
    env = gym.make("drake_env/PickAndLift-v0")
    grasped, rewards = press(env, 0)
    env.close()
    assert grasped[25:].all() and (rewards[25:] > 0.5).all()  # the loophole v1 closes


def test_the_main_commands_env_cannot_be_grasped_by_pressing():
    """``ebeac-train --heuristics distance,alignment,grasp`` (the README's main command, no ``--env``) trains on an
    env whose grasp the press from above does not pass: v1's, not v0's."""
    from ebeac.config import TrainConfig
    from ebeac.run.cli import build_parser

    args = vars(build_parser().parse_args(["--heuristics", "distance,alignment,grasp"]))
    env_id = TrainConfig(**args).env_id
    env = gym.make(env_id)
    try:
        for seed in range(2):
            grasped, rewards = press(env, seed)
            assert not grasped.any() and (rewards < 0).all(), env_id
    finally:
        env.close()


def test_expert_grasp_is_grasped(v1):
    base = v1.unwrapped
    results = run_episodes(v1, Expert(v1), 20, seed=100)
    assert sum(r["success"] for r in results) >= 19 and all(r["stage"] == 2 for r in results)
    obs, _ = v1.reset(seed=200)
    expert, held = Expert(v1), []
    for _ in range(30):
        obs, _, terminated, _, info = v1.step(expert(obs))
        if info["stage"] == 2:
            held.append(pad_angles_deg(base.pad_forces.f_P["cube"]).max())
        if terminated:
            break
    assert held and max(held) < GRASP_MAX_ANGLE_DEG - 10


def place_between_pads(env, rpy, fingers, z=0.06):
    """The cube in the air between the pads at pose ``rpy`` (world roll-pitch-yaw), fingers at ``fingers``."""
    base = env.unwrapped
    env.reset(seed=0)
    p = np.array([0.27, 0.10, z])
    q = base._home_q.copy()
    for _ in range(60):
        q = base._ik_step(q, p + [0, 0, 0.008])
    base.start(q, {"cube": RigidTransform(RollPitchYaw(*rpy), p)}, {"target": p + [0, 0, 0.1]}, fingers=fingers)
    return base


@pytest.mark.parametrize(
    "rpy,fingers",
    [((math.radians(30), 0, 0), 0.022), ((0, math.radians(20), 0), 0.027), ((0, 0, math.radians(30)), 0.029)],
    ids=["30deg-about-closing-axis", "20deg-about-pad-width-axis", "30deg-yaw"],
)
def test_tilted_hold_is_grasped(v1, rpy, fingers):
    """Defined in drake_env.grasp: a tilted hold counts while both pads push within 40 degrees of closing."""
    base = place_between_pads(v1, rpy, fingers)
    for _ in range(8):
        obs, _, _, _, info = v1.step(CLOSE)
    assert info["is_grasped"] and obs[L["cube_pos"]][2] > 0.05  # held in the air, not fallen
    assert np.all(pad_angles_deg(base.pad_forces.f_P["cube"]) < 20.0)


def test_one_pad_contact_is_not_grasped(v1):
    """Open fingers, the cube on the table touching the left pad's inner face; the gripper pushes it sideways."""
    base = v1.unwrapped
    v1.reset(seed=0)
    cube = np.array([0.27, 0.10, 0.02])
    q = base._home_q.copy()
    for _ in range(60):  # left pad face (world x = tcp_x - 0.045) 2 mm from the cube's -x face
        q = base._ik_step(q, cube + [0.045 - 0.02 - 0.002, 0, 0.008])
    base.start(q, {"cube": (cube, 0.0)}, {"target": cube + [0, 0, 0.15]})
    forces = []
    for _ in range(6):
        _, _, _, _, info = v1.step(np.array([0.3, 0, 0, -1.0], np.float32))
        assert not info["is_grasped"]
        forces.append(np.linalg.norm(base.pad_forces.f_P["cube"], axis=1))
    forces = np.array(forces)
    assert forces[:, 0].max() >= GRASP_MIN_FORCE_N and forces[:, 1].max() == 0.0  # one pad pushes, the other is off


def test_pads_touching_each_other_is_not_grasped(v1):
    """Closing on air: the pads meet each other (their pair is filtered), nothing is held."""
    base = v1.unwrapped
    v1.reset(seed=0)
    for _ in range(10):
        obs, _, _, _, info = v1.step(CLOSE)
        assert not info["is_grasped"]
    assert np.all(obs[L["finger_pos"]] < 0.002) and not base.pad_forces.f_P["cube"].any()


def test_is_holding_rule():
    closing = np.array([[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
    assert is_holding(5.0 * closing)
    assert not is_holding(0.9 * GRASP_MIN_FORCE_N * closing)  # too weak
    assert not is_holding(np.array([[0.0, -5.0, 0.0], [0.0, 0.0, 0.0]]))  # one pad
    tilt = math.radians(GRASP_MAX_ANGLE_DEG + 1)
    off = np.array([[0.0, -math.cos(tilt), math.sin(tilt)], [0.0, math.cos(tilt), math.sin(tilt)]])
    assert not is_holding(5.0 * off)  # outside the angle
    assert not is_holding(np.array([[0.0, 0.0, 5.0], [0.0, 0.0, 5.0]]))  # a press: along the approach axis
    assert not is_holding(-5.0 * closing)  # pulling (pads pushed apart)
