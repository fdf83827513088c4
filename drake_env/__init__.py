"""Gymnasium environments simulated by a Drake MultibodyPlant.

``import drake_env`` registers ``drake_env/PickAndLift-v0`` (100 steps) and ``drake_env/Reach-v0`` (50 steps).
"""

from gymnasium.envs.registration import register, registry

from .base import ArmCubeEnv
from .scene import PhysicsConfig
from .tasks import PickAndLiftEnv, ReachEnv

for _id, _entry, _steps in (
    ("drake_env/PickAndLift-v0", "drake_env.tasks:PickAndLiftEnv", 100),
    ("drake_env/Reach-v0", "drake_env.tasks:ReachEnv", 50),
):
    if _id not in registry:
        register(id=_id, entry_point=_entry, max_episode_steps=_steps)

__all__ = ["ArmCubeEnv", "PhysicsConfig", "PickAndLiftEnv", "ReachEnv"]
