"""The LWR-like 7-DoF arm, described once; the scenes and ``models/lwr.xml`` are both built from :data:`LWR_LINKS`.

Kinematics follow the KUKA LWR 4+: at q = 0 the arm points straight up its base's z axis; joint 2 sits 0.3105 m above
the mounting flange, joint 4 0.40 m above joint 2, joint 6 0.39 m above joint 4, and the tool flange 0.078 m beyond
joint 6; joints 3 and 5 halve the two long links. Axes z, y, z, y, z, y, z; ranges ±170° (joints 1, 3, 5, 7) and
±120° (2, 4, 6); torque limits 176/176/100/100/100/38/38 [N·m].

Masses and inertias are "LWR-like": no identified set of the LWR 4+ is public, so each link is a solid cylinder sized
to the link's housing (radius in the table, length = the link's segment), with masses chosen to add up to the arm's
published weight of about 16 kg (base 2.5 kg + moving links 13.2 kg + tool 0.3 kg = 16.0 kg). A solid cylinder of
mass m, radius r and length L has I_xx = I_yy = m (3 r² + L²) / 12 and I_zz = m r² / 2 about its centre, so every
inertia is physically valid (positive, triangle inequality holds). Armature stands for the reflected rotor inertia of
the harmonic drives, damping for their viscous friction; both are modest.

Collision geometry is one capsule per link; arm geoms collide with the floor only (``contype=2, conaffinity=1``;
the floor has both bits), so that self- and arm-arm contacts never disturb the physics the controller is tested on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from models.arms.interface import (
    ROBOT_CONAFFINITY,
    ROBOT_CONTYPE,
    ArmModel,
    add_driven_joint,
    add_wrist_and_grip,
)

if TYPE_CHECKING:
    import mujoco

N_JOINTS = 7
BASE_HEIGHT = 0.11
"""Height of joint 1's body above the mounting flange [m] (joint 2 is 0.3105 m above it)."""
FLANGE_OFFSET = 0.078
"""Joint 6 (wrist centre) to the tool flange [m]."""
TOOL_LENGTH = 0.10
"""Tool flange to the grip point, along the flange's z axis (the J7 axis) [m]."""
TOOL_MASS = 0.3
"""Tool (between the F/T sensor and the grip point) [kg]."""
TOOL_RADIUS = 0.03
BASE_MASS = 2.5
BASE_RADIUS = 0.07


@dataclass(frozen=True)
class LinkSpec:
    """One moving link: the joint at its origin and the solid cylinder that stands for its mass."""

    offset: float
    """Position of this link's origin (its joint) along the parent's z axis [m]."""
    axis: tuple[float, float, float]
    range_deg: float
    """Symmetric joint range ±range_deg [deg]."""
    torque_limit: float
    """[N·m]"""
    length: float
    """Cylinder length along the link's z axis, starting at the link origin [m]."""
    radius: float
    """[m]"""
    mass: float
    """[kg]"""
    armature: float
    """Reflected rotor inertia [kg·m²]."""
    damping: float
    """Viscous joint friction [N·m·s/rad]."""


Z = (0.0, 0.0, 1.0)
Y = (0.0, 1.0, 0.0)
LWR_LINKS: tuple[LinkSpec, ...] = (
    LinkSpec(BASE_HEIGHT, Z, 170.0, 176.0, 0.2005, 0.065, 2.7, 0.10, 0.5),
    LinkSpec(0.2005, Y, 120.0, 176.0, 0.200, 0.065, 2.7, 0.10, 0.5),
    LinkSpec(0.200, Z, 170.0, 100.0, 0.200, 0.060, 2.3, 0.05, 0.3),
    LinkSpec(0.200, Y, 120.0, 100.0, 0.195, 0.060, 2.3, 0.05, 0.3),
    LinkSpec(0.195, Z, 170.0, 100.0, 0.195, 0.055, 1.6, 0.02, 0.1),
    LinkSpec(0.195, Y, 120.0, 38.0, 0.060, 0.050, 1.2, 0.02, 0.1),
    LinkSpec(0.0, Z, 170.0, 38.0, FLANGE_OFFSET, 0.040, 0.4, 0.02, 0.1),
)
"""Joint 7's link starts at the wrist centre (joint 6), so joints 6 and 7 intersect as on the LWR."""


def compute_cylinder_inertia(mass: float, radius: float, length: float) -> np.ndarray:
    """Principal moments [kg·m²] of a solid cylinder about its centre, axis along z."""
    lateral = mass * (3.0 * radius**2 + length**2) / 12.0
    return np.array([lateral, lateral, 0.5 * mass * radius**2])


def compute_arm_mass() -> float:
    """Total mass of one arm including base and tool [kg]."""
    return BASE_MASS + sum(link.mass for link in LWR_LINKS) + TOOL_MASS


def _add_cylinder_link(
    body: mujoco.MjsBody,
    name: str,
    mass: float,
    radius: float,
    length: float,
    rgba: tuple[float, float, float, float],
    z0: float = 0.0,
) -> None:
    import mujoco  # only when the arm is built: the registry's entry (ARM) is read without the engine

    body.mass = mass
    body.ipos = [0.0, 0.0, z0 + 0.5 * length]
    body.inertia = compute_cylinder_inertia(mass, radius, length)
    body.explicitinertial = True
    body.add_geom(
        name=f"{name}_geom",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[radius, 0.0, 0.0],
        fromto=[0.0, 0.0, z0, 0.0, 0.0, z0 + length],
        mass=0.0,
        rgba=list(rgba),
        contype=ROBOT_CONTYPE,
        conaffinity=ROBOT_CONAFFINITY,
    )


def add_arm(spec: mujoco.MjSpec, parent: mujoco.MjsBody, prefix: str, pos, quat) -> mujoco.MjsBody:
    """Add one arm under ``parent`` at ``pos``/``quat`` (its base frame); return its tool body.

    ``spec.compiler.degree`` must be true: joint ranges are given in degrees, as the LWR's data sheet states them.

    Elements are named ``{prefix}base``, ``{prefix}link1..7``, ``{prefix}tool`` (bodies), ``{prefix}j1..7`` (joints),
    ``{prefix}j1..7_motor`` (torque actuators), ``{prefix}wrist`` (F/T site at the flange), ``{prefix}ee`` (grip
    point, on the J7 axis), ``{prefix}wrist_force`` and ``{prefix}wrist_torque`` (sensors at the wrist site).
    """
    base = parent.add_body(name=f"{prefix}base", pos=list(pos), quat=list(quat))
    _add_cylinder_link(base, f"{prefix}base", BASE_MASS, BASE_RADIUS, BASE_HEIGHT, (0.35, 0.35, 0.38, 1.0))
    body = base
    for i, link in enumerate(LWR_LINKS, start=1):
        body = body.add_body(name=f"{prefix}link{i}", pos=[0.0, 0.0, link.offset])
        z0 = 0.04 if i == N_JOINTS else 0.0
        shade = (1.0, 0.55, 0.1, 1.0) if i % 2 else (0.85, 0.85, 0.85, 1.0)
        _add_cylinder_link(body, f"{prefix}link{i}", link.mass, link.radius, link.length - z0, shade, z0)
        add_driven_joint(spec, body, f"{prefix}j{i}", link.axis, [-link.range_deg, link.range_deg], link.armature,
                         link.damping, link.torque_limit)
    tool = body.add_body(name=f"{prefix}tool", pos=[0.0, 0.0, FLANGE_OFFSET])
    _add_cylinder_link(tool, f"{prefix}tool", TOOL_MASS, TOOL_RADIUS, TOOL_LENGTH, (0.2, 0.2, 0.25, 1.0))
    add_wrist_and_grip(spec, tool, prefix, TOOL_LENGTH)
    return tool


def _add_lwr(spec: mujoco.MjSpec, parent: mujoco.MjsBody, prefix: str, pos, quat) -> mujoco.MjsBody:
    return add_arm(spec, parent, prefix, pos, quat)


def _make_arm_model() -> ArmModel:
    return ArmModel(
        name="lwr",
        description="LWR-like 7-DoF arm (KUKA LWR 4+ kinematics and limits, 16 kg, cylinder inertias)",
        n_joints=N_JOINTS,
        posture=(0.0, 0.8, 0.0, 1.6, 0.0, 0.8, 0.0),
        tool_length=TOOL_LENGTH,
        add=_add_lwr,
    )


ARM = _make_arm_model()
"""The registry entry (``models.arms.get_arm("lwr")``)."""
