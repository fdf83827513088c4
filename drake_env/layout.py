"""The flat observation of a v1 task, built from its objects and goals.

Layout (name -> slice; units as :mod:`models.observation`: m, rad, m/s, rad/s, quaternions (w, x, y, z), world
frame W at the robot base, table top z = 0), in this order:

* the robot, as in v0: ``joint_pos`` (6), ``joint_vel`` (6), ``finger_pos`` (2), ``finger_vel`` (2), ``tcp_pos``
  (3), ``tcp_quat`` (4);
* per object ``o``, in the task's order: ``o_pos`` (3, its geometric centre), ``o_quat`` (4), ``o_vel`` (3),
  ``o_angvel`` (3);
* per goal ``g``: ``g_pos`` (3);
* per object ``o``: ``o_com`` (3): its centre of mass in its own frame, m (an observed property of the object: a
  task may draw it per episode, and the ``com`` heuristic needs it).
* only for a task with ``relative_obs`` (``PickAndPlace-v2``), for its bound object ``o``: ``tcp_to_o`` (3: the
  object's centre minus the TCP) and ``o_to_goal`` (3: the goal point minus the object's centre), world frame, m:
  differences the policy would otherwise have to learn from the absolute positions (ManiSkill's state observations
  carry the same two vectors).

With one object named ``cube`` and one goal named ``target`` the first 39 values are v0's layout, name for name
(``PickAndLift-v1``), so code written against v0's slices reads v1 the same way.
"""

from __future__ import annotations

import numpy as np

ROBOT = (("joint_pos", 6), ("joint_vel", 6), ("finger_pos", 2), ("finger_vel", 2), ("tcp_pos", 3), ("tcp_quat", 4))
OBJECT_STATE = (("pos", 3), ("quat", 4), ("vel", 3), ("angvel", 3))
BOUNDS = {
    "joint_pos": 6.5,
    "joint_vel": 20.0,
    "finger_vel": 2.0,
    "tcp_quat": 1.0,
    "vel": 10.0,
    "angvel": 60.0,
    "quat": 1.0,
    "com": 0.5,
}
"""Symmetric observation bounds by slice name (or its suffix after the object name); the rest is ±2 m, and
``finger_pos`` is [-0.01, 0.06] m (as v0)."""


def build_layout(objects: list[str], goals: list[str], relative_to: str | None = None) -> dict[str, slice]:
    """Name -> slice for the given object and goal names (the module docstring gives the order); ``relative_to``:
    the object whose ``tcp_to_<o>`` and ``<o>_to_goal`` vectors end the layout (None: no relative vectors)."""
    names = [*ROBOT]
    names += [(f"{o}_{part}", n) for o in objects for part, n in OBJECT_STATE]
    names += [(f"{g}_pos", 3) for g in goals]
    names += [(f"{o}_com", 3) for o in objects]
    if relative_to is not None:
        names += [(f"tcp_to_{relative_to}", 3), (f"{relative_to}_to_goal", 3)]
    layout, start = {}, 0
    for name, n in names:
        if name in layout:
            raise ValueError(f"observation slice {name!r} appears twice: object and goal names must be distinct")
        layout[name] = slice(start, start + n)
        start += n
    return layout


def layout_dim(layout: dict[str, slice]) -> int:
    return max(s.stop for s in layout.values())


def bounds(layout: dict[str, slice], objects: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Finite float32 ``(low, high)`` for the layout (v0's bounds for the robot and each object's state)."""
    dim = layout_dim(layout)
    low, high = np.full(dim, -2.0, np.float32), np.full(dim, 2.0, np.float32)
    for name, sl in layout.items():
        key = name
        for o in objects:
            if name.startswith(f"{o}_"):
                key = name[len(o) + 1 :]
        if key in BOUNDS:
            low[sl], high[sl] = -BOUNDS[key], BOUNDS[key]
    low[layout["finger_pos"]], high[layout["finger_pos"]] = -0.01, 0.06
    return low, high


def quat_matrix(wxyz) -> np.ndarray:
    """Rotation matrix of an observed (w, x, y, z) quaternion (normalised first; identity for a zero one)."""
    w, x, y, z = (float(v) for v in wxyz)
    n = w * w + x * x + y * y + z * z
    if n < 1e-12:
        return np.eye(3)
    s = 2.0 / n
    return np.array(
        [
            [1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)],
            [s * (x * y + w * z), 1 - s * (x * x + z * z), s * (y * z - w * x)],
            [s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x * x + y * y)],
        ]
    )
