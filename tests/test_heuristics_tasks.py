"""Every heuristic family on every v1 task, against Drake's ground truth (poses, Jacobians, the CoM from the body's
spatial inertia in the plant context, the goal point, the holding grasp): the heuristics read only the observation
through the task's view (heuristics.view), Drake is read here only."""

from __future__ import annotations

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


def test_view_names_the_active_object_and_goal(task):
    env_id, env, _ = task
    view = env.heuristic_set.view
    assert view.dim == env.observation_space["state"].shape[0] and view.obj_com is not None
    if env_id == "drake_env/Stack-v1":
        layout = env.unwrapped.observation_layout
        assert view.obj_pos == layout["A_pos"] and view.goal == layout["B_pos"] and view.goal_offset[2] == 0.045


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
