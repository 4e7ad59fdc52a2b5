"""The plate: one rigid thin polygon whose corners are the grip points, held by 3 or more arms.

Its inertia is that of a thin uniform polygon through the grip points (``compute_polygon_inertia``); its geometry one
capsule of the plate's edge radius along each edge. Every closure is on the root body.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from models.arms import set_body_inertia
from models.inertia import compute_polygon_inertia, make_inertia_acceptable
from models.objects import OBJECT_CONAFFINITY, OBJECT_CONTYPE, OBJECT_RGBA, GripFrame, ObjectKind, ObjectSpec

if TYPE_CHECKING:
    import mujoco

DEFAULT_MASS = 3.0
"""[kg]"""
DEFAULT_RADIUS = 0.02
"""Radius of the edge tubes [m]."""


def add_plate(spec: mujoco.MjSpec, root: mujoco.MjsBody, frame: GripFrame,
              obj: ObjectSpec) -> tuple[mujoco.MjsBody, np.ndarray]:
    """The polygon's inertia and edge tubes on the root body, which carries every closure."""
    import mujoco

    p_obj = frame.points
    com, inertia = compute_polygon_inertia(p_obj, obj.mass)
    set_body_inertia(root, obj.mass, com, make_inertia_acceptable(obj.mass, com, inertia))
    for i in range(len(p_obj)):
        a, b = p_obj[i], p_obj[(i + 1) % len(p_obj)]
        root.add_geom(
            name=f"{obj.kind}_edge{i + 1}_geom",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[obj.dim("radius"), 0.0, 0.0],
            fromto=[*a, *b],
            mass=0.0,
            rgba=list(OBJECT_RGBA),
            contype=OBJECT_CONTYPE,
            conaffinity=OBJECT_CONAFFINITY,
        )
    return root, p_obj


KIND = ObjectKind(
    name="plate",
    description="a rigid thin plate whose corners are the grip points (a polygon, in order)",
    default_mass=DEFAULT_MASS,
    dims=(("radius", DEFAULT_RADIUS, "the radius of the plate's edge tubes"),),
    arms=(3, None),
    arms_message="its corners; use a bar or a box for 2",
    add=add_plate,
)
