"""A grasp that means holding: both pads push on the object along their closing directions (v1 tasks).

v0's test (:meth:`drake_env.base.ArmCubeEnv.is_grasped`) counts any contact force of 1 N on both pads, in any
direction, so closed fingers pressing down on the top face count as a grasp. The v1 rule, after ManiSkill's
``is_grasping`` (a force floor and an angle to each finger's closing direction, on both fingers at once):

* each pad applies at least :data:`GRASP_MIN_FORCE_N` to the object, and
* that force, expressed in the pad's own frame (from Drake's contact results: hydroelastic ``F_Ac_W`` and point-pair
  ``contact_force``), lies within :data:`GRASP_MAX_ANGLE_DEG` of the pad's closing direction
  (:data:`CLOSING_DIRECTION_P`: the pad face's inward normal, toward the gripper's mid-plane).

Why these numbers (measured with ``PickAndLift-v0``'s scripted expert, seeds 100..129, and a press from above):

* A held cube carries 19.5–20.9 N on each pad (the 20 N finger effort); the force floor only has to separate
  touching from pushing. 1 N (v0's floor) is 5% of the squeeze and far above the contact solver's noise at rest.
* In the expert's held steps the force on a pad is 2–20° off its closing direction (the cube's face normal stays
  turned by the yaw the squeeze did not remove; a compliant cube's pressure field sets the contact normal), up to 27°
  while the squeeze builds. A press from above puts the force on the pads' tips, whose normal is the approach axis,
  90° from the closing direction; Coulomb friction (cube–pad mu = 1, the combined value Drake uses) can turn it at
  most atan(1) = 45° toward the closing direction. So any threshold below 45° makes a press on an upright object
  impossible to count, whatever the friction does; 40° keeps 13° of margin over the largest expert angle and 5°
  below that bound. (The measured press: 85–106° on both pads.)
* Pads touching each other carry no force on the object (and the gripper's own links are filtered out of the
  collision pairs), so closing on air never counts; one pad's contact (the other in air) never counts.

Tilted holds (defined): the rule looks at forces, not at the object's pose, so a cube held tilted in the fingers
counts as grasped exactly while both pads push within 40° of closing. Measured (``tests/test_grasp.py``, cube in the
air between the pads, then closed): turned 30° about the closing axis, 20° about the pads' width axis, or 30° in
yaw, it is held with the pads' forces 1–14° off closing, so it counts; the angle is the contact normal's, which the
compliant cube's faces set, and the 20 N squeeze turns an edge contact onto a face.
"""

from __future__ import annotations

import math

import numpy as np

GRASP_MIN_FORCE_N = 1.0
"""Each pad's force on the object, N, at least this (see the module docstring for why)."""
GRASP_MAX_ANGLE_DEG = 40.0
"""Each pad's force on the object lies within this angle of the pad's closing direction, degrees."""
CLOSING_DIRECTION_P = (np.array([0.0, -1.0, 0.0]), np.array([0.0, 1.0, 0.0]))
"""Closing direction of the left and right pad in its own body frame P (the finger slides along ±y of the palm,
``models.robot``: the left pad face looks toward −y, the right one toward +y)."""
_COS_MAX = math.cos(math.radians(GRASP_MAX_ANGLE_DEG))


class PadForces:
    """Per pad, the total contact force it applies to each of a set of bodies, in the pad's frame P.

    ``scene`` needs ``plant``, ``plant_context``, ``finger_bodies`` and ``finger_geometries`` (per pad, a set of
    GeometryIds); ``bodies`` maps an object name to its Drake body. :meth:`update` reads the plant's contact results
    once and fills :attr:`f_P`: name -> ``(2, 3)`` array (rows: left, right pad), N.
    """

    def __init__(self, scene, bodies: dict):
        plant = scene.plant
        self._scene = scene
        self._port = plant.get_contact_results_output_port()
        self._geometry_owner = {}
        self._body_owner = {}
        for name, body in bodies.items():
            for g in plant.GetCollisionGeometriesForBody(body):
                self._geometry_owner[g] = name
            self._body_owner[body.index()] = name
        self._pad_of_geometry = {g: k for k, gs in enumerate(scene.finger_geometries) for g in gs}
        self._pad_of_body = {b.index(): k for k, b in enumerate(scene.finger_bodies)}
        self.f_P = {name: np.zeros((2, 3)) for name in bodies}
        self._f_W = {name: np.zeros((2, 3)) for name in bodies}

    def clear(self) -> None:
        for f in self.f_P.values():
            f[:] = 0.0

    def update(self) -> None:
        """Read the contact results of the last physics step; fill :attr:`f_P`."""
        s = self._scene
        for f in self._f_W.values():
            f[:] = 0.0
        results = self._port.Eval(s.plant_context)
        owner, pad_of = self._geometry_owner, self._pad_of_geometry
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            surface = info.contact_surface()
            id_m, id_n = surface.id_M(), surface.id_N()
            # F_Ac_W acts on the body of geometry M; the object gets it when it is M, its opposite when it is N.
            if id_m in owner and id_n in pad_of:
                self._f_W[owner[id_m]][pad_of[id_n]] += info.F_Ac_W().translational()
            elif id_n in owner and id_m in pad_of:
                self._f_W[owner[id_n]][pad_of[id_m]] -= info.F_Ac_W().translational()
        body_owner, pad_body = self._body_owner, self._pad_of_body
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            a, b = info.bodyA_index(), info.bodyB_index()
            # contact_force() acts on body B.
            if b in body_owner and a in pad_body:
                self._f_W[body_owner[b]][pad_body[a]] += info.contact_force()
            elif a in body_owner and b in pad_body:
                self._f_W[body_owner[a]][pad_body[b]] -= info.contact_force()
        R_PW = None  # the pads' orientations, read only when some pad touches something (most steps: none)
        for name, f_W in self._f_W.items():
            f_P = self.f_P[name]
            if f_W.any():
                if R_PW is None:
                    plant, ctx = s.plant, s.plant_context
                    R_PW = [plant.EvalBodyPoseInWorld(ctx, b).rotation().matrix().T for b in s.finger_bodies]
                np.matmul(R_PW[0], f_W[0], out=f_P[0])
                np.matmul(R_PW[1], f_W[1], out=f_P[1])
            else:
                f_P[:] = 0.0


def pad_angles_deg(f_P: np.ndarray) -> np.ndarray:
    """Angle of each pad's force ``(2, 3)`` to its closing direction, degrees (NaN where the force is zero)."""
    out = np.full(2, np.nan)
    for k in range(2):
        n = math.sqrt(float(f_P[k] @ f_P[k]))
        if n > 0:
            out[k] = math.degrees(math.acos(min(max(float(f_P[k] @ CLOSING_DIRECTION_P[k]) / n, -1.0), 1.0)))
    return out


def is_holding(f_P: np.ndarray) -> bool:
    """Both pads push with at least :data:`GRASP_MIN_FORCE_N` within :data:`GRASP_MAX_ANGLE_DEG` of closing."""
    for k in range(2):
        f = f_P[k]
        n = math.sqrt(float(f @ f))
        if n < GRASP_MIN_FORCE_N or float(f @ CLOSING_DIRECTION_P[k]) < _COS_MAX * n:
            return False
    return True


def touching(f_P: np.ndarray, floor_n: float = 1e-3) -> bool:
    """Either pad applies a force above ``floor_n`` (N) to the object (for "fingers clear of it")."""
    return bool(np.abs(f_P).max() > floor_n)
