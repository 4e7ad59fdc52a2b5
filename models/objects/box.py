"""The box: one rigid solid box grasped on its side faces by 2 or more arms, each tool pointing into its face.

A side grasp fixes the box's frame: the face arm k holds has the outward normal n_k = −(arm k's tool axis), which
must be horizontal; the box's x axis is n_1 and every other n_k must be ±x or ±y. Along an axis whose two faces are
both grasped, the faces are where the grips are (all grips on one face coplanar) and the box spans between them;
along an axis with one grasped face, or none, it has the dimension ``length`` (x) or ``width`` (y), from the grasped
face inwards, or centred on the grips. It is ``height`` tall, centred on the grips' common height. Every grip must lie
on its face (within the face's extent). Two arms squeezing opposite faces, or four arms around it, one per face, are
the usual grasps.

Mass and inertia: a uniform solid box, I_xx = m (b² + c²)/12 etc. about its centre (a, b, c its edges along x, y,
z). Every closure is on the root body (one rigid body: the internal force's ground truth is the closures' constraint
forces, ``sim.scene``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from coopsim.errors import ConfigError
from models.arms import set_body_inertia
from models.objects import OBJECT_CONAFFINITY, OBJECT_CONTYPE, OBJECT_RGBA, GripFrame, ObjectKind, ObjectSpec

if TYPE_CHECKING:
    import mujoco

DEFAULT_MASS = 3.0
"""[kg]"""
TOLERANCE = 1e-6
"""Grips on one face must be coplanar, normals square and horizontal, to this [m] / [1]."""


def compute_box_inertia(mass: float, size: np.ndarray) -> np.ndarray:
    """Principal moments [kg·m²] of a uniform solid box of edges ``size`` (a, b, c) [m] about its centre."""
    a2, b2, c2 = np.asarray(size, float) ** 2
    return mass / 12.0 * np.array([b2 + c2, a2 + c2, a2 + b2])


def fit_box(frame: GripFrame, obj: ObjectSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The box grasped as ``frame`` says (see the module docstring): its centre (3,) and axes (3, 3) (columns) in the
    object frame, and its edges (3,) [m]. ConfigError if the grips do not describe a side grasp of a box."""
    p, normals = np.asarray(frame.points, float), -np.asarray(frame.tool_axes, float)
    for k, n in enumerate(normals):
        if abs(n[2]) > TOLERANCE:
            raise ConfigError(f"box: arm {k + 1}'s tool points {np.round(-n, 4).tolist()} (object frame), not "
                              "horizontally: a box is grasped on its sides (turn the tool with "
                              "team.tool_home_rpy_deg, e.g. [0, 90, 0] points it forward)")
    ex = normals[0] / np.linalg.norm(normals[0])
    axes = np.column_stack([ex, [-ex[1], ex[0], 0.0], [0.0, 0.0, 1.0]])
    local = p @ axes  # grip points in box axes
    n_local = normals @ axes
    if np.abs(local[:, 2] - local[0, 2]).max() > TOLERANCE:
        raise ConfigError(f"box: the grip points must be at one height (the box is centred on them); received heights "
                          f"{np.round(local[:, 2], 4).tolist()} m relative to grip 1")
    centre, size = np.zeros(3), np.zeros(3)
    given = {0: obj.dim("length"), 1: obj.dim("width")}
    face_of = np.full(len(p), -1)
    for k, n in enumerate(n_local):
        matches = [a for a in (0, 1) if abs(abs(n[a]) - 1.0) < TOLERANCE]
        if not matches:
            raise ConfigError(f"box: arm {k + 1} grasps a face turned {np.degrees(np.arctan2(n[1], n[0])):.1f}° "
                              "from grip 1's: every grasped face must be square to it (0, ±90 or 180°)")
        face_of[k] = matches[0]
    for a in (0, 1):
        plus = local[(face_of == a) & (n_local[:, a] > 0), a]
        minus = local[(face_of == a) & (n_local[:, a] < 0), a]
        for face, name in ((plus, "+"), (minus, "-")):
            if len(face) and np.ptp(face) > TOLERANCE:
                raise ConfigError(f"box: the grips on its {name}{'xy'[a]} face are not coplanar (spread "
                                  f"{np.ptp(face):.3g} m)")
        if len(plus) and len(minus):
            size[a] = plus[0] - minus[0]
            if size[a] <= 0.0:
                raise ConfigError(f"box: the tools on its {'xy'[a]} faces point away from each other: each tool "
                                  "must point into the face it holds")
            centre[a] = 0.5 * (plus[0] + minus[0])
        elif len(plus) or len(minus):
            size[a] = given[a]
            centre[a] = plus[0] - 0.5 * size[a] if len(plus) else minus[0] + 0.5 * size[a]
        else:
            size[a], centre[a] = given[a], local[:, a].mean()
    size[2], centre[2] = obj.dim("height"), local[0, 2]
    for k in range(len(p)):
        other = 1 - face_of[k]
        if abs(local[k, other] - centre[other]) > 0.5 * size[other] + TOLERANCE:
            raise ConfigError(f"box: grip {k + 1} is {abs(local[k, other] - centre[other]):.3f} m from the middle "
                              f"of its face, beyond the face's half {'xy'[other]} extent {0.5 * size[other]:.3f} m")
    return axes @ centre, axes, size


def add_box(spec: mujoco.MjSpec, root: mujoco.MjsBody, frame: GripFrame,
            obj: ObjectSpec) -> tuple[mujoco.MjsBody, np.ndarray]:
    """The solid box on the root body, which carries every closure."""
    import mujoco

    centre, axes, size = fit_box(frame, obj)
    set_body_inertia(root, obj.mass, centre, axes @ np.diag(compute_box_inertia(obj.mass, size)) @ axes.T)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(axes).reshape(-1))
    root.add_geom(name="box_geom", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(0.5 * size), pos=list(centre),
                  quat=list(quat), mass=0.0, rgba=list(OBJECT_RGBA), contype=OBJECT_CONTYPE,
                  conaffinity=OBJECT_CONAFFINITY)
    return root, frame.points


KIND = ObjectKind(
    name="box",
    description="a rigid solid box grasped on its side faces (2 arms squeezing it, or up to one arm per face)",
    default_mass=DEFAULT_MASS,
    dims=(("height", 0.2, "the box's height"),
          ("length", 0.3, "its x edge (along grip 1's face normal) unless two x faces are grasped"),
          ("width", 0.3, "its y edge unless two y faces are grasped")),
    arms=(2, None),
    add=add_box,
)
