"""The v1 task layer: every v1 task passes Gymnasium's checker, is deterministic, documents itself, and refuses bad
options and bad objects in one line."""

from __future__ import annotations

import itertools
import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import drake_env
import drake_env.task_env
from drake_env.objects import GoalSpec, ObjectSpec
from models.observation import OBSERVATION_LAYOUT

V1 = [task_id for task_id, _, _ in drake_env.TASKS if not task_id.endswith("-v0")]  # every task of the task layer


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
    assert not np.array_equal(rollout(4)[0], rollout(5)[0])  # the seed draws the episode's start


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


def test_pick_and_place_v2_is_v1_plus_two_observed_vectors_and_its_reward():
    from drake_env.scripted import Expert

    v1, v2 = gym.make("drake_env/PickAndPlace-v1"), gym.make("drake_env/PickAndPlace-v2")
    L = v2.unwrapped.observation_layout
    o1, o2 = v1.reset(seed=3)[0], v2.reset(seed=3)[0]
    expert, held, done = Expert(v2), 0, False
    while not done:  # the expert's episode on v2, its actions replayed on v1
        np.testing.assert_array_equal(o1, o2[:42])  # the same scene, start and dynamics
        np.testing.assert_allclose(o2[L["tcp_to_cube"]], o2[L["cube_pos"]] - o2[L["tcp_pos"]], atol=1e-7)
        goal = o2[L["goal_pos"]] + np.array([0.0, 0.0, 0.02 - 0.001])  # the goal point: the resting cube's centre
        np.testing.assert_allclose(o2[L["cube_to_goal"]], goal - o2[L["cube_pos"]], atol=1e-7)
        a = expert(o2)
        o1, r1, *_, i1 = v1.step(a)
        o2, r2, term, trunc, i2 = v2.step(a)
        done = term or trunc
        if i2["is_grasped"] and not i2["is_placed"]:
            held += 1
            d = i2["cube_to_goal_m"]
            # written out, not imported: PickAndPlace-v2's registered reward (0.25 + 0.65 (1 - tanh 5d)) stays as it is
            assert r2 == pytest.approx(0.25 + 0.65 * (1 - math.tanh(5 * d)), abs=1e-6)  # float32 r
            assert r1 == pytest.approx(0.5 + 0.4 * (1 - math.tanh(5 * d)), abs=1e-6)
        else:
            assert r1 == r2  # reaching, placing and the success bonus are paid the same
    assert held > 10 and i2["is_success"]
    v1.close()
    v2.close()


def test_pick_and_place_v3_is_v2_with_its_reward():
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.math import RotationMatrix

    from drake_env.scripted import Expert
    from drake_env.tasks_v3.pick_and_place import open_fraction

    v2, v3 = gym.make("drake_env/PickAndPlace-v2"), gym.make("drake_env/PickAndPlace-v3")
    L = v3.unwrapped.observation_layout
    o2, o3 = v2.reset(seed=3)[0], v3.reset(seed=3)[0]
    expert, seen, done = Expert(v3), set(), False
    while not done:  # the expert's episode on v3, its actions replayed on v2
        np.testing.assert_array_equal(o2, o3)  # the same scene, start, observation and dynamics
        a = expert(o3)
        o2, r2, *_, i2 = v2.step(a)
        o3, r3, term, trunc, i3 = v3.step(a)
        done = term or trunc
        assert {k: i2[k] for k in ("is_success", "is_grasped", "is_placed", "stage")} == {
            k: i3[k] for k in ("is_success", "is_grasped", "is_placed", "stage")
        }
        # the reward recomputed from its definition, from the observation and v2's own evaluation
        d, fingers = i3["cube_to_goal_m"], o3[L["finger_pos"]]
        q = o3[L["cube_quat"]].astype(float)
        R = RotationMatrix(Quaternion(q / np.linalg.norm(q))).matrix()  # Drake's, not the env's quat_matrix
        corners = np.array(list(itertools.product((-0.02, 0.02), repeat=3))) @ R.T + o3[L["cube_pos"]]
        on_goal = d < 0.02 and corners[:, 2].min() < 0.005  # the cube's lowest of its 8 corners
        if i3["is_on_goal"]:
            seen.add("on goal")
            want = 0.75 + 0.25 * float(np.clip((fingers.min() - 0.02) / 0.02, 0, 1))
            assert 0.25 * open_fraction(fingers) == pytest.approx(want - 0.75, abs=1e-6)
            assert r3 - 110.0 * i3["is_success"] == pytest.approx(want, abs=1e-6)
        elif i3["is_grasped"]:
            seen.add("held")
            assert r3 == pytest.approx(0.2 + 0.25 * (1 - math.tanh(5 * d)) + 0.25 * (1 - math.tanh(20 * d)), abs=1e-6)
        else:
            seen.add("reach")
            assert r3 == pytest.approx(r2, abs=1e-6)  # reaching pays as v1 and v2
        assert i3["is_on_goal"] == on_goal
        assert r3 - 110.0 * i3["is_success"] <= 1.0
    assert seen == {"reach", "held", "on goal"} and i3["is_success"] and r3 > 110.0
    v2.close()
    v3.close()


def _set_down_off_goal(env):
    """The expert grasps and lifts the cube; then the arm carries it 4 cm away from the goal and presses it down
    onto the table, fingers still closed, and holds there. Returns the infos and rewards of those last steps."""
    from drake_env.scripted import Expert

    L = env.unwrapped.observation_layout
    obs, _ = env.reset(seed=3)
    expert = Expert(env)
    for _ in range(40):
        obs, *_, info = env.step(expert(obs))
        if info["is_grasped"] and obs[L["cube_pos"]][2] > 0.05:
            break
    assert info["is_grasped"]
    away = -np.sign(obs[L["cube_to_goal"]][:2])
    out = []
    for move in [(*away, 0.0)] * 2 + [(0.0, 0.0, -1.0)] * 5:
        obs, r, *_, info = env.step(np.r_[move, 1.0].astype(np.float32))
        out.append((info, r, obs[L["cube_pos"]][2]))
    return out


def test_pick_and_place_v4_keeps_a_cube_set_down_in_hand():
    """v3 paid -0.1 for pressing a held cube onto the table off the goal (the pads' forces turn past the holding
    rule's angle); v4 counts it as still in hand and pays v3's held reward, and it is the same env otherwise."""
    v3, v4 = gym.make("drake_env/PickAndPlace-v3"), gym.make("drake_env/PickAndPlace-v4")
    steps3, steps4 = _set_down_off_goal(v3), _set_down_off_goal(v4)
    pressed = [k for k, (info, _, z) in enumerate(steps3) if not info["is_grasped"] and z < 0.021]
    assert pressed, "the press onto the table should break holding"
    for k, ((i3, r3, z3), (i4, r4, z4)) in enumerate(zip(steps3, steps4, strict=True)):
        assert z3 == z4 and i3["is_grasped"] == i4["is_grasped"] and i4["is_in_hand"]  # same dynamics
        assert not i3["is_on_goal"] and i3["cube_to_goal_m"] > 0.05
        d = i4["cube_to_goal_m"]
        held = 0.2 + 0.25 * (1 - math.tanh(5 * d)) + 0.25 * (1 - math.tanh(20 * d))
        assert r4 == pytest.approx(held, abs=1e-6)
        assert r3 == (pytest.approx(held, abs=1e-6) if k not in pressed else pytest.approx(-0.1 - i3["tcp_to_cube_m"]))
    v3.close()
    v4.close()


def test_pick_and_place_v4_never_pays_the_press_from_above():
    """The press of issue 18 (gripper closed in the air, pushed onto the top face): never in hand, as never held."""
    env = gym.make("drake_env/PickAndPlace-v4")
    L = env.unwrapped.observation_layout
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        for t in range(50):
            tcp, cube = obs[L["tcp_pos"]], obs[L["cube_pos"]]
            goal = np.r_[cube[:2], cube[2] + (0.01 if t >= 20 else 0.06)]
            obs, r, *_, info = env.step(np.r_[np.clip((goal - tcp) / 0.03, -1, 1), 1.0].astype(np.float32))
            assert not info["is_in_hand"] and r < 0
        assert np.all(np.linalg.norm(env.unwrapped.pad_forces.f_P["cube"], axis=1) > 20.0)  # it does press
    env.close()


def test_pick_and_place_v4_expert_episode_is_v3s():
    """Along the expert's episode (it never presses the cube into the table) v4 gives v3's rewards step for step."""
    from drake_env.scripted import Expert

    v3, v4 = gym.make("drake_env/PickAndPlace-v3"), gym.make("drake_env/PickAndPlace-v4")
    o3, o4 = v3.reset(seed=5)[0], v4.reset(seed=5)[0]
    expert, done = Expert(v4), False
    while not done:
        np.testing.assert_array_equal(o3, o4)
        a = expert(o4)
        o3, r3, *_, i3 = v3.step(a)
        o4, r4, term, trunc, i4 = v4.step(a)
        done = term or trunc
        assert r3 == r4
    assert i4["is_success"]
    v3.close()
    v4.close()


def test_open_fraction_of_the_less_open_pad():
    from drake_env.tasks_v3.pick_and_place import open_fraction

    assert open_fraction(np.array([0.02, 0.02])) == 0.0  # closed on the 4 cm cube
    assert open_fraction(np.array([0.03, 0.045])) == pytest.approx(0.5)  # the less open pad counts
    assert open_fraction(np.array([0.045, 0.045])) == 1.0  # clipped at the release opening
    assert open_fraction(np.array([0.0, 0.01])) == 0.0


def test_unknown_task_option_is_one_line():
    with pytest.raises(ValueError, match=r"unknown option 'colour'; valid: action_mode, render_mode") as exc:
        gym.make("drake_env/PickAndLift-v1", colour="blue")
    assert "\n" not in str(exc.value)
    env = gym.make("drake_env/Stack-v1")
    with pytest.raises(ValueError, match=r"reset: unknown option 'goal'; valid: none") as exc:
        env.reset(seed=0, options={"goal": [0.3, 0.1, 0.0]})
    assert "\n" not in str(exc.value)
    env.close()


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


class _LiftTallV1(drake_env.task_env.TaskEnv):
    """A task written here in one class, to show that a new task needs nothing else: lift a 3 × 3 × 6 cm block.

    ## Rewards
    ``-0.1 - d(tcp, block)`` until held, then ``1 - tanh(5 d(block, target))``; +110 on success.

    ## Starting State
    Block upright on the table, xy as Pick-and-Lift's cube, yaw ±30°; target 12–18 cm above the table.

    ## Episode End
    Success (held within 5 cm of the target) terminates; the time limit truncates.

    ## Version History
    * v1: a test fixture.
    """

    objects = (ObjectSpec("block", size=(0.03, 0.03, 0.06), mass=0.15, colour=(0.2, 0.7, 0.7, 1.0)),)
    goals = (GoalSpec("target"),)
    binding = drake_env.task_env.Binding("block", "target_pos")

    def initialize_episode(self, rng, options):
        xy = rng.uniform([0.20, -0.02], [0.32, 0.22])
        target = np.r_[xy + rng.uniform(-0.05, 0.05, 2), rng.uniform(0.12, 0.18)]
        self.start(self.start_q(rng), {"block": (np.r_[xy, 0.03], rng.uniform(-0.5, 0.5))}, {"target": target})

    def evaluate(self, obs):
        L = self.observation_layout
        held = self.is_grasped("block")
        d = drake_env.task_env.dist(obs, L["block_pos"], L["target_pos"])
        return {"is_success": held and d < 0.05, "is_grasped": held, "stage": int(held), "d_m": d}

    def compute_dense_reward(self, obs, ev):
        tcp = drake_env.task_env.dist(obs, self.observation_layout["tcp_pos"], self.observation_layout["block_pos"])
        r = 1.0 - np.tanh(5.0 * ev["d_m"]) if ev["is_grasped"] else -0.1 - tcp
        return float(r) + (110.0 if ev["is_success"] else 0.0), {}


def test_a_new_task_is_one_class():
    """One class (above) and one registration line: scene, layout, heuristics and the expert follow."""
    from drake_env.scripted import Expert, run_episodes
    from heuristics import HeuristicObservation

    gym.register("drake_env_test/LiftTall-v1", entry_point=_LiftTallV1, max_episode_steps=100)
    env = gym.make("drake_env_test/LiftTall-v1")
    layout = env.unwrapped.observation_layout
    assert {"block_pos", "block_quat", "block_com", "target_pos"} <= set(layout)
    results = run_episodes(env, Expert(env), 5, seed=0)
    assert sum(r["success"] for r in results) >= 4, results
    wrapped = HeuristicObservation(env, "all")
    obs, _ = wrapped.reset(seed=0)
    assert wrapped.observation_space.contains(obs)
    wrapped.close()


@pytest.mark.parametrize("env_id", ["drake_env/PickAndLift-v0", "drake_env/Stack-v1"])
def test_close_lets_the_diagram_go(env_id):
    """After close, nothing the env holds keeps its Drake diagram alive (a Meshcat must die on its own thread)."""
    import gc
    import weakref

    env = gym.make(env_id)
    env.reset(seed=0)
    env.step(np.zeros(4, np.float32))
    diagram = weakref.ref(env.unwrapped.scene.diagram)
    env.close()
    gc.collect()
    assert diagram() is None


def test_rgb_array_render_shows_a_v1_scene():
    frames = {}
    for env_id in ("drake_env/PickAndLift-v1", "drake_env/Stack-v1"):
        env = gym.make(env_id, render_mode="rgb_array")
        env.reset(seed=0)
        frames[env_id] = env.render()
        env.close()
    frame = frames["drake_env/Stack-v1"]
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8 and frame.std() > 10
    changed = np.abs(frame.astype(int) - frames["drake_env/PickAndLift-v1"]).max(axis=2) > 30
    assert changed.sum() > 100  # the scenes differ where Stack's second cube is drawn


def test_ebeac_expert_cli_defaults_to_ebeac_trains_env(capsys):
    """``ebeac-expert`` with no ``--env`` runs the task ``ebeac-train`` trains on by default, prints one line, and
    refuses a bad ``--episodes`` in one line with exit status 2."""
    from drake_env.scripted import main
    from ebeac.config import TrainConfig

    assert main(["--episodes", "2", "--seed", "5"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    head = f"{TrainConfig().env_id}: expert success rate 100% over 2 episodes, mean return "
    assert len(out) == 1 and out[0].startswith(head), out
    assert float(out[0][len(head) :]) > 100.0  # success adds +110 (Range 3)
    assert main(["--episodes", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["ebeac-expert: error: --episodes must be at least 1"]
    assert main(["--seed", "-1"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == ["ebeac-expert: error: --seed must be >= 0, got -1"]
    assert main(["--env", "drake_env/PickAndLift-v0", "--grasp-at", "com"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["ebeac-expert: error: --grasp-at applies to the v1 tasks only, not drake_env/PickAndLift-v0"]
