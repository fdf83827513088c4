"""Pinocchio kinematics (heuristics.kinematics) against Drake's MultibodyPlant: two independent engines."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pinocchio as pin
import pytest
from numpy.testing import assert_allclose
from pydrake.multibody.tree import JacobianWrtVariable

import drake_env  # noqa: F401  (registers the envs)
from heuristics import Kinematics
from heuristics.kinematics import R_WTCP_DOWN, IKResult


@pytest.fixture(scope="module")
def kin() -> Kinematics:
    return Kinematics()


@pytest.fixture(scope="module")
def env():
    env = gym.make("drake_env/PickAndLift-v0")
    env.reset(seed=0)
    yield env
    env.close()


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle (rad) of the rotation taking R_a to R_b."""
    return float(np.linalg.norm(pin.log3(R_a.T @ R_b)))


def random_configurations(kin: Kinematics, n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(kin.arm_lower, kin.arm_upper, (n, 6))


def test_tcp_pose_matches_drake(kin, env):
    """Pinocchio FK of ``tcp`` equals Drake's pose of the same frame for 250 random configurations."""
    for q in random_configurations(kin, 250, seed=1):
        X_WT_drake = env.unwrapped.tcp_pose(q)
        X_WT_pin = kin.tcp_pose(q)
        assert_allclose(X_WT_pin.translation, X_WT_drake.translation(), rtol=0, atol=1e-9)
        assert rotation_angle(X_WT_pin.rotation, X_WT_drake.rotation().matrix()) < 1e-9


def test_gripper_frame_and_fingers_match_drake(kin, env):
    """The palm frame (with finger positions in q) agrees too, and the tcp does not depend on the fingers."""
    s = env.unwrapped.scene
    palm = s.plant.GetFrameByName("gripper_base", s.robot)
    rng = np.random.default_rng(2)
    for q in random_configurations(kin, 20, seed=3):
        q8 = np.r_[q, rng.uniform(0, 0.045, 2)]
        s.plant.SetPositions(s.ik_context, s.robot, q8)
        X_WG = palm.CalcPoseInWorld(s.ik_context)
        X_WG_pin = kin.frame_pose(q8, "gripper_base")
        assert_allclose(X_WG_pin.translation, X_WG.translation(), atol=1e-9)
        assert rotation_angle(X_WG_pin.rotation, X_WG.rotation().matrix()) < 1e-9
        assert_allclose(kin.tcp_pose(q8).homogeneous, kin.tcp_pose(q).homogeneous, atol=1e-15)


def test_tcp_jacobian_matches_drake(kin, env):
    """LOCAL_WORLD_ALIGNED Jacobian = Drake's spatial-velocity Jacobian (rows swapped: Drake is angular first)."""
    s = env.unwrapped.scene
    plant, ctx, world = s.plant, s.ik_context, s.plant.world_frame()
    cols = [j.velocity_start() for j in s.arm_joint_indices]
    for q in random_configurations(kin, 20, seed=4):
        plant.SetPositions(ctx, s.robot, np.r_[q, 0.0, 0.0])
        J_drake = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, s.tcp_frame, np.zeros(3), world, world)
        J_pin = kin.tcp_jacobian(q, reference=pin.LOCAL_WORLD_ALIGNED)
        assert_allclose(J_pin[:3], J_drake[3:, cols], atol=1e-9)
        assert_allclose(J_pin[3:], J_drake[:3, cols], atol=1e-9)
        # The same Jacobian in LOCAL: rotate both halves by R_WT^T.
        R_WT = kin.tcp_pose(q).rotation
        J_local = kin.tcp_jacobian(q, reference=pin.LOCAL)
        assert_allclose(J_local[:3], R_WT.T @ J_pin[:3], atol=1e-12)
        assert_allclose(J_local[3:], R_WT.T @ J_pin[3:], atol=1e-12)


def test_manipulability(kin, env):
    """Against Drake's Jacobian: the 6x6 one's |det|, and the product of the translational rows' singular values."""
    s = env.unwrapped.scene
    plant, ctx, world = s.plant, s.ik_context, s.plant.world_frame()
    cols = [j.velocity_start() for j in s.arm_joint_indices]
    for q in random_configurations(kin, 10, seed=5):
        plant.SetPositions(ctx, s.robot, np.r_[q, 0.0, 0.0])
        J = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, s.tcp_frame, np.zeros(3), world, world)
        J = J[:, cols]  # angular rows first: the order changes no |det| and no singular value
        assert kin.manipulability(q) == pytest.approx(abs(np.linalg.det(J)), rel=1e-7, abs=1e-12)
        linear = np.prod(np.linalg.svd(J[3:], compute_uv=False))
        assert kin.manipulability(q, rows="linear") == pytest.approx(linear, rel=1e-7, abs=1e-12)
    # Wrist singularity: wrist_2 = 0 aligns the wrist_1 and wrist_3 axes.
    q = np.array(kin.home_q)
    q[4] = 0.0
    assert kin.manipulability(q) < 1e-9
    with pytest.raises(ValueError, match="rows"):
        kin.manipulability(q, rows="angular")


@pytest.mark.parametrize("top_down", [False, True])
def test_ik_solutions_confirmed_by_fk(kin, env, top_down):
    """IK reaches FK-generated goals; Drake's FK of the solution confirms it within 1 mm (and the orientation)."""
    rng = np.random.default_rng(6)
    for _ in range(25):
        if top_down:
            goal = rng.uniform([0.15, -0.15, 0.02], [0.40, 0.30, 0.30])
        else:
            goal = kin.tcp_pose(kin.home_q + rng.uniform(-0.6, 0.6, 6)).translation
        res = kin.ik(goal, kin.home_q, top_down=top_down)
        assert isinstance(res, IKResult) and res.success, (goal, res)
        assert np.all(res.q >= kin.arm_lower) and np.all(res.q <= kin.arm_upper)
        X = env.unwrapped.tcp_pose(res.q)
        assert np.linalg.norm(X.translation() - goal) < 1e-3
        if top_down:
            assert rotation_angle(X.rotation().matrix(), R_WTCP_DOWN) < 2e-3


def test_ik_warm_start_and_limits(kin):
    goal = np.array([0.3, 0.05, 0.1])
    cold = kin.ik(goal, top_down=True)
    warm = kin.ik(goal, cold.q, top_down=True)
    assert cold.success and cold.iterations > 0 and warm.success and warm.iterations == 0
    # Every iterate is clipped to the joint limits, even from a seed outside them.
    seed = kin.home_q.copy()
    seed[2] = 4.0  # elbow limit is +-pi
    res = kin.ik(goal, seed, top_down=True)
    assert np.all(res.q >= kin.arm_lower) and np.all(res.q <= kin.arm_upper)


def test_unreachable_flagged(kin):
    for goal in ([1.0, 0.0, 0.2], [0.0, 1.0, 0.15], [0.6, 0.6, 0.5]):
        res = kin.ik(np.array(goal), top_down=True)
        assert not res.success and res.position_error_m > 0.1


def test_spawn_shares_model_not_data(kin):
    other = kin.spawn()
    assert other.model is kin.model and other.data is not kin.data and other.ik_cache is not kin.ik_cache
    q1, q2 = kin.home_q, kin.home_q + 0.3
    p1 = kin.tcp_pose(q1).translation
    other.tcp_pose(q2)
    assert_allclose(kin.data.oMf[kin.tcp_id].translation, p1)


def test_q_shape_checked(kin):
    with pytest.raises(ValueError, match="shape"):
        kin.tcp_pose(np.zeros(7))
    with pytest.raises(ValueError, match="no frame"):
        kin.frame_pose(kin.home_q, "nonexistent_frame")
