"""Rigid-body inertia the object kinds share: a thin polygon's (exact), and a tensor MuJoCo accepts.

A thin plate's principal moments satisfy C = A + B exactly (the perpendicular-axis theorem), on the edge of MuJoCo's
check A + B >= C; :func:`make_inertia_acceptable` gives such a tensor the smallest margin MuJoCo takes.
"""

from __future__ import annotations

import numpy as np

from coopsim.errors import ConfigError
from models.arms import set_body_inertia


def compute_polygon_inertia(points: np.ndarray, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass (3,) and inertia (3, 3) about it [kg·m²] of a thin uniform polygon through ``points`` (P, 3)
    [m] (convex, in order): a fan of triangles from the vertices' mean, each of which has the second moments of
    three equal point masses at its edge midpoints (so the sum is exact)."""
    p = np.asarray(points, float)
    centre = p.mean(axis=0)
    point_masses, positions = [], []
    for i in range(len(p)):
        a, b = p[i], p[(i + 1) % len(p)]
        area = 0.5 * np.linalg.norm(np.cross(a - centre, b - centre))
        for mid in (0.5 * (centre + a), 0.5 * (a + b), 0.5 * (b + centre)):
            point_masses.append(area / 3.0)
            positions.append(mid)
    w = np.asarray(point_masses) * (mass / sum(point_masses))
    r = np.asarray(positions)
    com = w @ r / mass
    rel = r - com
    inertia = sum(wi * (np.dot(ri, ri) * np.eye(3) - np.outer(ri, ri)) for wi, ri in zip(w, rel, strict=True))
    return com, inertia


def is_accepted_by_mujoco(mass: float, com: np.ndarray, inertia: np.ndarray) -> bool:
    """Whether MuJoCo builds a body of ``mass`` [kg] with ``inertia`` (3, 3) [kg·m²] about ``com``, both from the
    spec and from the MJCF text it writes (its principal moments, at the writer's precision)."""
    import mujoco  # only when a plate is built: reading a scenario loads no engine

    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(name="probe")
    body.add_joint(name="probe_yaw", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 0.0, 1.0])
    set_body_inertia(body, mass, com, inertia)
    try:
        spec.compile()
        mujoco.MjModel.from_xml_string(spec.to_xml())
    except ValueError:
        return False
    return True


def make_inertia_acceptable(mass: float, com: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """``inertia`` (3, 3) [kg·m²] as it is if MuJoCo accepts it, else ``inertia + δ·I`` with the smallest δ of the
    series tr/3 · 2⁻⁴⁰, 2⁻³⁹, ... that it accepts.

    A thin plate's principal moments satisfy C = A + B exactly (the perpendicular-axis theorem), on the edge of
    MuJoCo's check A + B >= C: the rounding of its eigen-decomposition, or of the six digits its MJCF writer keeps,
    tips some masses over (5.0 and 7.5 kg of the three-arm plate). δ·I adds δ to each principal moment (the axes are
    kept), which gives the check a margin δ; the δ needed is at most a few 1e-6 of the moments. A tensor that
    builds as it is stays bit-identical, so every scene that built before is unchanged.
    """
    inertia = np.asarray(inertia, float)
    if is_accepted_by_mujoco(mass, com, inertia):
        return inertia
    scale = float(np.trace(inertia)) / 3.0
    for exponent in range(-40, -9):
        balanced = inertia + scale * 2.0**exponent * np.eye(3)
        if is_accepted_by_mujoco(mass, com, balanced):
            return balanced
    raise ConfigError(f"the object's inertia {inertia.tolist()} [kg·m²] is refused by MuJoCo even with 1e-3 of "
                      "its mean principal moment added to each; expected a physical inertia (A + B >= C)")
