"""ArmCubeEnv: the Gymnasium env shared by Pick-and-Lift and Reach (the task supplies reward and reset)."""

from __future__ import annotations

import gc
import logging
import math

import gymnasium as gym
import numpy as np
from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix
from pydrake.multibody.tree import JacobianWrtVariable

from models import robot as robot_model
from models.observation import OBS_DIM, OBSERVATION_LAYOUT

from .scene import PhysicsConfig, Scene

log = logging.getLogger(__name__)

R_WTCP_DOWN = robot_model.R_WTCP_DOWN
MAX_TCP_STEP_M = 0.03
"""ee_delta: the largest TCP displacement per step and axis (an action component of ±1), m."""
MAX_FINGER_STEP_M = 0.008
"""The finger target moves at most this far per control step (a rate limit, so closing does not slam the cube)."""
MAX_JOINT_STEP_RAD = 0.05
"""joint_delta: the largest joint increment per step (an action component of ±1), rad."""
WORKSPACE_LOW = np.array([0.05, -0.25, 0.012])
WORKSPACE_HIGH = np.array([0.50, 0.40, 0.40])
"""The commanded TCP position is clipped to this box (m); its z floor keeps the fingertips 2 mm above the table."""
GRASP_FORCE_N = 1.0
"""Grasp: each finger pad presses on the cube with at least this contact force."""
CUBE_REGION = (np.array([-0.6, -0.8, -0.05]), np.array([1.0, 0.8, 1.0]))
"""A cube outside this box (m) is a simulation failure (it left the workspace)."""

_TCP = OBSERVATION_LAYOUT["tcp_pos"]
_JOINTS = OBSERVATION_LAYOUT["joint_pos"]
_OBS_LOW = np.full(OBS_DIM, -2.0, np.float32)
_OBS_HIGH = np.full(OBS_DIM, 2.0, np.float32)
for _name, _lim in (
    ("joint_pos", 6.5),
    ("joint_vel", 20.0),
    ("finger_vel", 2.0),
    ("cube_vel", 10.0),
    ("cube_angvel", 60.0),
):
    _OBS_LOW[OBSERVATION_LAYOUT[_name]], _OBS_HIGH[OBSERVATION_LAYOUT[_name]] = -_lim, _lim
_OBS_LOW[OBSERVATION_LAYOUT["finger_pos"]] = -0.01
_OBS_HIGH[OBSERVATION_LAYOUT["finger_pos"]] = 0.06
for _name in ("tcp_quat", "cube_quat"):
    _OBS_LOW[OBSERVATION_LAYOUT[_name]], _OBS_HIGH[OBSERVATION_LAYOUT[_name]] = -1.0, 1.0


class ArmCubeEnv(gym.Env):
    """UR3 + two-finger gripper + 4 cm cube on a table, simulated by Drake.

    ## Action Space
    ``action_mode="ee_delta"`` (default): ``Box(-1, 1, (4,))``. Components 0–2 move the commanded TCP
    position by up to :data:`MAX_TCP_STEP_M` (3 cm) per step along world x, y, z; the commanded position is
    clipped to the workspace box. Orientation is held top-down (:data:`R_WTCP_DOWN`) by damped
    least-squares differential IK to joint targets. Component 3 is the gripper: −1 fully open (pads 4.5 cm
    from the mid-plane), +1 closed (finger target 0, squeezing with up to 20 N).
    ``action_mode="joint_delta"``: ``Box(-1, 1, (7,))``: six joint-target increments of up to
    :data:`MAX_JOINT_STEP_RAD` (0.05 rad) per step, then the gripper as above.

    ## Observation Space
    A flat float32 ``Box`` of 39 values with finite bounds, named by ``observation_layout`` (name → slice;
    see :mod:`models.observation` for units): joint_pos, joint_vel, finger_pos, finger_vel, tcp_pos, tcp_quat,
    cube_pos, cube_quat, cube_vel, cube_angvel, target_pos. Values are clipped to the bounds.

    ## Rewards, Starting State, Episode End
    Given by the task subclass. Success terminates; the registered time limit truncates. A simulation
    failure (solver exception, non-finite state, cube out of the workspace) ends the episode with
    ``truncated=True`` and ``info["sim_failure"] = True``; ``step`` never raises for it. A non-finite
    action raises ``ValueError``.

    ## Version History
    * v0: initial release.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 20}

    def __init__(
        self,
        action_mode: str = "ee_delta",
        render_mode: str | None = None,
        physics: PhysicsConfig | None = None,
        record: bool = False,
    ):
        if action_mode not in ("ee_delta", "joint_delta"):
            raise ValueError(f"action_mode must be 'ee_delta' or 'joint_delta', got {action_mode!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        self.action_mode = action_mode
        self.render_mode = render_mode
        self.physics = physics or PhysicsConfig()
        meshcat = _start_meshcat(announce=render_mode == "human") if render_mode == "human" or record else None
        self.scene = self._make_scene(meshcat)
        self.observation_layout = dict(OBSERVATION_LAYOUT)
        self.observation_space = gym.spaces.Box(_OBS_LOW, _OBS_HIGH, dtype=np.float32)
        n = 4 if action_mode == "ee_delta" else 7
        self.action_space = gym.spaces.Box(-1.0, 1.0, (n,), dtype=np.float32)
        self._q_cmd = np.zeros(6)
        self._p_cmd = np.zeros(3)
        self._desired = np.zeros(16)
        self._obs = np.zeros(OBS_DIM, np.float32)
        self._init_hot_path()
        self._home_q = self._solve_home()
        self._recording = False
        self._stepped = False

    def _make_scene(self, meshcat) -> Scene:
        """The Drake scene (v0: the robot, table, cube and target; a v1 task builds its own from its objects)."""
        return Scene(self.physics, rgb=self.render_mode == "rgb_array", meshcat=meshcat)

    # ----------------------------------------------------------------- kinematics helpers
    def _solve_home(self) -> np.ndarray:
        q = np.array(robot_model.HOME_Q, float)
        for _ in range(50):
            q = self._ik_step(q, np.array([0.25, 0.11, 0.22]), max_step=0.3)
        return q

    def _init_hot_path(self) -> None:
        """Preallocate what ``step`` reuses (IK scratch, state slices, Drake handles): no per-step set-up."""
        s = self.scene
        plant = s.plant
        self._q8 = np.zeros(8)  # IK scratch: the six arm joints, fingers at 0
        self._ik_err = np.zeros(6)  # [rotation error (axis * angle), position error]
        self._ik_damping = 1e-4 * np.eye(6)
        self._dq = np.zeros(6)
        self._q_arm_lower = s.robot_q_lower[:6].copy()
        self._q_arm_upper = s.robot_q_upper[:6].copy()
        self._R_des = RotationMatrix(R_WTCP_DOWN)
        self._p_TcpOrigin = np.zeros(3)
        self._world_frame = plant.world_frame()
        self._tcp_step = np.zeros(3)
        self._action = np.zeros(self.action_space.shape)
        self._action_shape = self.action_space.shape
        # The robot's q and v as slices of the plant's [q; v] (its joints come first and are contiguous).
        nq = plant.num_positions()
        iq = plant.GetPositionsFromArray(s.robot, np.arange(nq, dtype=float)).astype(int)
        iv = plant.GetVelocitiesFromArray(s.robot, np.arange(plant.num_velocities(), dtype=float)).astype(int)
        assert np.array_equal(iq, np.arange(iq[0], iq[0] + 8)) and np.array_equal(iv, np.arange(iv[0], iv[0] + 8))
        self._x_robot_q = slice(int(iq[0]), int(iq[0]) + 8)
        self._x_robot_v = slice(nq + int(iv[0]), nq + int(iv[0]) + 8)
        self._contact_port = plant.get_contact_results_output_port()
        self._cube_index = s.cube_body.index() if s.cube_body is not None else None
        self._watched_bodies = [s.cube_body] if s.cube_body is not None else []
        """Bodies whose leaving :data:`CUBE_REGION` is a simulation failure."""
        self._finger_indices = [b.index() for b in s.finger_bodies]
        self._ik = (plant, s.ik_context, s.robot, s.tcp_frame, self._world_frame)
        """(plant, context, robot instance, tcp frame, world frame) the IK runs on (v0: the scene's plant)."""

    def _ik_step(self, q: np.ndarray, p_des: np.ndarray, max_step: float = 0.25) -> np.ndarray:
        """One damped least-squares step of the 6-joint arm toward (p_des, R_WTCP_DOWN); returns a new (6,)."""
        plant, ctx, robot, tcp_frame, world = self._ik
        q8, err, dq = self._q8, self._ik_err, self._dq
        q8[:6] = q
        plant.SetPositions(ctx, robot, q8)
        X = tcp_frame.CalcPoseInWorld(ctx)
        aa = (self._R_des @ X.rotation().inverse()).ToAngleAxis()
        np.multiply(aa.axis(), aa.angle(), out=err[:3])
        np.subtract(p_des, X.translation(), out=err[3:])
        J = plant.CalcJacobianSpatialVelocity(ctx, JacobianWrtVariable.kV, tcp_frame, self._p_TcpOrigin, world, world)[
            :, :6
        ]
        np.matmul(J.T, np.linalg.solve(J @ J.T + self._ik_damping, err), out=dq)
        np.minimum(np.maximum(dq, -max_step, out=dq), max_step, out=dq)  # = np.clip, without its overhead
        q_next = q + dq
        return np.minimum(np.maximum(q_next, self._q_arm_lower, out=q_next), self._q_arm_upper, out=q_next)

    def tcp_pose(self, q: np.ndarray) -> RigidTransform:
        """Drake's pose of the ``tcp`` frame for arm joints ``q`` (6,) (fingers at 0)."""
        plant, ctx, robot, tcp_frame, _ = self._ik
        plant.SetPositions(ctx, robot, np.r_[q, 0.0, 0.0])
        return tcp_frame.CalcPoseInWorld(ctx)

    # ----------------------------------------------------------------- state
    def _set_state(self, q_arm, fingers, cube_xyz, cube_yaw, target_xyz):
        s = self.scene
        plant, ctx = s.plant, s.plant_context
        s.context.SetTime(0.0)
        plant.SetPositions(ctx, s.robot, np.r_[q_arm, fingers])
        plant.SetVelocities(ctx, s.robot, np.zeros(8))
        X_WC = RigidTransform(RollPitchYaw(0, 0, cube_yaw), np.asarray(cube_xyz, float))
        plant.SetFreeBodyPose(ctx, s.cube_body, X_WC)
        plant.SetFreeBodySpatialVelocity(ctx, s.cube_body, _zero_spatial_velocity())
        plant.SetFreeBodyPose(ctx, s.target_body, RigidTransform(np.asarray(target_xyz, float)))
        plant.SetFreeBodySpatialVelocity(ctx, s.target_body, _zero_spatial_velocity())
        self._q_cmd = np.array(q_arm, float)
        self._p_cmd = self.tcp_pose(self._q_cmd).translation().copy()
        self._desired[:6] = self._q_cmd
        self._desired[6:8] = fingers
        self._desired[8:] = 0.0
        s.desired_state_port.FixValue(ctx, self._desired)
        s.simulator.Initialize()
        self._stepped = False
        self._observe()  # the controller reads the measured state from the last observation

    def _observe(self) -> np.ndarray:
        s = self.scene
        plant, ctx = s.plant, s.plant_context
        L, o = OBSERVATION_LAYOUT, self._obs
        x = plant.GetPositionsAndVelocities(ctx)
        q, v = x[self._x_robot_q], x[self._x_robot_v]
        o[L["joint_pos"]], o[L["finger_pos"]] = q[:6], q[6:]
        o[L["joint_vel"]], o[L["finger_vel"]] = v[:6], v[6:]
        X_WT = s.tcp_frame.CalcPoseInWorld(ctx)
        o[L["tcp_pos"]] = X_WT.translation()
        o[L["tcp_quat"]] = X_WT.rotation().ToQuaternion().wxyz()
        X_WC = plant.EvalBodyPoseInWorld(ctx, s.cube_body)
        o[L["cube_pos"]] = X_WC.translation()
        o[L["cube_quat"]] = X_WC.rotation().ToQuaternion().wxyz()
        V = plant.EvalBodySpatialVelocityInWorld(ctx, s.cube_body)
        o[L["cube_vel"]], o[L["cube_angvel"]] = V.translational(), V.rotational()
        o[L["target_pos"]] = plant.EvalBodyPoseInWorld(ctx, s.target_body).translation()
        np.minimum(np.maximum(o, _OBS_LOW, out=o), _OBS_HIGH, out=o)  # = np.clip, without its overhead
        return o.copy()

    def finger_cube_forces(self) -> np.ndarray:
        """Magnitude (N) of the contact force between each finger pad and the cube, from Drake's contact results."""
        s = self.scene
        forces = np.zeros(2)
        if not self._stepped:
            # Contact results are sampled from the last physics step (Drake's sampled output ports); none has
            # run since reset, and reset places the fingers open, away from the cube.
            return forces
        results = self._contact_port.Eval(s.plant_context)
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            surface = info.contact_surface()
            id_m, id_n = surface.id_M(), surface.id_N()
            if id_m in s.cube_geometries or id_n in s.cube_geometries:
                for k in range(2):
                    if id_m in s.finger_geometries[k] or id_n in s.finger_geometries[k]:
                        f = info.F_Ac_W().translational()
                        forces[k] += math.sqrt(f @ f)  # = np.linalg.norm(f)
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            bodies = (info.bodyA_index(), info.bodyB_index())
            if self._cube_index in bodies:
                for k in range(2):
                    if self._finger_indices[k] in bodies:
                        f = info.contact_force()
                        forces[k] += math.sqrt(f @ f)
        return forces

    def is_grasped(self) -> bool:
        """Both finger pads press on the cube with at least :data:`GRASP_FORCE_N` each."""
        forces = self.finger_cube_forces()
        return bool(forces[0] >= GRASP_FORCE_N and forces[1] >= GRASP_FORCE_N)

    # ----------------------------------------------------------------- gym API
    def _apply_action(self, action: np.ndarray) -> None:
        gripper = float(action[-1])
        if self.action_mode == "ee_delta":
            # Markov control: the displacement is relative to the measured TCP, and IK starts from the measured
            # joints, so no hidden commanded pose can wind up against a workspace bound or a contact.
            p, step = self._p_cmd, self._tcp_step
            np.multiply(action[:3], MAX_TCP_STEP_M, out=step)
            np.add(self._obs[_TCP], step, out=p)
            np.minimum(np.maximum(p, WORKSPACE_LOW, out=p), WORKSPACE_HIGH, out=p)
            q = self._obs[_JOINTS].astype(np.float64)
            for _ in range(2):
                q = self._ik_step(q, p)
            self._q_cmd = q
        else:
            q = self._obs[_JOINTS].astype(np.float64) + action[:6] * MAX_JOINT_STEP_RAD
            self._q_cmd = np.minimum(np.maximum(q, self._q_arm_lower, out=q), self._q_arm_upper, out=q)
        self._desired[:6] = self._q_cmd
        goal = robot_model.FINGER_OPEN_M * (1.0 - gripper) / 2.0
        current = float(self._desired[6])
        self._desired[6:8] = current + min(max(goal - current, -MAX_FINGER_STEP_M), MAX_FINGER_STEP_M)

    def _check_action(self, action) -> np.ndarray:
        """The action as float64 clipped to [-1, 1], in a buffer reused across steps (valid until the next call)."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != self._action_shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got {a.tolist()}")
        return np.minimum(np.maximum(a, -1.0, out=self._action), 1.0, out=self._action)

    def _advance(self) -> str | None:
        """Run one control period. Returns a failure reason, or None."""
        s = self.scene
        s.desired_state_port.FixValue(s.plant_context, self._desired)
        self._stepped = True
        try:
            s.simulator.AdvanceTo(s.context.get_time() + self.physics.control_dt)
        except RuntimeError as exc:  # Drake solver failures surface as RuntimeError
            return f"solver: {exc}"
        if not np.isfinite(s.plant.GetPositionsAndVelocities(s.plant_context)).all():
            return "non-finite state"
        for body in self._watched_bodies:
            p = s.plant.EvalBodyPoseInWorld(s.plant_context, body).translation()
            if (p < CUBE_REGION[0]).any() or (p > CUBE_REGION[1]).any():
                return f"{body.name()} left the workspace"
        return None

    # ----------------------------------------------------------------- replays
    def start_recording(self) -> None:
        """Start recording a Meshcat animation (needs ``record=True`` or ``render_mode="human"``)."""
        if self.scene.meshcat is None:
            raise RuntimeError("recording needs a Meshcat: make the env with record=True or render_mode='human'")
        self.scene.visualizer.DeleteRecording()
        self.scene.visualizer.StartRecording(set_transforms_while_recording=self.render_mode == "human")
        self._recording = True

    def save_recording(self, path) -> None:
        """Stop recording and write it as one self-contained HTML file (plays in a browser, no server)."""
        import os
        import tempfile
        from pathlib import Path

        if not self._recording:
            raise RuntimeError("save_recording() without start_recording()")
        vis = self.scene.visualizer
        vis.StopRecording()
        vis.PublishRecording()
        html = self.scene.meshcat.StaticHtml()
        self._recording = False
        self._stepped = False
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            f.write(html)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)

    def render(self):
        if self.render_mode == "rgb_array":
            s = self.scene
            image = s.camera.color_image_output_port().Eval(s.camera.GetMyContextFromRoot(s.context))
            return np.array(image.data[:, :, :3], dtype=np.uint8, copy=True)
        if self.render_mode == "human":
            self.scene.diagram.ForcedPublish(self.scene.context)
        return None

    def close(self):
        scene, self.scene = self.scene, None
        self._watched_bodies, self._ik = [], None  # containers of Drake handles (the loop below sees only bare ones)
        # Drop every Drake object this env holds (frames and ports keep the whole diagram alive).
        for name, value in list(vars(self).items()):
            if type(value).__module__.startswith("pydrake"):
                delattr(self, name)
        if scene is not None and scene.meshcat is not None:
            # Drake destroys a Meshcat only on the thread that made it (else std::terminate). The diagram's pybind
            # objects hold reference cycles, so free them now, with a collection on this thread, rather than
            # leave them to a later collection that may run on another thread (Ray's workers run one).
            del scene
            gc.collect()
        super().close()


MESHCAT_HOST = "localhost"
"""Meshcat servers listen on this interface only (Drake's default, ``"*"``, is every interface)."""
_meshcat_announced = False


class _DropListening(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith("Meshcat listening")


def _start_meshcat(announce: bool):
    """A Meshcat server on :data:`MESHCAT_HOST` (next free port from 7000).

    Drake logs "Meshcat listening for connections at URL" for each one. A replay-only Meshcat (``record=True``: it is
    only read back through ``StaticHtml``) logs it for the first one of the process only, so that a process making
    several (a sweep's Ray worker: one per trial; tests) says it once; later ones log the URL at DEBUG here.
    ``announce`` (``render_mode="human"``, where the URL is what the user opens) always logs it.
    """
    global _meshcat_announced
    from pydrake.geometry import Meshcat, MeshcatParams

    params = MeshcatParams(host=MESHCAT_HOST)
    if announce or not _meshcat_announced:
        meshcat = Meshcat(params)
    else:
        drake_log, quiet = logging.getLogger("drake"), _DropListening()
        drake_log.addFilter(quiet)  # Drake logs it synchronously, on this thread, while constructing
        try:
            meshcat = Meshcat(params)
        finally:
            drake_log.removeFilter(quiet)
        log.debug("Meshcat listening for connections at %s", meshcat.web_url())
    _meshcat_announced = True
    return meshcat


def _zero_spatial_velocity():
    from pydrake.multibody.math import SpatialVelocity

    return SpatialVelocity(np.zeros(3), np.zeros(3))
