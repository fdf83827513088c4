"""Every heuristic family on every v1 task, against Drake's ground truth (poses, Jacobians, the CoM from the body's
spatial inertia in the plant context, the goal point, the holding grasp): the heuristics read only the observation
through the task's view (heuristics.view), Drake is read here only."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pinocchio as pin
import pytest
from numpy.testing import assert_allclose
from pydrake.multibody.tree import JacobianWrtVariable

import drake_env
from drake_env.scripted import Expert
from heuristics import HeuristicObservation, HeuristicSet, Kinematics
from heuristics.view import TaskView

V1 = [task_id for task_id, _, _ in drake_env.TASKS if not task_id.endswith("-v0")]  # every task of the task layer


def drake_truth(base) -> dict:
    s = base.scene
    plant, ctx = s.plant, s.plant_context
    b = base.binding
    body = s.bodies[b.object]
    goal_body = s.bodies[b.goal.removesuffix("_pos")]
    X_WT = s.tcp_frame.CalcPoseInWorld(ctx)
    return {
        "p_WT": X_WT.translation().copy(),
        "R_WT": X_WT.rotation().matrix().copy(),
        "R_WG": plant.GetFrameByName("gripper_base", s.robot).CalcPoseInWorld(ctx).rotation().matrix().copy(),
        "p_WC": plant.EvalBodyPoseInWorld(ctx, body).translation().copy(),
        "R_WC": plant.EvalBodyPoseInWorld(ctx, body).rotation().matrix().copy(),
        "p_WGoal": plant.EvalBodyPoseInWorld(ctx, goal_body).translation() + np.asarray(b.goal_offset),
        "p_WCom": plant.CalcCenterOfMassPositionInWorld(ctx, [s.instances[b.object]]).copy(),
    }


@pytest.fixture(scope="module", params=V1)
def task(request):
    """(env id, wrapped env, rows of (obs, info, truth)) along 2 expert episodes and 40 random steps."""
    env = HeuristicObservation(gym.make(request.param), "all")
    base = env.unwrapped
    expert, rows = Expert(env), []
    for seed in range(2):
        obs, info = env.reset(seed=seed)
        for _ in range(100):
            obs, _, terminated, truncated, info = env.step(expert(obs["state"]))
            rows.append((obs, info, drake_truth(base)))
            if terminated or truncated:
                break
    env.reset(seed=7)
    env.action_space.seed(7)
    for _ in range(40):
        obs, _, _, _, info = env.step(env.action_space.sample())
        rows.append((obs, info, drake_truth(base)))
    yield request.param, env, rows
    env.close()


# The object each task is about and the point it should reach, written here from the tasks' descriptions (not read
# from their bindings): (object, goal observation, goal offset z in m). A place goal is the 4 cm cube's centre resting
# on the table at the goal marker, whose centre is 1 mm up (0.02 - 0.001); a stack goal is A's centre on top of B's
# (their two half-heights).
EXPECTED_VIEW = {
    "drake_env/PickAndLift-v1": ("cube", "target_pos", 0.0),
    "drake_env/OffCentreLift-v1": ("box", "target_pos", 0.0),
    "drake_env/Stack-v1": ("A", "B_pos", 0.045),
    **{f"drake_env/PickAndPlace-v{k}": ("cube", "goal_pos", 0.019) for k in (1, 2, 3, 4)},
}


def test_view_names_the_active_object_and_goal(task):
    env_id, env, _ = task
    view = env.heuristic_set.view
    layout = env.unwrapped.observation_layout
    assert env_id in EXPECTED_VIEW, f"{env_id}: add its object and goal to EXPECTED_VIEW"
    obj, goal, offset_z = EXPECTED_VIEW[env_id]
    assert view.dim == env.observation_space["state"].shape[0]
    assert view.obj_pos == layout[f"{obj}_pos"] and view.obj_com == layout[f"{obj}_com"]
    assert view.goal == layout[goal]
    assert view.goal_offset[:2] == (0.0, 0.0) and view.goal_offset[2] == pytest.approx(offset_z)


def test_tcp_pose_and_jacobian_match_drake(task):
    _, env, rows = task
    kin, s = env.heuristic_set.kin, env.unwrapped.scene
    layout = env.unwrapped.observation_layout
    plant, ctx, world = s.plant, s.ik_context, s.plant.world_frame()
    cols = [j.velocity_start() - s.arm_joint_indices[0].velocity_start() for j in s.arm_joint_indices]
    for obs, _, truth in rows[::4]:
        q = obs["state"][layout["joint_pos"]].astype(float)
        X = kin.tcp_pose(q)
        assert_allclose(X.translation, truth["p_WT"], atol=1e-5)  # the observation holds float32 joint angles
        plant.SetPositions(ctx, s.robot, np.r_[q, 0.0, 0.0])
        J_drake = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, s.tcp_frame, np.zeros(3), world, world)
        start = s.arm_joint_indices[0].velocity_start()
        J_drake = J_drake[:, start : start + 6][:, cols]
        J_pin = kin.tcp_jacobian(q, reference=pin.LOCAL_WORLD_ALIGNED)
        assert_allclose(J_pin[:3], J_drake[3:], atol=1e-9)
        assert_allclose(J_pin[3:], J_drake[:3], atol=1e-9)


def test_distance_reads_the_active_object_and_goal(task):
    _, env, rows = task
    sl = env.heuristic_set.slices["distance"]
    for obs, _, truth in rows:
        z = obs["heuristic"][sl]
        assert_allclose(z[2:5], truth["p_WC"] - truth["p_WT"], atol=3e-6)
        assert_allclose(z[5:8], truth["p_WGoal"] - truth["p_WC"], atol=3e-6)
        assert z[0] == pytest.approx(np.linalg.norm(truth["p_WC"] - truth["p_WT"]), abs=3e-6)


def test_com_matches_drakes_spatial_inertia(task):
    """The ``com`` family against Drake's CoM of the object's body (its spatial inertia in the plant context, which
    OffCentreLift-v1 draws per episode)."""
    _, env, rows = task
    sl = env.heuristic_set.slices["com"]
    offsets = []
    for obs, _, truth in rows:
        expected = truth["R_WG"].T @ (truth["p_WCom"] - truth["p_WT"])
        assert_allclose(obs["heuristic"][sl][:3], expected, atol=3e-6)
        offsets.append(np.linalg.norm(truth["p_WCom"] - truth["p_WC"]))
    if env.unwrapped.spec.id == "drake_env/OffCentreLift-v1":
        assert min(offsets) >= 0.03 - 1e-6  # the CoM is off the centre, and com knows where


def test_grasp_signal_agrees_with_holding(task):
    _, env, rows = task
    sl = env.heuristic_set.slices["grasp"]
    closed = np.array([obs["heuristic"][sl][1] > 0.5 for obs, _, _ in rows])
    held = np.array([info["is_grasped"] for _, info, _ in rows])
    assert held.sum() >= 10
    assert np.mean(closed[held]) >= 0.9 and np.mean(closed == held) >= 0.85


def test_every_family_is_finite_and_within_bounds(task):
    _, env, rows = task
    hs = env.heuristic_set
    z = np.stack([obs["heuristic"] for obs, _, _ in rows])
    assert np.all(np.isfinite(z)) and np.all(z >= hs.low) and np.all(z <= hs.high)
    raw = hs(np.stack([obs["state"] for obs, _, _ in rows]))
    assert np.all(raw >= hs.low - 1e-6) and np.all(raw <= hs.high + 1e-6)  # within bounds before clipping too


def test_view_refuses_an_env_it_cannot_read():
    class Odd(gym.Env):
        observation_space = gym.spaces.Box(-1, 1, (5,))
        observation_layout = {"x": slice(0, 5)}

    with pytest.raises(ValueError, match="differs from v0's"):
        TaskView.from_env(Odd())
    with pytest.raises(ValueError, match="shape"):
        HeuristicSet.parse("distance", Kinematics())(np.zeros(42, np.float32))


@pytest.mark.parametrize("env_id", ["drake_env/PickAndLift-v0", *V1])
def test_python_m_heuristics_prints_the_table_for_any_task(env_id, capsys):
    from heuristics.__main__ import main

    assert main(["--env", env_id]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{env_id}: observation of") and "| `com` | 4 |" in out and "at the start" in out


def test_python_m_heuristics_unknown_env_is_one_line(capsys):
    from heuristics.__main__ import main

    assert main(["--env", "drake_env/Nope-v1"]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def narrowest_turn(R_WT: np.ndarray, R_WC: np.ndarray, half, period: float, step: float = 2e-4) -> float:
    """The yaw turn of the closing axis, within [-period/2, period/2], that makes the object narrowest between the
    pads: a brute-force search over turns of the object's width along the turned closing axis (a definition
    independent of the family's face-normal arithmetic)."""
    psi = math.atan2(R_WT[1, 1], R_WT[0, 1])
    turns = np.arange(-period / 2, period / 2, step)
    u = np.stack([np.cos(psi + turns), np.sin(psi + turns), np.zeros_like(turns)], axis=1)  # (n, 3) world
    width = np.abs(u @ R_WC) @ np.asarray(half)  # half-width along u of the box with axes R_WC
    return float(turns[np.argmin(width)])


def test_alignment_turns_the_pads_to_the_narrowest_width(task):
    """Along the expert's and random steps, wherever the object is upright: the family's yaw error is the turn that
    makes the object narrowest between the pads (Drake's poses, brute force). These states keep the error within
    about 45 degrees, where a 90- and a 180-degree period agree; the box's 180-degree period is checked over every
    yaw by the next test."""
    _, env, rows = task
    sl, half = env.heuristic_set.slices["alignment"], np.asarray(env.heuristic_set.view.half)
    period = math.pi / 2 if half[0] == half[1] == half[2] else math.pi
    checked = 0
    for obs, _, truth in rows:
        R_WC = truth["R_WC"]
        if math.acos(min(abs(R_WC[2]).max(), 1.0)) > 0.02:
            continue  # tilted: the family projects the face normal (its docstring bounds the error)
        want = narrowest_turn(truth["R_WT"], R_WC, half, period)
        if abs(abs(want) - period / 2) < 0.01:
            continue  # on the wrap-around both signs are right
        assert obs["heuristic"][sl][0] == pytest.approx(want, abs=2e-3)
        checked += 1
    assert checked >= 20


def test_alignment_on_the_long_box_over_every_yaw():
    """OffCentreLift-v1's box, upright at yaws all round, under a gripper spun about the vertical: the yaw error is
    the brute-force narrowest turn (period 180 degrees), never the turn along the box's 16 cm length."""
    env = HeuristicObservation(gym.make("drake_env/OffCentreLift-v1"), "alignment")
    base, hs = env.unwrapped, env.heuristic_set
    L, s = base.observation_layout, base.scene
    state = env.reset(seed=0)[0]["state"].copy()
    half = np.asarray(hs.view.half)
    assert half[0] > half[1] == half[2]  # a long box
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(80):
        q = hs.kin.home_q + np.r_[0, 0, 0, 0, 0, rng.uniform(-3, 3)]
        s.plant.SetPositions(s.ik_context, s.robot, np.r_[q, 0.0, 0.0])
        R_WT = s.tcp_frame.CalcPoseInWorld(s.ik_context).rotation().matrix()
        yaw = rng.uniform(-2 * math.pi, 2 * math.pi)
        R_WC = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
        obs = state.copy()
        obs[L["joint_pos"]] = q
        obs[L["box_quat"]] = [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
        want = narrowest_turn(R_WT, R_WC, half, math.pi)
        if abs(abs(want) - math.pi / 2) < 0.01:
            continue
        z = hs(obs)
        assert z[0] == pytest.approx(want, abs=2e-3)
        long_axis_turn = math.atan2(R_WC[1, 0], R_WC[0, 0]) - math.atan2(R_WT[1, 1], R_WT[0, 1])
        assert abs(math.remainder(z[0] - long_axis_turn, math.pi)) == pytest.approx(math.pi / 2, abs=2e-3)
        checked += 1
    assert checked >= 60
    env.close()
