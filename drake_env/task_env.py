"""TaskEnv: the shared base of the v1 tasks; a task is one file of small overrides on it (ManiSkill's shape).

A task file subclasses :class:`TaskEnv` and declares

* ``objects`` (:class:`~drake_env.objects.ObjectSpec`: shape, size, mass, CoM offset, friction, colour) and
  ``goals`` (:class:`~drake_env.objects.GoalSpec`): the scene and the observation layout
  (:mod:`drake_env.layout`) are built from them;
* ``options``: the task's constructor options and their defaults (``gym.make(id, name=value)``; an unknown one is
  a one-line ``ValueError`` naming the valid ones);
* ``binding``: the active object and its goal (:class:`Binding`), read by the heuristics and the scripted expert;

and implements ``initialize_episode(rng, options)`` (calls :meth:`TaskEnv.start`), ``evaluate(obs)`` (a dict with
at least ``is_success``, ``is_grasped`` and ``stage``) and ``compute_dense_reward(obs, evaluation)`` (the reward and
a dict of its named parts). Registration is one line in ``drake_env/__init__.py``.

The robot, its controller (``ee_delta`` / ``joint_delta``), the physics and the failure handling are v0's
(:class:`~drake_env.base.ArmCubeEnv`); only the scene, the observation, the grasp test
(:mod:`drake_env.grasp`: holding, not touching) and the task's parts differ.
"""

from __future__ import annotations

import dataclasses
import logging
import math

import gymnasium as gym
import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.tree import RotationalInertia, SpatialInertia

from models import robot as robot_model
from models import scene as scene_model

from .base import ArmCubeEnv, _zero_spatial_velocity
from .grasp import PadForces, is_holding, touching
from .layout import bounds, build_layout, layout_dim, quat_matrix
from .objects import GoalSpec, ObjectSpec
from .scene import Scene

log = logging.getLogger(__name__)

JOINT_NOISE_RAD = 0.02
"""Start: the home configuration plus uniform joint noise of this size (as v0)."""
RESTING_STEP_M = 0.002
"""An object is resting when its centre moved less than this over the last control step (a mean speed under 4 cm/s).
Choice: over a step, not the instantaneous velocity, because a compliant cube resting on the rigid table can rock in
a limit cycle of ±0.4 mm at 2–8 cm/s (:attr:`drake_env.objects.ObjectSpec.dissipation`)."""
RELEASE_OPEN_M = 0.04
"""Fingers open and clear: no pad force on the object, and each pad at least this far from the mid-plane (fully open
is 0.045 m; a 4 cm-wide object then has 2 cm of air on each side)."""


TABLE = "halfspace"
"""The v1 table's collision geometry: the half-space under v0's table top (:func:`models.scene.table_halfspace_sdf`)
instead of v0's 5 cm box. Choice, measured (300 plant steps at rest after settling, seed 0, one run, AMD EPYC): a
compliant box on the rigid box's top is cut along the top face's two triangles as well as its own tetrahedra, 24
contact faces for Stack's B where it lies across the diagonal, 16 on the half-space; a Stack-v1 plant step took
429–450 µs on the box and 321–334 µs on the half-space, Pick-and-Lift-v1's 300–313 and 260–287 µs. Same contact
model, same time step; the one difference is that nothing can fall off the table's edge."""


class _DropHalfSpaceNote(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return "half spaces are not currently supported for deformable" not in record.getMessage()


@dataclasses.dataclass(frozen=True)
class Binding:
    """What the heuristics and the scripted expert act on: the active object, and the point its centre must reach.

    The goal point is ``obs[layout[goal]] + goal_offset`` (world frame, m): a goal marker's ``<g>_pos``, or another
    object's ``<o>_pos`` (Stack: the top of B). The tasks here have one active object and one goal point in every
    stage, so the binding is per task.
    """

    object: str
    goal: str
    goal_offset: tuple = (0.0, 0.0, 0.0)
    release: bool = False
    """The task ends by setting the object down at the goal and letting go (the expert opens and backs off)."""
    grasp_at_com: bool = False
    """The object's reference point is its CoM (read from ``<object>_com``), not its geometric centre: the expert
    grasps there and brings that point to the goal (the task measures success on it)."""


class TaskEnv(ArmCubeEnv):
    """Base of the v1 tasks. The subclass's docstring gives its Rewards, Starting State, Episode End and Version
    History; Action Space as :class:`~drake_env.base.ArmCubeEnv`; Observation Space: :mod:`drake_env.layout`."""

    objects: tuple[ObjectSpec, ...] = ()
    goals: tuple[GoalSpec, ...] = ()
    options: dict = {}
    reset_options: tuple[str, ...] = ()
    """Keys a task's ``reset(options=...)`` accepts (an unknown one is a one-line ``ValueError``)."""
    binding: Binding
    relative_obs: bool = False
    """Observe ``tcp_to_<object>`` and ``<object>_to_goal`` for the binding's object (:mod:`drake_env.layout`)."""

    def __init__(self, action_mode="ee_delta", render_mode=None, physics=None, record=False, **options):
        unknown = sorted(set(options) - set(self.options))
        if unknown:
            valid = ", ".join(["action_mode", "render_mode", "physics", "record", *self.options])
            raise ValueError(f"{type(self).__name__}: unknown option {unknown[0]!r}; valid: {valid}")
        self.task_options = {**self.options, **options}
        if not self.objects:
            raise ValueError(f"{type(self).__name__} declares no objects")
        self._specs = {o.name: o for o in self.objects}
        super().__init__(action_mode, render_mode, physics, record)
        names, goal_names = [o.name for o in self.objects], [g.name for g in self.goals]
        relative = self.binding.object if self.relative_obs else None
        L = self.observation_layout = build_layout(names, goal_names, relative)
        self._low, self._high = bounds(L, names)
        self.observation_space = gym.spaces.Box(self._low, self._high, dtype=np.float32)
        self._obs = np.zeros(layout_dim(L), np.float32)
        bodies = self.scene.bodies
        self._watched_bodies = [bodies[n] for n in names]
        self._object_slots = [
            (bodies[n], L[f"{n}_pos"], L[f"{n}_quat"], L[f"{n}_vel"], L[f"{n}_angvel"], L[f"{n}_com"]) for n in names
        ]
        self._goal_slots = [(bodies[g], L[f"{g}_pos"]) for g in goal_names]
        self._object_pos = [(n, L[f"{n}_pos"]) for n in names]
        self._prev_pos: dict = {}
        self._robot_slots = tuple(L[k] for k in ("joint_pos", "finger_pos", "joint_vel", "finger_vel"))
        b = self.binding
        if b.object not in self._specs or b.goal not in L:
            raise ValueError(
                f"{type(self).__name__}: binding ({b.object!r}, {b.goal!r}) must name an object ({', '.join(names)}) "
                f"and a position slice ({', '.join(k for k in L if k.endswith('_pos'))})"
            )
        self.pad_forces = PadForces(self.scene, {n: bodies[n] for n in names})
        self.com = {o.name: np.array(o.com) for o in self.objects}
        """Each object's CoM in its own frame this episode, m (observed as ``<name>_com``)."""

    def _init_hot_path(self) -> None:
        """v0's, then the IK on a plant of the robot alone: the scene's free objects cost forward kinematics and
        Jacobian work in every IK iteration, more with every object a task adds, and never change the answer."""
        super()._init_hot_path()
        from pydrake.multibody.parsing import Parser
        from pydrake.multibody.plant import MultibodyPlant

        plant = MultibodyPlant(0.0)
        robot = Parser(plant).AddModels(str(robot_model.robot_urdf_path()))[0]
        plant.Finalize()
        self._ik_plant = plant  # keeps it alive: the context and frames below refer to it
        tcp = plant.GetFrameByName(robot_model.TCP_FRAME, robot)
        self._ik = (plant, plant.CreateDefaultContext(), robot, tcp, plant.world_frame())

    def _make_scene(self, meshcat) -> Scene:
        models = [(o.name, o.sdf(), True) for o in self.objects] + [(g.name, g.sdf(), False) for g in self.goals]
        drake_log, quiet = logging.getLogger("drake"), _DropHalfSpaceNote()
        drake_log.addFilter(quiet)  # Drake notes that half-spaces have no deformable contact (there is none here)
        try:
            table = scene_model.table_halfspace_sdf() if TABLE == "halfspace" else None
            return Scene(
                self.physics, rgb=self.render_mode == "rgb_array", meshcat=meshcat, models=models, table_sdf=table
            )
        finally:
            drake_log.removeFilter(quiet)

    # ----------------------------------------------------------------- episode start
    def start_q(self, rng) -> np.ndarray:
        """The home configuration plus uniform joint noise of :data:`JOINT_NOISE_RAD`."""
        return self._home_q + rng.uniform(-JOINT_NOISE_RAD, JOINT_NOISE_RAD, 6)

    def set_com(self, name: str, com) -> None:
        """Move object ``name``'s centre of mass to ``com`` (its frame, m) from the next :meth:`start` on."""
        spec, com = self._specs[name], np.asarray(com, float)
        if com.shape != (3,) or np.any(np.abs(com) > spec.half):
            raise ValueError(f"object {name!r}: com {com.tolist()} must be 3 values inside the box (|com| <= size/2)")
        self.com[name] = com

    def start(self, q_arm, objects: dict, goals: dict, fingers: float = robot_model.FINGER_OPEN_M) -> None:
        """Place the arm (joints ``q_arm``, fingers at ``fingers``), each object (name -> ``(xyz, yaw)`` or a
        ``RigidTransform``, at rest) and each goal (name -> xyz); initialise the simulator and observe."""
        s = self.scene
        plant, ctx = s.plant, s.plant_context
        s.context.SetTime(0.0)
        plant.SetPositions(ctx, s.robot, np.r_[q_arm, fingers, fingers])
        plant.SetVelocities(ctx, s.robot, np.zeros(8))
        for name, pose in objects.items():
            body, spec = s.bodies[name], self._specs[name]
            if not isinstance(pose, RigidTransform):
                xyz, yaw = pose
                pose = RigidTransform(RollPitchYaw(0, 0, yaw), np.asarray(xyz, float))
            plant.SetFreeBodyPose(ctx, body, pose)
            plant.SetFreeBodySpatialVelocity(ctx, body, _zero_spatial_velocity())
            M = SpatialInertia.MakeFromCentralInertia(
                spec.mass, self.com[name], RotationalInertia(*spec.central_inertia())
            )
            body.SetSpatialInertiaInBodyFrame(ctx, M)
        for name, xyz in goals.items():
            plant.SetFreeBodyPose(ctx, s.bodies[name], RigidTransform(np.asarray(xyz, float)))
            plant.SetFreeBodySpatialVelocity(ctx, s.bodies[name], _zero_spatial_velocity())
        self._q_cmd = np.array(q_arm, float)
        self._p_cmd = self.tcp_pose(self._q_cmd).translation().copy()
        self._desired[:6] = self._q_cmd
        self._desired[6:8] = fingers
        self._desired[8:] = 0.0
        s.desired_state_port.FixValue(ctx, self._desired)
        s.simulator.Initialize()
        self._stepped = False
        self.pad_forces.clear()
        self._prev_pos = {}
        self._observe()

    # ----------------------------------------------------------------- observation and grasp
    def _observe(self) -> np.ndarray:
        s = self.scene
        plant, ctx, o = s.plant, s.plant_context, self._obs
        x = plant.GetPositionsAndVelocities(ctx)
        q, v = x[self._x_robot_q], x[self._x_robot_v]
        jp, fp, jv, fv = self._robot_slots
        o[jp], o[fp], o[jv], o[fv] = q[:6], q[6:], v[:6], v[6:]
        L = self.observation_layout
        X_WT = s.tcp_frame.CalcPoseInWorld(ctx)
        o[L["tcp_pos"]] = X_WT.translation()
        o[L["tcp_quat"]] = X_WT.rotation().ToQuaternion().wxyz()
        for body, pos, quat, vel, angvel, com in self._object_slots:
            X = plant.EvalBodyPoseInWorld(ctx, body)
            o[pos], o[quat] = X.translation(), X.rotation().ToQuaternion().wxyz()
            V = plant.EvalBodySpatialVelocityInWorld(ctx, body)
            o[vel], o[angvel] = V.translational(), V.rotational()
            o[com] = self.com[body.name()]
        for body, pos in self._goal_slots:
            o[pos] = plant.EvalBodyPoseInWorld(ctx, body).translation()
        if self.relative_obs:
            b = self.binding
            p_obj = o[L[f"{b.object}_pos"]]
            o[L[f"tcp_to_{b.object}"]] = p_obj - o[L["tcp_pos"]]
            o[L[f"{b.object}_to_goal"]] = o[L[b.goal]] + b.goal_offset - p_obj
        np.minimum(np.maximum(o, self._low, out=o), self._high, out=o)
        return o.copy()

    def is_grasped(self, name: str | None = None) -> bool:
        """Holding object ``name`` (default: the binding's): :func:`drake_env.grasp.is_holding` on the pad forces of
        the last physics step."""
        return self._stepped and is_holding(self.pad_forces.f_P[name or self.binding.object])

    def pads_touch(self, name: str) -> bool:
        return self._stepped and touching(self.pad_forces.f_P[name])

    def released(self, obs: np.ndarray, name: str) -> bool:
        """Fingers open and clear of ``name``: no pad force on it, both pads :data:`RELEASE_OPEN_M` or more open."""
        return not self.pads_touch(name) and bool(np.all(obs[self.observation_layout["finger_pos"]] >= RELEASE_OPEN_M))

    def resting(self, obs: np.ndarray, name: str) -> bool:
        """``name`` moved less than :data:`RESTING_STEP_M` over the last control step (False before the first)."""
        prev = self._prev_pos.get(name)
        if prev is None:
            return False
        d = obs[self.observation_layout[f"{name}_pos"]] - prev
        return float(np.sqrt(d @ d)) < RESTING_STEP_M

    def lowest_z(self, obs: np.ndarray, name: str) -> float:
        """Height of the object's lowest corner above the table, m (from its observed pose)."""
        R = quat_matrix(obs[self.observation_layout[f"{name}_quat"]])
        return float(obs[self.observation_layout[f"{name}_pos"]][2] - np.abs(R[2]) @ self._specs[name].half)

    def heuristic_view_spec(self) -> dict:
        """What the heuristics read (``heuristics.view.TaskView.from_layout``): active object, goal, object size."""
        b = self.binding
        return {"object": b.object, "goal": b.goal, "goal_offset": b.goal_offset, "size": self._specs[b.object].size}

    def goal_point(self, obs: np.ndarray) -> np.ndarray:
        """Where the active object's centre must go (the :class:`Binding`), m."""
        b = self.binding
        return obs[self.observation_layout[b.goal]].astype(float) + b.goal_offset

    # ----------------------------------------------------------------- gym API
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - set(self.reset_options))
        if unknown:
            valid = ", ".join(self.reset_options) or "none"
            raise ValueError(f"{type(self).__name__}.reset: unknown option {unknown[0]!r}; valid: {valid}")
        self.initialize_episode(self.np_random, options)
        obs = self._observe()
        return obs, self._info(self.evaluate(obs), {})

    def _info(self, evaluation: dict, parts: dict, failure: str | None = None) -> dict:
        info = {**evaluation, **parts, "sim_failure": failure is not None}
        if failure is not None:
            info["sim_failure_reason"] = failure
        return info

    def step(self, action):
        action = self._check_action(action)
        self._apply_action(action)
        failure = self._advance()
        if failure is not None:
            evaluation = {"is_success": False, "is_grasped": False, "stage": 0}
            return self._obs.copy(), 0.0, False, True, self._info(evaluation, {}, failure)
        self._prev_pos = {name: self._obs[sl].copy() for name, sl in self._object_pos}
        obs = self._observe()
        self.pad_forces.update()
        evaluation = self.evaluate(obs)
        reward, parts = self.compute_dense_reward(obs, evaluation)
        return obs, reward, bool(evaluation["is_success"]), False, self._info(evaluation, parts)

    def close(self):
        # Drake handles kept in containers: dropped before the base class frees the diagram (a Meshcat must die on
        # the thread that made it, so nothing may keep the diagram alive past close).
        self.pad_forces, self._object_slots, self._goal_slots, self._ik_plant = None, [], [], None
        super().close()

    # ----------------------------------------------------------------- what a task file provides
    def initialize_episode(self, rng, options: dict) -> None:
        raise NotImplementedError

    def evaluate(self, obs: np.ndarray) -> dict:
        raise NotImplementedError

    def compute_dense_reward(self, obs: np.ndarray, evaluation: dict) -> tuple[float, dict]:
        raise NotImplementedError


OBJECT_XY_LOW = np.array([0.20, -0.02])
OBJECT_XY_HIGH = np.array([0.32, 0.22])
"""v0's cube start box on the table (m): the tasks draw their first object's xy uniformly in it."""
REACH_XY_LOW = np.array([0.15, -0.06])
REACH_XY_HIGH = np.array([0.37, 0.26])
"""Goals and second objects on the table stay in this box (m): top-down IK reaches all of it."""


def xy_apart(rng, xy, r_low: float, r_high: float, tries: int = 100) -> np.ndarray:
    """A point on the table ``r_low``..``r_high`` m from ``xy`` in a uniform direction, inside the reach box
    (:data:`REACH_XY_LOW`, :data:`REACH_XY_HIGH`); drawn from ``rng`` (redrawn until inside, then clipped)."""
    for _ in range(tries):
        angle, r = rng.uniform(-np.pi, np.pi), rng.uniform(r_low, r_high)
        p = np.asarray(xy) + r * np.array([np.cos(angle), np.sin(angle)])
        if np.all(p >= REACH_XY_LOW) and np.all(p <= REACH_XY_HIGH):
            return p
    return np.clip(p, REACH_XY_LOW, REACH_XY_HIGH)


def tilt(obs: np.ndarray, quat: slice) -> float:
    """Angle between an observed object's z axis and world z, rad."""
    return float(np.arccos(min(abs(quat_matrix(obs[quat])[2, 2]), 1.0)))


def dist(obs: np.ndarray, a: slice, b: slice | np.ndarray) -> float:
    """Euclidean distance between two observed points (``b`` a slice of ``obs`` or a point), m."""
    d = obs[a] - (obs[b] if isinstance(b, slice) else b)
    return float(np.sqrt(d @ d))


def place_reward(placed: bool, grasped: bool, to_goal_m: float, tcp_to_object_m: float, success: bool, bonus: float,
                 held: float = 0.5, carry: float = 0.4, carry_near: float = 0.0, place: float = 1.0):  # fmt: skip
    """The staged reward of the tasks that set an object down (Pick-and-Place, Stack): ``place`` per step once placed
    (1 by default), else ``held + carry (1 - tanh(5 d)) + carry_near (1 - tanh(20 d))`` while held (``d`` the
    object's distance to the goal; ``carry_near`` 0 by default), else ``-0.1 - d(tcp, object)``; plus ``bonus`` on
    success. Returns ``(reward, parts)`` with the parts as ``info``'s ``reward_*``."""
    r_reach = r_grasp = r_place = 0.0
    if placed:
        r_place = place
    elif grasped:
        r_grasp = held + carry * (1.0 - math.tanh(5.0 * to_goal_m))
        if carry_near:
            r_grasp += carry_near * (1.0 - math.tanh(20.0 * to_goal_m))
    else:
        r_reach = -0.1 - tcp_to_object_m
    r_success = bonus if success else 0.0
    parts = {"reward_reach": r_reach, "reward_grasp": r_grasp, "reward_place": r_place, "reward_success": r_success}
    return r_reach + r_grasp + r_place + r_success, parts
