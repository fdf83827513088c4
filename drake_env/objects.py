"""What a v1 task declares: its objects (:class:`ObjectSpec`) and its visual goal markers (:class:`GoalSpec`).

The scene (:mod:`drake_env.task_env`) and the observation layout (:mod:`drake_env.layout`) are built from these
lists, so a second object or a new goal is data, not plumbing. Every value is checked when the spec is made: a
non-positive size or mass, an unknown shape or a malformed colour is one ``ValueError`` line naming what is valid.
"""

from __future__ import annotations

import dataclasses

import numpy as np

SHAPES = ("box",)
"""Object shapes the scene can build (a cube is a box with equal sides)."""
HYDROELASTIC_MODULUS_PA = 3.0e6
"""Objects are compliant hydroelastic bodies with this modulus (as v0's cube; the pads and table are rigid)."""


def _vec(name: str, value, n: int) -> tuple[float, ...]:
    try:
        v = tuple(float(x) for x in value)
    except TypeError:
        raise ValueError(f"{name} must be {n} numbers, got {value!r}") from None
    if len(v) != n or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be {n} finite numbers, got {value!r}")
    return v


@dataclasses.dataclass(frozen=True)
class ObjectSpec:
    """A rigid object on the table: a free body with collision and visual geometry."""

    name: str
    """Its name: the observation's slices are ``<name>_pos``, ``<name>_quat``, ``<name>_vel``, ``<name>_angvel``,
    ``<name>_com`` (:mod:`drake_env.layout`)."""
    size: tuple = (0.04, 0.04, 0.04)
    """Box extents along its own x, y, z, m (each > 0)."""
    mass: float = 0.1
    """kg (> 0)."""
    com: tuple = (0.0, 0.0, 0.0)
    """Centre of mass in the object's frame (origin at its geometric centre), m; must lie inside the box. A task may
    draw it per episode (:meth:`drake_env.task_env.TaskEnv.set_com`); this is the value the scene is built with."""
    friction: float = 1.0
    """Coulomb friction coefficient (static = dynamic), > 0 (Drake combines it with the pad's 1.0 and the table's
    0.8)."""
    colour: tuple = (0.85, 0.15, 0.15, 1.0)
    """RGBA in [0, 1]."""
    shape: str = "box"
    """One of :data:`SHAPES`."""
    dissipation: float = 3.0
    """Hunt–Crossley dissipation of its hydroelastic contact, s/m (>= 0; v0's cube's value). Noticed: a cube set down
    yawed can rock on the table in a small limit cycle (±0.4 mm, 2–8 cm/s; 3 of 20 random drops from 0–12 mm at
    random yaw); 15–30 s/m removes it but also stops the squeeze from turning a yawed cube square in the fingers (the
    expert then loses it on the lift), so v1 keeps 3.0 and measures "resting" over a control step instead
    (:data:`drake_env.task_env.RESTING_STEP_M`)."""

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ValueError(f"object name must be an identifier (letters, digits, _), got {self.name!r}")
        if self.shape not in SHAPES:
            raise ValueError(f"object {self.name!r}: unknown shape {self.shape!r}; valid: {', '.join(SHAPES)}")
        size = _vec(f"object {self.name!r} size", self.size, 3)
        if min(size) <= 0:
            raise ValueError(f"object {self.name!r}: size must be 3 positive extents in m, got {size}")
        if not (np.isfinite(self.mass) and self.mass > 0):
            raise ValueError(f"object {self.name!r}: mass must be a positive number of kg, got {self.mass!r}")
        if not (np.isfinite(self.friction) and self.friction > 0):
            raise ValueError(f"object {self.name!r}: friction must be positive, got {self.friction!r}")
        if not (np.isfinite(self.dissipation) and self.dissipation >= 0):
            raise ValueError(f"object {self.name!r}: dissipation must be >= 0 s/m, got {self.dissipation!r}")
        com = _vec(f"object {self.name!r} com", self.com, 3)
        if np.any(np.abs(com) > np.array(size) / 2):
            raise ValueError(f"object {self.name!r}: com {com} must lie inside the box (|com| <= size / 2)")
        colour = _vec(f"object {self.name!r} colour", self.colour, 4)
        if min(colour) < 0 or max(colour) > 1:
            raise ValueError(f"object {self.name!r}: colour must be RGBA in [0, 1], got {colour}")
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "com", com)
        object.__setattr__(self, "colour", colour)
        object.__setattr__(self, "mass", float(self.mass))
        object.__setattr__(self, "friction", float(self.friction))

    @property
    def half(self) -> np.ndarray:
        return np.array(self.size) / 2

    def central_inertia(self) -> tuple[float, float, float]:
        """Principal moments about the CoM, kg m^2. Choice: a uniform box's (an off-centre CoM moves the mass, not
        the shape of its distribution)."""
        x, y, z = self.size
        m = self.mass / 12
        return m * (y * y + z * z), m * (x * x + z * z), m * (x * x + y * y)

    def sdf(self) -> str:
        sx, sy, sz = self.size
        ix, iy, iz = self.central_inertia()
        r, g, b, a = self.colour
        cx, cy, cz = self.com
        box = f"<geometry><box><size>{sx} {sy} {sz}</size></box></geometry>"
        return f"""<?xml version="1.0"?>
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="{self.name}">
    <link name="{self.name}">
      <inertial>
        <pose>{cx} {cy} {cz} 0 0 0</pose>
        <mass>{self.mass}</mass>
        <inertia><ixx>{ix}</ixx><iyy>{iy}</iyy><izz>{iz}</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial>
      <visual name="visual">{box}<material><diffuse>{r} {g} {b} {a}</diffuse></material></visual>
      <collision name="collision">{box}
        <drake:proximity_properties>
          <drake:compliant_hydroelastic/>
          <drake:hydroelastic_modulus>{HYDROELASTIC_MODULUS_PA}</drake:hydroelastic_modulus>
          <drake:hunt_crossley_dissipation>{self.dissipation}</drake:hunt_crossley_dissipation>
          <drake:mu_dynamic>{self.friction}</drake:mu_dynamic>
          <drake:mu_static>{self.friction}</drake:mu_static>
        </drake:proximity_properties>
      </collision>
    </link>
  </model>
</sdf>
"""


@dataclasses.dataclass(frozen=True)
class GoalSpec:
    """A visual-only marker (no collision, no gravity) whose position the observation carries as ``<name>_pos``."""

    name: str
    radius: float = 0.015
    """Sphere radius, m (> 0); a flat goal on the table is drawn as a disc of this radius instead."""
    colour: tuple = (0.1, 0.8, 0.2, 0.6)
    flat: bool = False
    """Draw a 2 mm thick disc (a mark on the table) instead of a sphere."""

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ValueError(f"goal name must be an identifier (letters, digits, _), got {self.name!r}")
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"goal {self.name!r}: radius must be positive, got {self.radius!r}")
        object.__setattr__(self, "colour", _vec(f"goal {self.name!r} colour", self.colour, 4))

    def sdf(self) -> str:
        r, g, b, a = self.colour
        shape = (
            f"<cylinder><radius>{self.radius}</radius><length>0.002</length></cylinder>"
            if self.flat
            else f"<sphere><radius>{self.radius}</radius></sphere>"
        )
        return f"""<?xml version="1.0"?>
<sdf version="1.9">
  <model name="{self.name}">
    <link name="{self.name}">
      <inertial><mass>0.001</mass>
        <inertia><ixx>1e-7</ixx><iyy>1e-7</iyy><izz>1e-7</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial>
      <visual name="visual"><geometry>{shape}</geometry><material><diffuse>{r} {g} {b} {a}</diffuse></material></visual>
    </link>
  </model>
</sdf>
"""
