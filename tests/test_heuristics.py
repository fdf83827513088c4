"""Heuristic families against ground truth: Drake's plant state, contact-based grasp, analytic cases."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from numpy.testing import assert_allclose
from pydrake.multibody.tree import JacobianWrtVariable

import drake_env  # noqa: F401  (registers the envs)
import heuristics
from drake_env.scripted import Expert
from heuristics import HeuristicObservation, HeuristicSet, Kinematics
from heuristics import families as F
from heuristics.registry import Scratch
from models.observation import OBSERVATION_LAYOUT as L

FAMILIES = ("distance", "alignment", "grasp", "com", "reachability", "plan")


@pytest.fixture(scope="module")
def kin() -> Kinematics:
    return Kinematics()


@pytest.fixture(scope="module")
def env():
    env = gym.make("drake_env/PickAndLift-v0")
    yield env
    env.close()


@pytest.fixture(scope="module")
def hs_all(kin) -> HeuristicSet:
    return HeuristicSet.parse("all", kin)


def drake_truth(env) -> dict:
    """Ground truth read from Drake's plant (what the heuristics must not read)."""
    s = env.unwrapped.scene
    plant, ctx = s.plant, s.plant_context
    palm = plant.GetFrameByName("gripper_base", s.robot)
    return {
        "p_WT": s.tcp_frame.CalcPoseInWorld(ctx).translation().copy(),
        "X_WG": palm.CalcPoseInWorld(ctx),
        "p_WC": plant.EvalBodyPoseInWorld(ctx, s.cube_body).translation().copy(),
        "p_WTarget": plant.EvalBodyPoseInWorld(ctx, s.target_body).translation().copy(),
        "p_WCom": plant.CalcCenterOfMassPositionInWorld(ctx, [s.cube_instance]).copy(),
    }


@pytest.fixture(scope="module")
def expert_steps(env) -> list[tuple[np.ndarray, dict, dict]]:
    """(obs, info, Drake truth) along expert episodes: seeds 0-4 plain, 5-6 grasp-and-hold (longer grasps)."""
    rows = []
    for seed in range(7):
        expert = Expert(env, hold=seed >= 5)
        obs, info = env.reset(seed=seed)
        rows.append((obs, info, drake_truth(env)))
        for _ in range(60 if seed >= 5 else 100):
            obs, _, terminated, truncated, info = env.step(expert(obs))
            rows.append((obs, info, drake_truth(env)))
            if terminated or truncated:
                break
    return rows


@pytest.fixture(scope="module")
def random_observations(env) -> np.ndarray:
    """1,000 observations from resets and random actions."""
    env.action_space.seed(0)
    out = []
    for ep in range(10):
        obs, _ = env.reset(seed=100 + ep)
        out.append(obs)
        for _ in range(99):
            obs, _, terminated, truncated, _ = env.step(env.action_space.sample())
            out.append(obs)
            if terminated or truncated:
                obs, _ = env.reset()
    return np.stack(out)


# ------------------------------------------------------------------------------------------------ API
def test_available_and_parse(kin):
    assert heuristics.available() == list(FAMILIES)
    hs = HeuristicSet.parse("distance, alignment,grasp", kin)
    assert hs.names == ("distance", "alignment", "grasp")
    assert hs.dim == 8 + 4 + 3 == len(hs.component_names) == hs.low.shape[0] == hs.high.shape[0]
    assert hs.component_names[:2] == ("tcp_to_cube_m", "cube_to_target_m") and "yaw_error_rad" in hs.component_names
    assert HeuristicSet.parse("grasp,distance", kin).names == ("grasp", "distance")
    every = HeuristicSet.parse("all", kin)
    assert every.names == FAMILIES and every.dim == sum(F.REGISTRY[n].dim for n in FAMILIES)
    assert len(set(every.component_names)) == every.dim
    for name in every.component_names:  # units (or 0/1, unit vector, index) in every name
        assert name.rsplit("_", 1)[1] in {"m", "rad", "bool", "m3", "unit", "idx"}, name
    assert np.all(np.isfinite(every.low)) and np.all(np.isfinite(every.high)) and np.all(every.low <= every.high)


@pytest.mark.parametrize(
    "spec, match",
    [("distance,bogus", "unknown heuristic 'bogus'"), ("grasp,grasp", "repeated"), ("", "empty"), (" , ", "empty")],
)
def test_parse_errors_name_the_valid_ones(kin, spec, match):
    with pytest.raises(ValueError, match=match) as err:
        HeuristicSet.parse(spec, kin)
    assert all(name in str(err.value) for name in FAMILIES)


def test_single_batch_and_standalone_agree(kin, hs_all, expert_steps):
    obs = np.stack([row[0] for row in expert_steps[:30]])
    batch = hs_all(obs)
    assert batch.shape == (30, hs_all.dim) and batch.dtype == np.float32
    fresh = HeuristicSet.parse("all", Kinematics(kin.model))
    for i in range(30):
        one = fresh(obs[i])
        assert one.shape == (hs_all.dim,)
        assert_allclose(batch[i], one, atol=2e-3)  # IK-derived components agree within the IK tolerance
        for name in ("distance", "alignment", "grasp", "com"):  # no IK: identical
            sl = hs_all.slices[name]
            assert_allclose(batch[i, sl], F.REGISTRY[name](kin, obs[i]), rtol=0, atol=0)
    with pytest.raises(ValueError, match="shape"):
        hs_all(np.zeros(38, np.float32))


# --------------------------------------------------------------------------------------------- distance
def test_distances_match_drake(kin, expert_steps):
    hs = HeuristicSet.parse("distance", kin)
    for obs, _, truth in expert_steps:
        z = hs(obs)
        assert z[0] == pytest.approx(np.linalg.norm(truth["p_WC"] - truth["p_WT"]), abs=2e-6)
        assert z[1] == pytest.approx(np.linalg.norm(truth["p_WTarget"] - truth["p_WC"]), abs=2e-6)
        assert_allclose(z[2:5], truth["p_WC"] - truth["p_WT"], atol=2e-6)
        assert_allclose(z[5:8], truth["p_WTarget"] - truth["p_WC"], atol=2e-6)


# -------------------------------------------------------------------------------------------- alignment
def _yaw_quat(yaw: float, roll: float = 0.0) -> np.ndarray:
    """(w, x, y, z) of Rz(yaw) Rx(roll)."""
    qz = np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
    qx = np.array([math.cos(roll / 2), math.sin(roll / 2), 0, 0])
    w1, x1, y1, z1 = qz
    w2, x2, y2, z2 = qx
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def _obs(base: np.ndarray, q=None, cube_quat=None, cube_pos=None, fingers=None, target=None) -> np.ndarray:
    obs = np.array(base, np.float32)
    for key, value in (("joint_pos", q), ("cube_quat", cube_quat), ("cube_pos", cube_pos)):
        if value is not None:
            obs[L[key]] = value
    if fingers is not None:
        obs[L["finger_pos"]] = fingers
    if target is not None:
        obs[L["target_pos"]] = target
    return obs


def test_alignment_constructed_yaws(kin, env, expert_steps):
    """yaw_error = (cube face yaw - closing-axis yaw) modulo 90 degrees, with the gripper yaw from Drake's FK."""
    base = expert_steps[0][0]
    hs = HeuristicSet.parse("alignment", kin)
    rng = np.random.default_rng(0)
    for _ in range(60):
        q = kin.home_q + np.r_[0, 0, 0, 0, 0, rng.uniform(-3, 3)]  # spin the gripper about the vertical
        R = env.unwrapped.tcp_pose(q).rotation().matrix()
        psi_gripper = math.atan2(R[1, 1], R[0, 1])
        psi_cube = rng.uniform(-2 * math.pi, 2 * math.pi)
        expected = np.mod(psi_cube - psi_gripper + math.pi / 4, math.pi / 2) - math.pi / 4
        if abs(abs(expected) - math.pi / 4) < 1e-4:
            continue  # on the wrap-around boundary both signs are right
        z = hs(_obs(base, q=q, cube_quat=_yaw_quat(psi_cube)))
        assert z[0] == pytest.approx(expected, abs=1e-5)
        assert z[1] == pytest.approx(math.acos(np.clip(-R[2, 2], -1, 1)), abs=1e-5)
        assert z[3] == pytest.approx(np.mod(psi_cube + math.pi / 4, math.pi / 2) - math.pi / 4, abs=1e-5)
    # Home: closing axis along world -x (yaw pi). Quarter turns of the cube change nothing; 0.9 rad wraps to 0.9 - pi/2.
    for cube_yaw, expected in ((0.3, 0.3), (0.3 + math.pi / 2, 0.3), (0.3 - math.pi, 0.3), (0.9, 0.9 - math.pi / 2)):
        z = hs(_obs(base, q=kin.home_q, cube_quat=_yaw_quat(cube_yaw)))
        assert z[0] == pytest.approx(expected, abs=1e-5)
        assert abs(z[1]) < 1e-3 and abs(z[2]) < 1e-5  # top-down gripper, flat cube
    # Approach-axis tilt by wrist_2 (checked against Drake), cube tipped about x, and face down (symmetric).
    q = kin.home_q + np.r_[0, 0, 0, 0, 0.4, 0]
    R = env.unwrapped.tcp_pose(q).rotation().matrix()
    z = hs(_obs(base, q=q, cube_quat=_yaw_quat(0.2, roll=0.3)))
    assert z[1] == pytest.approx(math.acos(-R[2, 2]), abs=1e-5) and z[1] == pytest.approx(0.4, abs=2e-3)
    assert z[2] == pytest.approx(0.3, abs=1e-5)
    z = hs(_obs(base, q=kin.home_q, cube_quat=_yaw_quat(0.2, roll=math.pi / 2)))
    assert z[2] == pytest.approx(0.0, abs=1e-5) and z[0] == pytest.approx(0.2, abs=1e-3)


# ------------------------------------------------------------------------------------------------ grasp
def test_grasp_agrees_with_contacts_along_expert_episodes(kin, expert_steps):
    hs = HeuristicSet.parse("grasp", kin)
    z = np.stack([hs(obs) for obs, _, _ in expert_steps])
    grasped = np.array([info["is_grasped"] for _, info, _ in expert_steps])
    assert grasped.sum() >= 50 and (~grasped).sum() >= 50  # both classes are well represented
    assert np.mean((z[:, 1] > 0.5) == grasped) >= 0.95
    assert np.mean(z[grasped, 0]) >= 0.95 and np.all(z[:, 1] <= z[:, 0])  # closed on it implies between
    stage = np.array([info["stage"] for _, info, _ in expert_steps])
    lifted = z[:, 2] > 0.5
    assert np.mean(lifted[grasped] == (stage[grasped] == 2)) >= 0.95


def _settle(env, action, steps):
    info = {}
    for _ in range(steps):
        obs, _, _, _, info = env.step(np.array(action, np.float32))
    return obs, info


def test_grasp_constructed_cases(kin, env):
    """Exact agreement with Drake's contact forces in constructed grasp / no-grasp states."""
    hs = HeuristicSet.parse("grasp", kin)
    base = env.unwrapped
    cube = np.array([0.28, 0.06, 0.02])
    q_at_cube = kin.ik(cube, top_down=True).q
    env.reset(seed=0)
    # 1. Cube between the open fingers, not touched: between, not closed, not grasped.
    base._set_state(q_at_cube, [0.045, 0.045], cube, 0.1, [0.3, 0.0, 0.2])
    obs, info = _settle(env, [0, 0, 0, -1], 2)
    assert not info["is_grasped"] and tuple(hs(obs)) == (1.0, 0.0, 0.0)
    # 2. Close on it: grasped; then lift 6 cm: grasped and lifted.
    obs, info = _settle(env, [0, 0, 0, 1], 10)
    assert info["is_grasped"] and tuple(hs(obs)) == (1.0, 1.0, 0.0)
    obs, info = _settle(env, [0, 0, 0.5, 1], 4)
    assert info["is_grasped"] and tuple(hs(obs)) == (1.0, 1.0, 1.0)
    # 3. Fingers closed on nothing (cube 15 cm away): nothing.
    base._set_state(q_at_cube, [0.045, 0.045], cube + [0.0, 0.15, 0.0], 0.0, [0.3, 0.0, 0.2])
    obs, info = _settle(env, [0, 0, 0, 1], 10)
    assert not info["is_grasped"] and tuple(hs(obs)) == (0.0, 0.0, 0.0)
    # 4. Cube under the fingertips (TCP 8 cm above it), open: not between.
    base._set_state(kin.ik(cube + [0, 0, 0.08], top_down=True).q, [0.045, 0.045], cube, 0.0, [0.3, 0.0, 0.2])
    obs, info = _settle(env, [0, 0, 0, -1], 2)
    assert not info["is_grasped"] and tuple(hs(obs)) == (0.0, 0.0, 0.0)


# -------------------------------------------------------------------------------------------------- com
def test_com_matches_drake(kin, expert_steps):
    hs = HeuristicSet.parse("com", kin)
    for obs, _, truth in expert_steps:
        X_WG = truth["X_WG"]
        expected = X_WG.rotation().matrix().T @ (truth["p_WCom"] - truth["p_WT"])
        z = hs(obs)
        assert_allclose(z[:3], expected, atol=2e-6)
        assert z[3] == pytest.approx(np.linalg.norm(expected), abs=2e-6)


# ----------------------------------------------------------------------------------------- reachability
def test_reachability(kin, env, expert_steps):
    hs = HeuristicSet.parse("reachability", kin)
    scene = env.unwrapped.scene
    world, cols = scene.plant.world_frame(), [j.velocity_start() for j in scene.arm_joint_indices]
    for obs, _, _ in expert_steps[::5]:
        s = Scratch().load(kin, obs)
        for name in ("pregrasp", "grasp", "target"):
            p_des, res = F.waypoint(kin, s, name)
            assert res.success
            assert np.linalg.norm(env.unwrapped.tcp_pose(res.q).translation() - p_des) < 1e-3  # Drake's FK
        z = hs(obs)
        assert tuple(z[:2]) == (1.0, 1.0)
        # independently of heuristics/kinematics.py: the limits and the Jacobian from Drake's plant
        q = obs[L["joint_pos"]].astype(float)[:6]
        margin = min(np.min(q - scene.robot_q_lower[:6]), np.min(scene.robot_q_upper[:6] - q))
        assert z[2] == pytest.approx(margin, abs=1e-6)
        scene.plant.SetPositions(scene.ik_context, scene.robot, np.r_[q, 0.0, 0.0])
        J = scene.plant.CalcJacobianSpatialVelocity(scene.ik_context, JacobianWrtVariable.kV, scene.tcp_frame,
                                                    np.zeros(3), world, world)[:, cols]  # fmt: skip
        assert z[3] == pytest.approx(abs(np.linalg.det(J)), rel=1e-6) and z[3] > 0
    base = expert_steps[0][0]
    far = _obs(base, target=[1.0, 0.0, 0.2])
    assert tuple(hs(far)[:2]) == (1.0, 0.0)
    far_cube = _obs(base, cube_pos=[0.0, 1.0, 0.02])
    assert tuple(hs(far_cube)[:2]) == (0.0, 1.0)


# ------------------------------------------------------------------------------------------------- plan
def test_plan_step_reduces_distance_to_waypoint(kin, expert_steps):
    hs = HeuristicSet.parse("plan", kin)
    other = kin.spawn()
    n_checked = 0
    for obs, _, _ in expert_steps:
        z = hs(obs)
        direction, dist, tcp_to_wp, phase = z[:6].astype(float), z[6], z[7], int(z[8])
        s = Scratch().load(other, obs)
        p_des, res = F.waypoint(other, s, F.WAYPOINTS[phase])
        assert phase == F.plan_phase(s) and z[9] == 1.0
        if tcp_to_wp < 5e-3:
            continue
        assert np.linalg.norm(direction) == pytest.approx(1.0, abs=1e-5)
        q = obs[L["joint_pos"]].astype(float)
        step = min(0.02, 0.5 * dist)
        before = np.linalg.norm(other.tcp_pose(q).translation - p_des)
        after = np.linalg.norm(other.tcp_pose(q + step * direction).translation - p_des)
        assert before == pytest.approx(tcp_to_wp, abs=1e-5)
        assert after < before
        assert np.linalg.norm(q + step * direction - res.q) < dist
        n_checked += 1
    assert n_checked >= 30


def test_ik_cache_does_not_change_results(kin, expert_steps):
    """Sequential (warm cache) and cold (cache cleared before every observation) agree within IK tolerance."""
    warm = HeuristicSet.parse("reachability,plan", kin)
    cold = HeuristicSet.parse("reachability,plan", Kinematics(kin.model))
    for obs, _, _ in expert_steps:
        cold.kin.ik_cache.clear()
        z_warm, z_cold = warm(obs), cold(obs)
        assert_allclose(z_warm[[0, 1, 12, 13]], z_cold[[0, 1, 12, 13]], atol=0)  # reachable flags, phase
        assert_allclose(z_warm[2:4], z_cold[2:4], atol=1e-6)
        dq_warm = z_warm[4:10] * z_warm[10]
        dq_cold = z_cold[4:10] * z_cold[10]
        assert_allclose(dq_warm, dq_cold, atol=5e-3)
        assert z_warm[11] == pytest.approx(z_cold[11], abs=1e-6)
    assert kin.ik_cache.hits > kin.ik_cache.misses


# ----------------------------------------------------------------------------------------------- bounds
def test_finite_and_within_bounds(kin, hs_all, env, random_observations):
    z = hs_all(random_observations)
    assert random_observations.shape[0] == 1000
    assert np.all(np.isfinite(z))
    bad = [(hs_all.component_names[j]) for j in np.flatnonzero(np.any((z < hs_all.low) | (z > hs_all.high), axis=0))]
    assert not bad, bad
    # Any observation in the env's observation box (here 100 uniform samples) stays within the bounds too.
    space = env.observation_space
    space.seed(1)
    z = hs_all(np.stack([space.sample() for _ in range(100)]))
    assert np.all(np.isfinite(z)) and np.all(z >= hs_all.low) and np.all(z <= hs_all.high)


def test_alignment_yaw_error_is_exact_upright_and_documented_when_tilted(kin, expert_steps):
    """yaw_error against a brute-force minimum over both side-face normals' projected yaws (each way, mod 180
    degrees): equal for an upright cube, within the docstring's figures (0.02 / 0.13 rad) for tilts of 0.2 / 0.5."""
    from models.observation import OBSERVATION_LAYOUT as L

    hs = HeuristicSet.parse("alignment", kin)
    base = expert_steps[0][0]
    rot = kin.tcp_pose(base[L["joint_pos"]].astype(float)).rotation
    psi_gripper = math.atan2(rot[1, 1], rot[0, 1])

    def nearest(r_wc):
        up = int(np.argmax(np.abs(r_wc[2])))
        errors = [
            (math.atan2(r_wc[1, k], r_wc[0, k]) - psi_gripper + shift + math.pi) % (2 * math.pi) - math.pi
            for k in range(3) if k != up for shift in (0.0, math.pi)
        ]  # fmt: skip
        return min(errors, key=abs)

    def rotation(axis, angle):  # Rodrigues
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k

    def quat(r):  # w x y z of a rotation matrix (w > 0 branch suffices away from 180 degrees)
        w = math.sqrt(max(1.0 + np.trace(r), 1e-12)) / 2
        return [w, (r[2, 1] - r[1, 2]) / (4 * w), (r[0, 2] - r[2, 0]) / (4 * w), (r[1, 0] - r[0, 1]) / (4 * w)]

    rng = np.random.default_rng(0)
    for tilt, bound in ((0.0, 1e-5), (0.2, 0.021), (0.5, 0.131)):
        worst = 0.0
        for _ in range(300):
            axis = np.r_[rng.normal(size=2), 0.0]
            r = rotation(axis / np.linalg.norm(axis), tilt) @ rotation(np.array([0.0, 0.0, 1.0]), rng.uniform(-3, 3))
            obs = base.copy()
            obs[L["cube_quat"]] = quat(r)
            d = abs(float(hs(obs)[0]) - nearest(r))
            worst = max(worst, min(d, abs(math.pi / 2 - d)))
        assert worst <= bound, (tilt, worst)


def test_com_bounds_hold_for_the_worst_observation_in_the_box(kin):
    """A com component is a coordinate in the rotated palm frame: it can reach the whole TCP-to-cube distance,
    beyond DIFF_M, with the cube in a corner of the box along a tool axis. Such an observation stays in bounds."""
    import pinocchio as pin

    from models.observation import OBSERVATION_LAYOUT as L

    hs = HeuristicSet.parse("com", kin)
    rng = np.random.default_rng(0)
    worst, worst_obs = 0.0, None
    for q in rng.uniform(kin.arm_lower, kin.arm_upper, (20_000, 6)):
        pose = kin.tcp_pose(q)
        for u in (*pose.rotation.T, *-pose.rotation.T):  # each tool axis, both ways
            cube = 2.0 * np.sign(u)  # the box corner farthest along it
            if (value := float(u @ (cube - pose.translation))) > worst:
                obs = np.zeros(39, np.float32)
                obs[L["joint_pos"]], obs[L["finger_pos"]] = q, 0.045
                obs[L["tcp_pos"]] = np.clip(pose.translation, -2, 2)
                obs[L["tcp_quat"]] = pin.Quaternion(pose.rotation).coeffs()[[3, 0, 1, 2]]
                obs[L["cube_pos"]], obs[L["cube_quat"]] = cube, [1.0, 0.0, 0.0, 0.0]
                worst, worst_obs = value, obs
    z = hs(worst_obs)
    assert np.abs(z[:3]).max() > heuristics.families.DIFF_M  # beyond the old bound of a world-axis difference
    assert np.all(z >= hs.low) and np.all(z <= hs.high)


# ---------------------------------------------------------------------------------------------- wrapper
def _wrapped(max_steps: int = 5):
    return HeuristicObservation(gym.make("drake_env/PickAndLift-v0", max_episode_steps=max_steps), "distance,grasp")


def test_wrapper_single_env(kin):
    env = _wrapped()
    try:
        space = env.observation_space
        assert isinstance(space, gym.spaces.Dict) and space["heuristic"].shape == (11,)
        assert np.all(np.isfinite(space["heuristic"].low)) and np.all(np.isfinite(space["heuristic"].high))
        obs, _ = env.reset(seed=0)
        assert space.contains(obs)
        assert_allclose(obs["heuristic"], HeuristicSet.parse("distance,grasp", kin)(obs["state"]), atol=1e-6)
        obs, *_ = env.step(env.action_space.sample())
        assert space.contains(obs)
    finally:
        env.close()
    with pytest.raises(ValueError, match="unknown heuristic"):
        HeuristicObservation(gym.make("drake_env/Reach-v0"), "distance,nope")


def test_a_seeded_reset_starts_the_ik_cache_afresh():
    """z of an episode begun with a seed does not depend on the process's past (exact resume): a seeded reset clears
    the IK warm starts, so the same seeded episode gives bit-identical z in a used and in a fresh wrapper."""

    def episode(env, seed):
        zs = [env.reset(seed=seed)[0]["heuristic"]]
        assert env.heuristic_set.kin.ik_cache.hits == 0  # nothing left from earlier episodes
        env.action_space.seed(seed)
        for _ in range(4):
            zs.append(env.step(env.action_space.sample())[0]["heuristic"])
        return np.stack(zs)

    def make():
        return HeuristicObservation(gym.make("drake_env/PickAndLift-v0", max_episode_steps=10), "reachability,plan")

    used, fresh = make(), make()
    try:
        first = episode(used, 3)
        assert used.heuristic_set.kin.ik_cache.hits > 0  # the cache was used within the episode
        episode(used, 4)
        np.testing.assert_array_equal(episode(used, 3), first)
        np.testing.assert_array_equal(episode(fresh, 3), first)
    finally:
        used.close()
        fresh.close()


@pytest.mark.parametrize("vector_cls", [gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv])
def test_wrapper_in_vector_envs(kin, vector_cls):
    venv = vector_cls([_wrapped, _wrapped], autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)
    try:
        hs = HeuristicSet.parse("distance,grasp", kin)
        obs, _ = venv.reset(seed=[0, 1])
        venv.action_space.seed(0)
        assert obs["state"].shape == (2, 39) and obs["heuristic"].shape == (2, hs.dim)
        ends = 0
        for _ in range(7):  # crosses the 5-step time limit: autoreset
            obs, _, _, truncated, info = venv.step(venv.action_space.sample())
            assert_allclose(obs["heuristic"], hs(obs["state"]), atol=1e-6)
            assert np.all(obs["heuristic"] >= hs.low) and np.all(obs["heuristic"] <= hs.high)
            for i in np.flatnonzero(truncated):
                ends += 1
                final = info["final_obs"][int(i)]
                assert set(final) == {"state", "heuristic"}
                assert_allclose(final["heuristic"], hs(final["state"]), atol=1e-6)
        assert ends == 2  # both envs hit the limit once (step 5), so each one's final observation was checked
    finally:
        venv.close()
