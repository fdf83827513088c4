"""The table, the 4 cm cube and the visual-only target marker, as SDFormat strings.

World frame W: origin at the UR3 base, +z up, the table top is the plane z = 0.
"""

from __future__ import annotations

CUBE_SIZE_M = 0.04
CUBE_MASS_KG = 0.1
CUBE_HYDROELASTIC_MODULUS_PA = 3.0e6
CUBE_MU = 1.0
TABLE_MU = 0.8
TABLE_SIZE_M = (1.2, 1.2, 0.05)
TABLE_CENTRE_M = (0.2, 0.0, -TABLE_SIZE_M[2] / 2)
TARGET_RADIUS_M = 0.015
CUBE_COM_C = (0.0, 0.0, 0.0)
"""The cube's centre of mass in its own frame C (a uniform cube: its geometric centre)."""

_I = CUBE_MASS_KG * CUBE_SIZE_M**2 / 6


def cube_sdf() -> str:
    s = CUBE_SIZE_M
    return f"""<?xml version="1.0"?>
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="cube">
    <link name="cube">
      <inertial>
        <pose>{CUBE_COM_C[0]} {CUBE_COM_C[1]} {CUBE_COM_C[2]} 0 0 0</pose>
        <mass>{CUBE_MASS_KG}</mass>
        <inertia><ixx>{_I}</ixx><iyy>{_I}</iyy><izz>{_I}</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial>
      <visual name="visual">
        <geometry><box><size>{s} {s} {s}</size></box></geometry>
        <material><diffuse>0.85 0.15 0.15 1</diffuse></material>
      </visual>
      <collision name="collision">
        <geometry><box><size>{s} {s} {s}</size></box></geometry>
        <drake:proximity_properties>
          <drake:compliant_hydroelastic/>
          <drake:hydroelastic_modulus>{CUBE_HYDROELASTIC_MODULUS_PA}</drake:hydroelastic_modulus>
          <drake:hunt_crossley_dissipation>3.0</drake:hunt_crossley_dissipation>
          <drake:mu_dynamic>{CUBE_MU}</drake:mu_dynamic>
          <drake:mu_static>{CUBE_MU}</drake:mu_static>
        </drake:proximity_properties>
      </collision>
    </link>
  </model>
</sdf>
"""


def table_sdf() -> str:
    x, y, z = TABLE_SIZE_M
    cx, cy, cz = TABLE_CENTRE_M
    return f"""<?xml version="1.0"?>
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="table">
    <static>true</static>
    <link name="table">
      <visual name="visual">
        <pose>{cx} {cy} {cz} 0 0 0</pose>
        <geometry><box><size>{x} {y} {z}</size></box></geometry>
        <material><diffuse>0.55 0.42 0.3 1</diffuse></material>
      </visual>
      <collision name="collision">
        <pose>{cx} {cy} {cz} 0 0 0</pose>
        <geometry><box><size>{x} {y} {z}</size></box></geometry>
        <drake:proximity_properties>
          <drake:rigid_hydroelastic/>
          <drake:mu_dynamic>{TABLE_MU}</drake:mu_dynamic>
          <drake:mu_static>{TABLE_MU}</drake:mu_static>
        </drake:proximity_properties>
      </collision>
    </link>
  </model>
</sdf>
"""


def target_sdf() -> str:
    return f"""<?xml version="1.0"?>
<sdf version="1.9">
  <model name="target">
    <link name="target">
      <inertial><mass>0.001</mass>
        <inertia><ixx>1e-7</ixx><iyy>1e-7</iyy><izz>1e-7</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia>
      </inertial>
      <visual name="visual">
        <geometry><sphere><radius>{TARGET_RADIUS_M}</radius></sphere></geometry>
        <material><diffuse>0.1 0.8 0.2 0.6</diffuse></material>
      </visual>
    </link>
  </model>
</sdf>
"""


def table_halfspace_sdf() -> str:
    """The v1 tasks' table: v0's box as its visual; as its collision the half-space z <= 0 (rigid hydroelastic, v0's
    friction), whose top is v0's table top. Why: ``drake_env.task_env.TABLE``. The difference: nothing falls off the
    table's edge (its top is 1.2 m square, the objects and the workspace lie well inside it)."""
    x, y, z = TABLE_SIZE_M
    cx, cy, cz = TABLE_CENTRE_M
    return f"""<?xml version="1.0"?>
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="table">
    <static>true</static>
    <link name="table">
      <visual name="visual">
        <pose>{cx} {cy} {cz} 0 0 0</pose>
        <geometry><box><size>{x} {y} {z}</size></box></geometry>
        <material><diffuse>0.55 0.42 0.3 1</diffuse></material>
      </visual>
      <collision name="collision">
        <geometry><plane><normal>0 0 1</normal><size>{x} {y}</size></plane></geometry>
        <drake:proximity_properties>
          <drake:rigid_hydroelastic/>
          <drake:mu_dynamic>{TABLE_MU}</drake:mu_dynamic>
          <drake:mu_static>{TABLE_MU}</drake:mu_static>
        </drake:proximity_properties>
      </collision>
    </link>
  </model>
</sdf>
"""
