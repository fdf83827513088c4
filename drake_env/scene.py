"""Builds the Drake diagram: MultibodyPlant + SceneGraph with the UR3 + gripper, table, cube, target.

Physics (:class:`PhysicsConfig`) was chosen by measurement (``benchmarks/physics_choice.py``): a
scripted grasp must hold the cube while lifting it, at the largest time step that does. See the
docstring of :class:`PhysicsConfig` for the figures.
"""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, Role
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import PdControllerGains
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

from models import robot as robot_model
from models import scene as scene_model

log = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class PhysicsConfig:
    """Simulation settings.

    Choice (measured with ``python benchmarks/physics_choice.py --episodes 10`` and, for the expert test's
    criterion, ``run_episodes(env, Expert(env), 20, seed=100)``): a discrete plant at ``time_step`` 10 ms
    with SAP's ``lagged`` contact approximation and hydroelastic contact (compliant cube, rigid pads and
    table). SAP treats the PD actuators implicitly, which keeps 10 ms stable. Control runs at 20 Hz
    (``control_dt`` = 50 ms, 5 physics steps per env step). The arm has gravity compensation (its model
    instance is excluded from gravity), as a position-controlled industrial arm behaves.

    Figures: the cube never drifts at rest (0.0 mm after 2 s) at any setting below. Columns: expert
    success on seeds 100..119; fraction of grasped steps with the cube lifted (``physics_choice.py``, seeds
    1000..1009); env steps/s without the heuristic wrapper, random actions / expert, all rows measured in
    one run on a 2-core machine shared with other jobs (noisy: compare within the column only):

    ======  ========  ===========  ======  ==================
    dt      approx.   seed 100     lifted  steps/s rand/exp
    ======  ========  ===========  ======  ==================
    10 ms   lagged    20/20        0.90    587 / 414 (chosen)
    10 ms   similar   20/20        0.88    591 / 426
    12.5    lagged    18/20        0.90    659 / 500
    16.7    lagged    19/20        0.85    704 / 516
    16.7    similar   20/20        0.78    (29/30 on seeds 1000..1029)
    25 ms   lagged    16/20        0.68    913 / 705 (1 sim failure)
    25 ms   similar   20/20        0.74    (27/30 on seeds 1000..1029)
    50 ms   lagged     5/20        --      1204 / 1080
    ======  ========  ===========  ======  ==================

    Larger steps lose grasps (the expert reaches stage 2 and drops the cube), and success is not monotonic
    in dt (12.5 ms is worse than 16.7 ms), so nothing above 10 ms is robust enough to trade for speed.
    Not kept: point contact (``contact_model="point"``, no point stiffness in the models) lets the cube
    sink 5 cm through the table; ``sap_near_rigid_threshold=0`` and ``use_sampled_output_ports=False``
    change nothing measurable (success or speed); locking the target's floating joint is no faster.
    """

    time_step: float = 0.01
    """Discrete plant step, s."""
    contact_model: str = "hydroelastic_with_fallback"
    """MultibodyPlant contact model."""
    discrete_contact_approximation: str = "lagged"
    """SAP approximation: 'lagged' or 'similar' (both SAP)."""
    use_sampled_output_ports: bool = True
    """MultibodyPlant output ports sampled at the end of each physics step (True) or computed on demand."""
    sap_near_rigid_threshold: float = 1.0
    """SAP's near-rigid regime threshold (beta); 0 disables the softening of very stiff contact."""
    control_dt: float = 0.05
    """Seconds per env step (the control period)."""
    arm_kp: tuple = (4000.0, 4000.0, 3000.0, 800.0, 800.0, 800.0)
    """Arm joint PD stiffness, N·m/rad."""
    arm_kd: tuple = (120.0, 120.0, 80.0, 15.0, 15.0, 10.0)
    """Arm joint PD damping, N·m·s/rad."""
    finger_kp: float = 1500.0
    """Finger PD stiffness, N/m (force limited by FINGER_EFFORT_N)."""
    finger_kd: float = 8.0
    """Finger PD damping, N·s/m."""


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> RigidTransform:
    """Pose X_WC of a camera at ``eye`` looking at ``target`` (camera +z forward, +y down)."""
    eye, target, up = (np.asarray(v, float) for v in (eye, target, up))
    forward = target - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    return RigidTransform(RotationMatrix(np.column_stack([right, down, forward])), eye)


CAMERA_EYE = (0.72, -0.38, 0.42)
CAMERA_TARGET = (0.24, 0.1, 0.06)


class Scene:
    """The diagram, plant, simulator and the handles the env needs."""

    def __init__(
        self,
        physics: PhysicsConfig,
        rgb: bool = False,
        meshcat=None,
        image_size=(640, 480),
        models=None,
        table_sdf: str | None = None,
    ):
        """``models``: ``[(name, sdf, gravity), ...]`` added after the robot and the table, each one model with one
        link named ``name`` (:attr:`bodies`); ``None`` is v0's scene: the cube, then the target marker. ``table_sdf``:
        the table's model (``None``: v0's, :func:`models.scene.table_sdf`)."""
        builder = DiagramBuilder()
        config = MultibodyPlantConfig(
            time_step=physics.time_step,
            contact_model=physics.contact_model,
            discrete_contact_approximation=physics.discrete_contact_approximation,
            use_sampled_output_ports=physics.use_sampled_output_ports,
            sap_near_rigid_threshold=physics.sap_near_rigid_threshold,
        )
        plant, scene_graph = AddMultibodyPlant(config, builder)
        if rgb:
            from pydrake.geometry import MakeRenderEngineVtk, RenderEngineVtkParams

            scene_graph.AddRenderer("vtk", MakeRenderEngineVtk(RenderEngineVtkParams(backend="EGL")))
        parser = Parser(plant)
        self.robot = parser.AddModels(str(robot_model.robot_urdf_path()))[0]
        self.table = parser.AddModelsFromString(table_sdf or scene_model.table_sdf(), "sdf")[0]
        if models is None:
            models = [("cube", scene_model.cube_sdf(), True), ("target", scene_model.target_sdf(), False)]
        instances = {}
        for name, sdf, _ in models:
            instances[name] = parser.AddModelsFromString(sdf, "sdf")[0]
        plant.set_gravity_enabled(self.robot, False)
        for name, _, gravity in models:
            if not gravity:
                plant.set_gravity_enabled(instances[name], False)
        for i, name in enumerate(robot_model.ARM_JOINTS + robot_model.FINGER_JOINTS):
            actuator = plant.GetJointActuatorByName(f"{name}_motor", self.robot)
            if i < 6:
                gains = PdControllerGains(p=physics.arm_kp[i], d=physics.arm_kd[i])
            else:
                gains = PdControllerGains(p=physics.finger_kp, d=physics.finger_kd)
            actuator.set_controller_gains(gains)
        # A parallel gripper: the two fingers are coupled (one mechanism, symmetric about the mid-plane).
        plant.AddCouplerConstraint(
            plant.GetJointByName(robot_model.FINGER_JOINTS[0], self.robot),
            plant.GetJointByName(robot_model.FINGER_JOINTS[1], self.robot),
            gear_ratio=1.0,
        )
        plant.Finalize()
        self.plant, self.scene_graph = plant, scene_graph
        self.bodies = {name: plant.GetBodyByName(name, instance) for name, instance in instances.items()}
        """Name -> the Drake body of each model in ``models``."""
        self.instances = instances
        self.cube_body = self.bodies.get("cube")
        self.cube_instance = instances.get("cube")
        self.target_body = self.bodies.get("target")
        self.tcp_frame = plant.GetFrameByName(robot_model.TCP_FRAME, self.robot)
        self.finger_bodies = [plant.GetBodyByName(n, self.robot) for n in robot_model.FINGER_LINKS]
        self.finger_geometries = [set(plant.GetCollisionGeometriesForBody(b)) for b in self.finger_bodies]
        self.cube_geometries = set(plant.GetCollisionGeometriesForBody(self.cube_body)) if self.cube_body else set()
        gripper_bodies = [plant.GetBodyByName(n, self.robot) for n in (robot_model.GRIPPER_FRAME,)]
        gripper_set = GeometrySet(
            [g for b in gripper_bodies + self.finger_bodies for g in plant.GetCollisionGeometriesForBody(b)]
        )
        # The palm and fingers can never usefully touch each other (the fingers close onto the cube).
        scene_graph.collision_filter_manager().Apply(CollisionFilterDeclaration().ExcludeWithin(gripper_set))
        self.arm_joint_indices = [plant.GetJointByName(n, self.robot) for n in robot_model.ARM_JOINTS]
        self.camera = None
        if rgb:
            self.camera = self._add_camera(builder, scene_graph, image_size)
        self.meshcat = meshcat
        if meshcat is not None:
            from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams

            params = MeshcatVisualizerParams(role=Role.kIllustration, publish_period=physics.control_dt)
            self.visualizer = MeshcatVisualizer.AddToBuilder(builder, scene_graph, meshcat, params)
            meshcat.SetCameraPose(np.array(CAMERA_EYE), np.array(CAMERA_TARGET))
        self.diagram = builder.Build()
        self.simulator = Simulator(self.diagram)
        self.context = self.simulator.get_mutable_context()
        self.plant_context = plant.GetMyMutableContextFromRoot(self.context)
        self.desired_state_port = plant.get_desired_state_input_port(self.robot)
        self.ik_context = plant.CreateDefaultContext()
        lower = plant.GetPositionLowerLimits()
        upper = plant.GetPositionUpperLimits()
        self.robot_q_lower = plant.GetPositionsFromArray(self.robot, lower)
        self.robot_q_upper = plant.GetPositionsFromArray(self.robot, upper)

    def _add_camera(self, builder, scene_graph, image_size):
        from pydrake.geometry import ClippingRange, ColorRenderCamera, DepthRange, DepthRenderCamera, RenderCameraCore
        from pydrake.systems.sensors import CameraInfo, RgbdSensor

        width, height = image_size
        core = RenderCameraCore(
            "vtk", CameraInfo(width, height, np.pi / 4), ClippingRange(0.01, 10.0), RigidTransform()
        )
        sensor = builder.AddSystem(
            RgbdSensor(
                scene_graph.world_frame_id(),
                look_at(CAMERA_EYE, CAMERA_TARGET),
                ColorRenderCamera(core, False),
                DepthRenderCamera(core, DepthRange(0.01, 10.0)),
            )
        )
        builder.Connect(scene_graph.get_query_output_port(), sensor.query_object_input_port())
        return sensor
