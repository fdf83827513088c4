"""TaskView: where a task's active object and goal lie in its observation (what the heuristic families read).

Every family reads "the cube" and "the target" of its formulas from a view: the active object's ``<o>_pos`` and
``<o>_quat`` (its geometric centre and orientation), its CoM in its own frame (``<o>_com`` when observed, else a
constant) and its half-extents, and the goal point ``obs[goal] + goal_offset``. v0 (``PickAndLift-v0``,
``Reach-v0``) has the fixed view :data:`V0` (the 4 cm cube, its centre as CoM, ``target_pos``); a v1 task names its
active object and goal (``drake_env.task_env.Binding``) and :meth:`TaskView.from_env` reads them, so that a family
works on every task: for Stack the active object is A and the goal point the top of B. Component names keep v0's
words (``tcp_to_cube_m`` is the TCP to the active object).

The heuristics never import ``drake_env``: a v1 env describes itself through ``heuristic_view_spec()`` (a dict).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from models.observation import OBS_DIM, OBSERVATION_LAYOUT
from models.scene import CUBE_COM_C, CUBE_SIZE_M


@dataclasses.dataclass(frozen=True)
class TaskView:
    """Slices of the flat observation and the active object's constants."""

    dim: int
    """Observation size."""
    joint_pos: slice
    finger_pos: slice
    obj_pos: slice
    obj_quat: slice
    goal: slice
    goal_offset: tuple = (0.0, 0.0, 0.0)
    """Added to ``obs[goal]`` (world frame, m): the goal point of the active object's centre."""
    half: tuple = (CUBE_SIZE_M / 2,) * 3
    """The active object's half-extents along its own axes, m."""
    obj_com: slice | None = None
    """Its CoM in its own frame, m, where the observation carries it; else :attr:`com_const`."""
    com_const: tuple = tuple(CUBE_COM_C)
    name: str = "drake_env/PickAndLift-v0"
    """What it describes (for messages and ``python -m heuristics --env``)."""

    @property
    def is_cube(self) -> bool:
        return self.half[0] == self.half[1] == self.half[2]

    @classmethod
    def from_layout(cls, layout: dict, spec: dict, name: str = "") -> TaskView:
        """From a v1 env's ``observation_layout`` and ``heuristic_view_spec()``: ``{"object", "goal", "goal_offset",
        "size"}`` (the object's name, the goal's slice name, the offset in m, the object's size in m)."""
        obj = spec["object"]
        for key in (f"{obj}_pos", f"{obj}_quat", spec["goal"], "joint_pos", "finger_pos"):
            if key not in layout:
                raise ValueError(f"observation layout has no {key!r}; it has: {', '.join(layout)}")
        return cls(
            dim=max(s.stop for s in layout.values()),
            joint_pos=layout["joint_pos"],
            finger_pos=layout["finger_pos"],
            obj_pos=layout[f"{obj}_pos"],
            obj_quat=layout[f"{obj}_quat"],
            goal=layout[spec["goal"]],
            goal_offset=tuple(float(v) for v in spec.get("goal_offset", (0.0, 0.0, 0.0))),
            half=tuple(float(v) / 2 for v in spec["size"]),
            obj_com=layout.get(f"{obj}_com"),
            name=name or obj,
        )

    @classmethod
    def from_env(cls, env) -> TaskView:
        """The view of a Gymnasium env: a v1 task's from its ``heuristic_view_spec()``, v0's for v0's layout; a
        ``ValueError`` for an env with neither."""
        base = getattr(env, "unwrapped", env)
        name = getattr(getattr(base, "spec", None), "id", None) or type(base).__name__
        layout = getattr(base, "observation_layout", None)
        describe = getattr(base, "heuristic_view_spec", None)
        if layout is not None and describe is not None:
            return cls.from_layout(dict(layout), describe(), name)
        if layout is None or dict(layout) == OBSERVATION_LAYOUT:
            space = getattr(env, "observation_space", None)
            if space is not None and getattr(space, "shape", None) != (OBS_DIM,):
                raise ValueError(f"heuristics need a Box({OBS_DIM},) observation or a v1 task, got {space}")
            return V0
        raise ValueError("the env's observation_layout differs from v0's and it has no heuristic_view_spec()")

    def goal_point(self, obs: np.ndarray, out: np.ndarray) -> np.ndarray:
        out[:] = obs[self.goal]
        if any(self.goal_offset):
            out += self.goal_offset
        return out


V0 = TaskView(
    dim=OBS_DIM,
    joint_pos=OBSERVATION_LAYOUT["joint_pos"],
    finger_pos=OBSERVATION_LAYOUT["finger_pos"],
    obj_pos=OBSERVATION_LAYOUT["cube_pos"],
    obj_quat=OBSERVATION_LAYOUT["cube_quat"],
    goal=OBSERVATION_LAYOUT["target_pos"],
)
"""v0's view: the 4 cm cube (``cube_pos``, ``cube_quat``, CoM at its centre) and ``target_pos``."""


def box_vertices(half: tuple) -> np.ndarray:
    """(8, 3) corners of a box with these half-extents, in its own frame (v0's vertex order)."""
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    if half[0] == half[1] == half[2]:
        return half[0] * signs  # v0's arithmetic (a scalar times the signs), bit for bit
    return signs * np.asarray(half)
