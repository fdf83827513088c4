"""Gymnasium environments simulated by a Drake MultibodyPlant.

``import drake_env`` registers every id in :data:`TASKS`: v0 (``PickAndLift-v0``, ``Reach-v0``: kept as committed,
so ``results/`` stays reproducible) and the v1 tasks built on :mod:`drake_env.task_env` (one file each, under
``drake_env/tasks_v1/``; ``PickAndPlace-v2``, ``-v3`` and ``-v4`` under ``drake_env/tasks_v2/`` to ``tasks_v4/``).
"""

import warnings

from gymnasium.envs.registration import register, registry

from .base import ArmCubeEnv
from .scene import PhysicsConfig
from .tasks import PickAndLiftEnv, ReachEnv

TASKS = (
    ("drake_env/PickAndLift-v0", "drake_env.tasks:PickAndLiftEnv", 100),
    ("drake_env/Reach-v0", "drake_env.tasks:ReachEnv", 50),
    ("drake_env/PickAndLift-v1", "drake_env.tasks_v1.pick_and_lift:PickAndLiftV1", 100),
    ("drake_env/PickAndPlace-v1", "drake_env.tasks_v1.pick_and_place:PickAndPlaceV1", 100),
    ("drake_env/Stack-v1", "drake_env.tasks_v1.stack:StackV1", 100),
    ("drake_env/OffCentreLift-v1", "drake_env.tasks_v1.off_centre_lift:OffCentreLiftV1", 100),
    ("drake_env/PickAndPlace-v2", "drake_env.tasks_v2.pick_and_place:PickAndPlaceV2", 100),
    ("drake_env/PickAndPlace-v3", "drake_env.tasks_v3.pick_and_place:PickAndPlaceV3", 100),
    ("drake_env/PickAndPlace-v4", "drake_env.tasks_v4.pick_and_place:PickAndPlaceV4", 100),
)
"""(id, entry point, step limit) of every registered env: a new task is its file plus one line here."""

# Gymnasium warns on every gym.make of an id with a newer version. Older versions stay in use on purpose (v0 is the id
# of every v0 result, and each result names the id it ran on), so that warning would only be noise here.
warnings.filterwarnings("ignore", message=r".*drake_env/\w+-v\d+ is out of date")

for _id, _entry, _steps in TASKS:
    if _id not in registry:
        register(id=_id, entry_point=_entry, max_episode_steps=_steps)

__all__ = ["ArmCubeEnv", "PhysicsConfig", "PickAndLiftEnv", "ReachEnv"]
