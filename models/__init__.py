"""Robot and scene descriptions (URDF/SDFormat) and the code that composes them."""

from .observation import OBS_DIM, OBSERVATION_LAYOUT
from .robot import robot_urdf_path

__all__ = ["OBSERVATION_LAYOUT", "OBS_DIM", "robot_urdf_path"]
