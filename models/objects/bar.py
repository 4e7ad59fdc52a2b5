"""The bar: two solid cylinders joined at the middle by a stiff axial slide, held at its ends by 2 arms.

The bar runs from grip 1 (the object frame's origin) to grip 2 along x. Its two halves are the root body ``bar`` and
``bar_far`` (at the middle), each half the mass, with the inertia of a solid cylinder of the bar's radius about its
own centre; the slide ``bar_axial`` between them (k = 2e5 N/m, c = 200 N·s/m) is the force gauge: its spring force
k q + c q̇ is the ground truth of the internal force along the bar (+ = stretch). Arm 2's closure is on the far half.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from coopsim.errors import ConfigError
from models.objects import OBJECT_CONAFFINITY, OBJECT_CONTYPE, OBJECT_RGBA, GripFrame, ObjectKind, ObjectSpec

if TYPE_CHECKING:
    import mujoco

AXIAL_STIFFNESS = 2.0e5
"""Stiffness of ``bar_axial`` [N/m]."""
AXIAL_DAMPING = 200.0
"""Damping of ``bar_axial`` [N·s/m]."""
DEFAULT_MASS = 2.0
"""[kg]"""
DEFAULT_RADIUS = 0.02
"""[m]"""


def add_bar(spec: mujoco.MjSpec, root: mujoco.MjsBody, frame: GripFrame,
            obj: ObjectSpec) -> tuple[mujoco.MjsBody, np.ndarray]:
    """The two halves and ``bar_axial``; the far half carries arm 2's closure."""
    import mujoco

    p_obj = frame.points
    if abs(p_obj[1, 2]) > 1e-9:
        raise ConfigError(f"bar: its two grip points must be at one height (the bar is horizontal); grip 2 is "
                          f"{p_obj[1, 2]:+.4f} m above grip 1")
    half = 0.5 * p_obj[1, 0]
    bar_radius = obj.dim("radius")
    far = root.add_body(name="bar_far", pos=[half, 0.0, 0.0])
    far.add_joint(
        name="bar_axial",
        type=mujoco.mjtJoint.mjJNT_SLIDE,
        axis=[1.0, 0.0, 0.0],
        stiffness=AXIAL_STIFFNESS,
        damping=AXIAL_DAMPING,
    )
    half_mass = 0.5 * obj.mass
    lateral = half_mass * (3 * bar_radius**2 + half**2) / 12
    for body in (root, far):
        body.mass = half_mass
        body.ipos = [0.5 * half, 0.0, 0.0]
        body.inertia = [0.5 * half_mass * bar_radius**2, lateral, lateral]
        body.explicitinertial = True
        body.add_geom(
            name=f"{body.name}_geom",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[bar_radius, 0.0, 0.0],
            fromto=[0.0, 0.0, 0.0, half, 0.0, 0.0],
            mass=0.0,
            rgba=list(OBJECT_RGBA),
            contype=OBJECT_CONTYPE,
            conaffinity=OBJECT_CONAFFINITY,
        )
    # the far half carries the closure; its frame is the bar's shifted by `half` along x
    return far, p_obj - [half, 0.0, 0.0]


KIND = ObjectKind(
    name="bar",
    description="a bar held at its two ends, split at its middle by the stiff axial slide bar_axial (the force gauge)",
    default_mass=DEFAULT_MASS,
    dims=(("radius", DEFAULT_RADIUS, "the bar's radius"),),
    arms=(2, 2),
    arms_message="use a plate or a box for more",
    add=add_bar,
    passive_joints=("bar_axial",),
    gauge_joint="bar_axial",
)
