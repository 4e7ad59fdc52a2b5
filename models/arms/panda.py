"""The Franka Emika Panda, from example-robot-data 6.0.0; the scenes and ``models/panda.xml`` are both built from
:data:`PANDA_LINKS` and the hand constants below.

Source: ``cmeel.prefix/share/example-robot-data/robots/panda_description/urdf/panda.urdf`` of the example-robot-data
6.0.0 wheel (kinematics, limits, masses, inertias) and ``panda_collision.urdf`` beside it (the collision primitives).
The numbers are copied here once, so that building the MJCF never reads the URDF; ``tests/test_arm_panda.py``
compares this table with the installed URDF so that the two cannot drift. The masses and inertias are the identified
set of Gaz et al., "Dynamic Identification of the Franka Emika Panda Robot With Retrieval of Feasible Parameters
Using Penalty-Based Optimization", RA-L 2019 (link masses 4.970684, 0.646926, 3.228604, 3.587895, 1.225946,
1.666555, 0.735522 kg); the hand is the URDF's 0.73 kg block. Link 0 (0.629769 kg) is the base.

Every URDF joint becomes one body with one hinge: body pos/quat = the joint's origin xyz/rpy, axis z, range and
torque limit (``ctrlrange``) as in the URDF (ranges written in degrees, since the scenes set ``compiler.degree``).
The limits are asymmetric: J4 ∈ [−176°, −4°] (the elbow only bends one way) and J6 ∈ [−1°, 215°].

The tool body sits at the flange (``panda_link8``, 0.107 m along link 7's z axis), turned 180° about that axis, so
that its z axis is the J7 axis out of the flange and, at home (tool down, x back at the base), J7 is at 0, mid-range
(with the ``panda_link8`` frame itself the home would need J7 = ±180°, beyond its ±166°). It carries the hand's mass
and inertia (the hand frame is ``panda_link8`` turned −45° about z). The fingers (2 × 0.015 kg on prismatic joints)
are left out: the grip is a passive hinge added by the scene. The ee site is the hand's TCP
(``panda_hand_tcp``, 0.1034 m beyond the flange): :data:`TOOL_LENGTH`.

Armature and damping: the URDF's ``<dynamics damping="0.003">`` is negligible and its other attributes (K, D,
mu_viscous) are not read by URDF parsers; the real drives have reflected rotor inertia and viscous friction that
matter for a 1 kHz impedance loop (they bound the stable stiffness and damp the fast modes). We take 0.1 kg·m² and
0.5 N·m·s/rad for the four 87 N·m drives and 0.02 kg·m² and 0.1 N·m·s/rad for the three 12 N·m drives: the LWR
model's magnitudes, a drive class apart as on the real arm (the MuJoCo Menagerie Panda uses 0.1 and 1 everywhere).

Collision geometry: each cylinder + two end spheres of ``panda_collision.urdf`` becomes one capsule between the
sphere centres; geoms are massless (explicit inertials) and collide with the floor only (``contype=2,
conaffinity=1``), like the LWR's.

Fit to the scenes' layout (base on the 0.45 m platform top, grip 0.35 m in front at 1.0 m, tool down): the home IK
from :data:`POSTURE` gives (0, −34.7, 0, −118.9, 0, 84.3, 0)°, every joint ≥ 57° inside its range; moving the
formation ±0.3 m along x or y or turning it ±45° (the LWR's sweep) keeps every joint ≥ 20.4° inside (J2, formation
0.3 m back), but 0.3 m forward the arm is nearly stretched (smallest Jacobian singular value 0.054). A platform 5 cm
lower (0.40 m) with a 0.28 m reach keeps the same joint margin (20.5°) with more stretch left (0.086).

``models/panda.xml`` holds the numbers as ``MjSpec.to_xml`` prints them (%g, 6 significant digits: link 1's
4.970684 kg is written 4.97068; the arm's 17.421901 kg reads back as 17.421907): the table is exact, the file within
1e-6 relative.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from models.arms import add_driven_joint, add_wrist_and_grip, build_standalone_spec, set_body_inertia
from models.arms.lwr import ROBOT_CONAFFINITY, ROBOT_CONTYPE

N_JOINTS = 7
HALF_PI = 1.5707963267948966

Vec3 = tuple[float, float, float]
Inertia6 = tuple[float, float, float, float, float, float]
"""(ixx, ixy, ixz, iyy, iyz, izz) about the centre of mass, in the link frame [kg·m²], in the URDF's order."""
Capsule = tuple[Vec3, Vec3, float]
"""Centres of the two end spheres [m] and radius [m], in the link frame."""


@dataclass(frozen=True)
class PandaLink:
    """One moving link (``panda_link{i}``) and the joint at its origin (``panda_joint{i}``), as in the URDF."""

    xyz: Vec3
    """Joint origin in the parent link's frame [m]."""
    rpy: Vec3
    """Joint origin's roll, pitch, yaw (fixed axes x, y, z) [rad]."""
    lower: float
    """[rad]"""
    upper: float
    """[rad]"""
    effort: float
    """Torque limit [N·m]."""
    mass: float
    """[kg]"""
    com: Vec3
    """Centre of mass in the link frame [m]."""
    inertia: Inertia6
    armature: float
    """Reflected rotor inertia [kg·m²] (ours, not the URDF's)."""
    damping: float
    """Viscous joint friction [N·m·s/rad] (ours, not the URDF's)."""
    capsules: tuple[Capsule, ...]


BASE_MASS = 0.629769
BASE_COM: Vec3 = (-0.041018, -0.00014, 0.049974)
BASE_INERTIA: Inertia6 = (0.00315, 8.2904e-07, 0.00015, 0.00388, 8.2299e-06, 0.004285)
BASE_CAPSULES: tuple[Capsule, ...] = (((-0.09, 0.0, 0.06), (-0.06, 0.0, 0.06), 0.09),)

_LARGE = dict(armature=0.1, damping=0.5)
_SMALL = dict(armature=0.02, damping=0.1)
PANDA_LINKS: tuple[PandaLink, ...] = (
    PandaLink(
        (0.0, 0.0, 0.333), (0.0, 0.0, 0.0), -2.8973, 2.8973, 87.0,
        4.970684, (0.003875, 0.002081, -0.04762),
        (0.70337, -0.000139, 0.006772, 0.70661, 0.019169, 0.009117),
        capsules=(((0.0, 0.0, -0.333), (0.0, 0.0, -0.05), 0.09),), **_LARGE,
    ),
    PandaLink(
        (0.0, 0.0, 0.0), (-HALF_PI, 0.0, 0.0), -1.7628, 1.7628, 87.0,
        0.646926, (-0.003141, -0.02872, 0.003495),
        (0.007962, -0.003925, 0.010254, 0.02811, 0.000704, 0.025995),
        capsules=(((0.0, 0.0, -0.06), (0.0, 0.0, 0.06), 0.09),), **_LARGE,
    ),
    PandaLink(
        (0.0, -0.316, 0.0), (HALF_PI, 0.0, 0.0), -2.8973, 2.8973, 87.0,
        3.228604, (2.7518e-02, 3.9252e-02, -6.6502e-02),
        (0.037242, -0.004761, -0.011396, 0.036155, -0.012805, 0.01083),
        capsules=(((0.0, 0.0, -0.22), (0.0, 0.0, -0.07), 0.09),), **_LARGE,
    ),
    PandaLink(
        (0.0825, 0.0, 0.0), (HALF_PI, 0.0, 0.0), -3.0718, -0.0698, 87.0,
        3.587895, (-5.317e-02, 1.04419e-01, 2.7454e-02),
        (0.025853, 0.007796, -0.001332, 0.019552, 0.008641, 0.028323),
        capsules=(((0.0, 0.0, -0.06), (0.0, 0.0, 0.06), 0.09),), **_LARGE,
    ),
    PandaLink(
        (-0.0825, 0.384, 0.0), (-HALF_PI, 0.0, 0.0), -2.8973, 2.8973, 12.0,
        1.225946, (-1.1953e-02, 4.1065e-02, -3.8437e-02),
        (0.035549, -0.002117, -0.004037, 0.029474, 0.000229, 0.008627),
        capsules=(
            ((0.0, 0.0, -0.31), (0.0, 0.0, -0.21), 0.09),
            ((0.0, 0.08, -0.2), (0.0, 0.08, -0.06), 0.055),
        ),
        **_SMALL,
    ),
    PandaLink(
        (0.0, 0.0, 0.0), (HALF_PI, 0.0, 0.0), -0.0175, 3.7525, 12.0,
        1.666555, (6.0149e-02, -1.4117e-02, -1.0517e-02),
        (0.001964, 0.000109, -0.001158, 0.004354, 0.000341, 0.005433),
        capsules=(((0.0, 0.0, -0.07), (0.0, 0.0, 0.01), 0.08),), **_SMALL,
    ),
    PandaLink(
        (0.088, 0.0, 0.0), (HALF_PI, 0.0, 0.0), -2.8973, 2.8973, 12.0,
        0.735522, (1.0517e-02, -4.252e-03, 6.1597e-02),
        (0.012516, -0.000428, -0.001196, 0.010027, -0.000741, 0.004815),
        capsules=(
            ((0.0, 0.0, -0.06), (0.0, 0.0, 0.08), 0.07),
            ((0.036464466, 0.036464466, 0.09), (0.043535534, 0.043535534, 0.09), 0.045),
        ),
        **_SMALL,
    ),
)  # fmt: skip
"""Links 1..7 in order (``panda_joint{i}`` → ``panda_link{i}``)."""

FLANGE_OFFSET = 0.107
"""Link 7's origin to the flange (``panda_joint8``) along link 7's z axis [m]."""
HAND_RPY: Vec3 = (0.0, 0.0, -0.7853981633974483)
"""The hand frame in the flange frame (``panda_hand_joint``) [rad]."""
HAND_MASS = 0.73
"""[kg]"""
HAND_COM: Vec3 = (-0.01, 0.0, 0.03)
"""In the hand frame [m]."""
HAND_INERTIA: Inertia6 = (0.001, 0.0, 0.0, 0.0025, 0.0, 0.0017)
HAND_CAPSULE: Capsule = ((0.0, -0.075, 0.03), (0.0, 0.075, 0.03), 0.05)
"""In the hand frame."""
TOOL_LENGTH = 0.1034
"""Flange to the grip point along the tool's z axis: the hand's TCP (``panda_hand_tcp_joint``) [m]."""
TOOL_YAW = np.pi
"""The tool frame is the flange frame turned by this about z [rad] (J7 mid-range at home; see the docstring)."""

POSTURE = (0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.0)
"""Null-space target of the home IK [rad]: elbow up (J4 < 0 always on the Panda), wrist bent down (J6 > 0), joints
1, 3, 5, 7 centred. The LWR's posture (J4 = +1.6 rad) is outside the Panda's J4 range: a scene must use this one."""


def compute_rotation_rpy(rpy: Vec3) -> np.ndarray:
    """R = R_z(yaw) R_y(pitch) R_x(roll), the URDF convention."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return Rz @ Ry @ Rx


def _mat_to_quat(rot: np.ndarray) -> list[float]:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot, dtype=float).reshape(-1))
    return list(quat)


def inertia_matrix(inertia: Inertia6) -> np.ndarray:
    """The symmetric 3×3 matrix of (ixx, ixy, ixz, iyy, iyz, izz)."""
    ixx, ixy, ixz, iyy, iyz, izz = inertia
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def compute_tool_inertial() -> tuple[np.ndarray, np.ndarray]:
    """The hand's centre of mass [m] and 3×3 inertia [kg·m²] in the tool frame."""
    R_tool_hand = compute_rotation_rpy((0.0, 0.0, -TOOL_YAW)) @ compute_rotation_rpy(HAND_RPY)
    return R_tool_hand @ np.asarray(HAND_COM), R_tool_hand @ inertia_matrix(HAND_INERTIA) @ R_tool_hand.T


def compute_arm_mass() -> float:
    """Total mass of one arm including base and hand [kg]."""
    return BASE_MASS + sum(link.mass for link in PANDA_LINKS) + HAND_MASS


def _add_capsules(body: mujoco.MjsBody, name: str, capsules, rgba) -> None:
    for n, (start, end, radius) in enumerate(capsules):
        body.add_geom(
            name=f"{name}_geom" if n == 0 else f"{name}_geom{n + 1}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[radius, 0.0, 0.0],
            fromto=[*start, *end],
            mass=0.0,
            rgba=list(rgba),
            contype=ROBOT_CONTYPE,
            conaffinity=ROBOT_CONAFFINITY,
        )


def add_arm(spec: mujoco.MjSpec, parent: mujoco.MjsBody, prefix: str, pos, quat) -> mujoco.MjsBody:
    """Add one Panda under ``parent`` at ``pos``/``quat`` (its base frame, ``panda_link0``); return its tool body.

    ``spec.compiler.degree`` must be true: joint ranges are written in degrees.

    Elements are named ``{prefix}base``, ``{prefix}link1..7``, ``{prefix}tool`` (bodies), ``{prefix}j1..7`` (joints),
    ``{prefix}j1..7_motor`` (torque actuators), ``{prefix}wrist`` (F/T site at the flange), ``{prefix}ee`` (grip
    point, the hand's TCP on the J7 axis), ``{prefix}wrist_force`` and ``{prefix}wrist_torque`` (sensors at the
    wrist site).
    """
    white, grey = (0.92, 0.92, 0.92, 1.0), (0.25, 0.25, 0.28, 1.0)
    base = parent.add_body(name=f"{prefix}base", pos=list(pos), quat=list(quat))
    set_body_inertia(base, BASE_MASS, BASE_COM, inertia_matrix(BASE_INERTIA))
    _add_capsules(base, f"{prefix}base", BASE_CAPSULES, white)
    body = base
    for i, link in enumerate(PANDA_LINKS, start=1):
        body = body.add_body(
            name=f"{prefix}link{i}", pos=list(link.xyz), quat=_mat_to_quat(compute_rotation_rpy(link.rpy))
        )
        set_body_inertia(body, link.mass, link.com, inertia_matrix(link.inertia))
        _add_capsules(body, f"{prefix}link{i}", link.capsules, grey if i == N_JOINTS else white)
        add_driven_joint(spec, body, f"{prefix}j{i}", (0.0, 0.0, 1.0), np.rad2deg([link.lower, link.upper]),
                         link.armature, link.damping, link.effort)
    tool = body.add_body(
        name=f"{prefix}tool",
        pos=[0.0, 0.0, FLANGE_OFFSET],
        quat=_mat_to_quat(compute_rotation_rpy((0.0, 0.0, TOOL_YAW))),
    )
    com, inertia = compute_tool_inertial()
    set_body_inertia(tool, HAND_MASS, com, inertia)
    R_tool_hand = compute_rotation_rpy((0.0, 0.0, -TOOL_YAW)) @ compute_rotation_rpy(HAND_RPY)
    start, end, radius = HAND_CAPSULE
    _add_capsules(tool, f"{prefix}tool", [(R_tool_hand @ start, R_tool_hand @ end, radius)], grey)
    add_wrist_and_grip(spec, tool, prefix, TOOL_LENGTH)
    return tool


def build_arm_spec() -> mujoco.MjSpec:
    """The arm alone, base fixed at the world origin (``models/panda.xml``): for viewing and the agreement tests."""
    return build_standalone_spec("panda", add_arm)


def build_arm_xml() -> str:
    """The arm alone as MJCF text, exactly as written to ``models/panda.xml``."""
    return build_arm_spec().to_xml()


def _add_panda(spec: mujoco.MjSpec, parent: mujoco.MjsBody, prefix: str, pos, quat) -> mujoco.MjsBody:
    return add_arm(spec, parent, prefix, pos, quat)


def _make_arm_model():
    from models.arms import ArmModel

    return ArmModel(
        name="panda",
        description="Franka Emika Panda (example-robot-data 6.0.0 URDF; Gaz et al. 2019 identified inertias)",
        n_joints=N_JOINTS,
        posture=POSTURE,
        tool_length=TOOL_LENGTH,
        add=_add_panda,
    )


ARM = _make_arm_model()
"""The registry entry (``models.arms.get_arm("panda")``)."""


def main() -> int:
    """``python -m models.arms.panda`` writes ``models/panda.xml`` (``build_arm_xml``)."""
    from pathlib import Path

    from coopsim.atomic import write_text_atomic

    path = Path(__file__).resolve().parents[1] / "panda.xml"
    write_text_atomic(path, build_arm_xml())
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
