"""An arm model from a URDF and one table of the facts a URDF lacks: the arm interface of :mod:`models.arms`.

One table (``[arms.<name>]`` in a scenario file, or a table of ``models/arms/builtin_arms.toml``) makes an arm::

    [arms.my_ur5]
    urdf = "robots/ur5.urdf"          # a path (relative to the scenario file), or instead:
    # example_robot_data = "ur5"      # a robot of the installed example-robot-data (models.arms.catalog)
    flange_link = "tool0"             # the URDF link whose frame is the flange: the F/T sensor's site
    tool_length = 0.12                # flange → grip point along the tool's z axis [m]
    posture_deg = [0, -60, 100, -130, -90, 0]   # home posture hint [deg]: the home IK's start and null-space target
    # optional:
    base_link = "base_link"           # default: the URDF's root link
    tool_rpy_deg = [0, 0, 0]          # the tool frame in the flange frame (roll, pitch, yaw about fixed x, y, z) [deg];
                                      # its z axis must be the last joint's axis
    tool_mass = 0.5                   # a uniform cylinder flange → grip point [kg], added to what the URDF fixes
    tool_radius = 0.03                # beyond the flange (the Panda's hand) [m]
    armature = 0.1                    # reflected rotor inertia per joint [kg·m²]: one number or one per joint
                                      # (default 0: a URDF has none)
    damping = [0.5, 0.5, 0.5, 0.1, 0.1, 0.1]   # viscous friction [N·m·s/rad] (default: the URDF's <dynamics damping>)
    torque_limits = [150, 150, 150, 28, 28, 28]  # [N·m] (default: the URDF's <limit effort>)
    link_radius = 0.04                # capsule radius for a link whose mesh cannot be read [m]
    description = "..."

What the MJCF arm then is: :mod:`models.arms.urdf` (bodies, inertias, collision geometry) and the naming convention of
:mod:`models.arms` (``{prefix}base``, ``link1..J``, ``tool``; joints ``j1..J`` with their torque motors; the
``wrist`` site and its force/torque sensors at the flange; the ``ee`` grip site at (0, 0, ``tool_length``) in the
tool frame). Joint ranges are the URDF's, torque limits its ``effort``.
"""

from __future__ import annotations

import functools
import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from coopsim.checks import check_number, check_table, read_table
from coopsim.errors import ConfigError
from models.arms.catalog import find_example_robot_urdf
from models.arms.frames import Inertial, Transform, compute_rotation_rpy, merge_inertials
from models.arms.interface import (
    ROBOT_CONAFFINITY,
    ROBOT_CONTYPE,
    ArmModel,
    add_driven_joint,
    add_wrist_and_grip,
    set_body_inertia,
)
from models.arms.urdf import UrdfArm, read_urdf_arm
from models.arms.urdf_geoms import Geom

if TYPE_CHECKING:
    import mujoco

LINK_RGBA = (0.92, 0.92, 0.92, 1.0)
LAST_RGBA = (0.25, 0.25, 0.28, 1.0)
"""The last link and the tool are darker."""
TABLE_KEYS = ("urdf", "example_robot_data", "flange_link", "tool_length", "posture_deg", "base_link", "tool_rpy_deg",
              "tool_mass", "tool_radius", "armature", "damping", "torque_limits", "link_radius", "description")


@dataclass(frozen=True)
class UrdfArmSpec:
    """One URDF arm's table, validated (see the module docstring; angles here in [rad]). Per-joint values are
    expanded to one per joint; ``urdf_sha256`` is the URDF's digest, so that a scene built from an edited URDF is
    not taken from a cache."""

    name: str
    urdf: str
    flange_link: str
    tool_length: float
    posture: tuple[float, ...]
    base_link: str | None = None
    tool_rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tool_mass: float = 0.0
    tool_radius: float = 0.03
    armature: float | tuple[float, ...] = 0.0
    damping: float | tuple[float, ...] | None = None
    torque_limits: tuple[float, ...] | None = None
    link_radius: float = 0.04
    description: str = ""
    urdf_sha256: str = ""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        where = f"arms.{self.name}"
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"arms: expected a non-empty arm name; received {self.name!r}")
        path = Path(self.urdf)
        if not path.is_file():
            raise ConfigError(f"{where}.urdf: no file at {path}")
        set_(self, "urdf", str(path.resolve()))
        set_(self, "urdf_sha256", hashlib.sha256(path.read_bytes()).hexdigest()[:16])
        check_number(self.tool_length, f"{where}.tool_length", 0.0)
        check_number(self.tool_mass, f"{where}.tool_mass", 0.0)
        check_number(self.tool_radius, f"{where}.tool_radius", 0.0, strict=True)
        check_number(self.link_radius, f"{where}.link_radius", 0.0, strict=True)
        if self.tool_mass > 0.0 and self.tool_length == 0.0:
            raise ConfigError(f"{where}: tool_mass {self.tool_mass} kg needs tool_length > 0 (the tool is a "
                              "cylinder from the flange to the grip point)")
        set_(self, "tool_rpy", _numbers(self.tool_rpy, 3, f"{where}.tool_rpy_deg"))
        try:
            arm = read_arm(self)
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from exc
        n = len(arm.hinges)
        set_(self, "posture", _numbers(self.posture, n, f"{where}.posture_deg"))
        set_(self, "armature", _per_joint(self.armature, n, f"{where}.armature"))
        damping = tuple(h.damping for h in arm.hinges) if self.damping is None else self.damping
        set_(self, "damping", _per_joint(damping, n, f"{where}.damping"))
        limits = tuple(h.effort for h in arm.hinges) if self.torque_limits is None else self.torque_limits
        set_(self, "torque_limits", _per_joint(limits, n, f"{where}.torque_limits", positive=True))
        for i, (q, h) in enumerate(zip(self.posture, arm.hinges, strict=True)):
            if not h.lower <= q <= h.upper:
                raise ConfigError(f"{where}.posture_deg[{i}] = {math.degrees(q):.1f}° is outside joint "
                                  f"{h.urdf_name!r}'s range [{math.degrees(h.lower):.1f}°, "
                                  f"{math.degrees(h.upper):.1f}°]")
        z_tool = arm.flange.rotate(compute_rotation_rpy(self.tool_rpy))[:, 2]
        if abs(abs(z_tool @ np.asarray(arm.hinges[-1].axis)) - 1.0) > 1e-9:
            raise ConfigError(f"{where}.tool_rpy_deg: the tool's z axis must be the last joint's "
                              f"({arm.hinges[-1].urdf_name}) axis, so that the grip point is on it; with "
                              f"{[round(math.degrees(a), 6) for a in self.tool_rpy]}° it is {np.round(z_tool, 6)} "
                              f"in the last link's frame, the axis {arm.hinges[-1].axis}")

    @property
    def n_joints(self) -> int:
        return len(self.posture)


def _numbers(values, n: int, name: str) -> tuple[float, ...]:
    if isinstance(values, str) or np.ndim(values) != 1 or len(values) != n:
        raise ConfigError(f"{name}: expected {n} numbers; received {values!r}")
    return tuple(check_number(v, f"{name}[{i}]") for i, v in enumerate(values))


def _per_joint(value, n: int, name: str, positive: bool = False) -> tuple[float, ...]:
    values = (value,) * n if np.ndim(value) == 0 else value
    out = _numbers(values, n, name)
    for i, v in enumerate(out):
        check_number(v, f"{name}[{i}]", 0.0, strict=positive)
    return out


@functools.lru_cache(maxsize=64)
def _read_cached(path: str, sha: str, flange: str, base: str | None, link_radius: float) -> UrdfArm:
    return read_urdf_arm(path, flange, base, link_radius)


def read_arm(spec: UrdfArmSpec) -> UrdfArm:
    """The URDF of ``spec`` read into arm bodies (cached per file content and table)."""
    sha = spec.urdf_sha256 or hashlib.sha256(Path(spec.urdf).read_bytes()).hexdigest()[:16]
    return _read_cached(spec.urdf, sha, spec.flange_link, spec.base_link, spec.link_radius)


def build_urdf_arm_spec(name: str, table: Mapping, base_dir: str | Path | None = None) -> UrdfArmSpec:
    """The :class:`UrdfArmSpec` of one arm table (the module docstring's keys; angles in degrees); relative ``urdf``
    paths are relative to ``base_dir`` (default: the working folder). ConfigError naming the key that is wrong."""
    where = f"arms.{name}"
    table = read_table(table, TABLE_KEYS, where, required=("flange_link", "tool_length", "posture_deg"))
    if ("urdf" in table) == ("example_robot_data" in table):
        raise ConfigError(f"{where}: missing key(s) urdf or example_robot_data (exactly one); received "
                          f"{'both' if 'urdf' in table else 'neither'}")
    if "urdf" in table:
        path = Path(str(table["urdf"])).expanduser()
        path = path if path.is_absolute() else Path(base_dir or ".") / path
    else:
        path = find_example_robot_urdf(str(table["example_robot_data"]))
    values = {k: table[k] for k in ("flange_link", "tool_length", "base_link", "tool_mass", "tool_radius",
                                    "armature", "damping", "torque_limits", "link_radius", "description")
              if k in table}
    for key in ("flange_link", "base_link", "description"):
        if key in values and not isinstance(values[key], str):
            raise ConfigError(f"{where}.{key}: expected a string; received {values[key]!r}")
    for key in ("armature", "damping", "torque_limits"):
        if key in values and np.ndim(values[key]) == 1:
            values[key] = tuple(values[key])
    posture = table["posture_deg"]
    if isinstance(posture, str) or np.ndim(posture) != 1:
        raise ConfigError(f"{where}.posture_deg: expected one angle [deg] per joint; received {posture!r}")
    posture = tuple(check_number(v, f"{where}.posture_deg[{i}]") for i, v in enumerate(posture))
    tool_rpy = _numbers(table.get("tool_rpy_deg", (0.0, 0.0, 0.0)), 3, f"{where}.tool_rpy_deg")
    return UrdfArmSpec(name=name, urdf=str(path), posture=tuple(math.radians(v) for v in posture),
                       tool_rpy=tuple(math.radians(v) for v in tool_rpy), **values)


# --- the MJCF arm (MuJoCo only here, when the arm is built: models.arms.interface) --------------------------
def _mat_to_quat(rot: np.ndarray) -> list[float]:
    import mujoco

    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot, dtype=float).reshape(-1))
    return list(quat)


def _pose(T: Transform) -> dict:
    return {"pos": list(T.translation), "quat": [1.0, 0.0, 0.0, 0.0] if T.R is None else _mat_to_quat(T.R)}


def _add_geoms(body: mujoco.MjsBody, name: str, geoms, rgba) -> None:
    import mujoco

    for n, g in enumerate(geoms):
        kind = {"capsule": mujoco.mjtGeom.mjGEOM_CAPSULE, "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
                "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER, "box": mujoco.mjtGeom.mjGEOM_BOX}[g.kind]
        placement = {"fromto": list(g.fromto)} if g.kind == "capsule" else {"pos": list(g.pos)}
        if g.rot is not None and g.kind in ("cylinder", "box"):
            placement["quat"] = _mat_to_quat(g.rot)
        body.add_geom(name=f"{name}_geom" if n == 0 else f"{name}_geom{n + 1}", type=kind,
                      size=[*g.size, *(0.0,) * (3 - len(g.size))], mass=0.0, rgba=list(rgba),
                      contype=ROBOT_CONTYPE, conaffinity=ROBOT_CONAFFINITY, **placement)


def _set_inertial(body: mujoco.MjsBody, inertial: Inertial | None) -> None:
    if inertial is not None:
        set_body_inertia(body, inertial.mass, inertial.com, inertial.inertia)


def compute_tool_cylinder(mass: float, radius: float, length: float) -> Inertial:
    """A solid cylinder from the flange to the grip point, in the tool frame: I_xx = I_yy = m (3 r² + L²) / 12,
    I_zz = m r² / 2 about its centre (0, 0, L/2)."""
    lateral = mass * (3.0 * radius**2 + length**2) / 12.0
    return Inertial(mass, np.array([0.0, 0.0, 0.5 * length]), np.diag([lateral, lateral, 0.5 * mass * radius**2]))


def add_urdf_arm(arm_spec: UrdfArmSpec, spec: mujoco.MjSpec, parent: mujoco.MjsBody, prefix: str, pos,
                 quat) -> mujoco.MjsBody:
    """Add the arm of ``arm_spec`` under ``parent`` at ``pos``/``quat`` (its base frame); return its tool body.
    ``spec.compiler.degree`` must be true (ranges are written in degrees)."""
    arm = read_arm(arm_spec)
    body = parent.add_body(name=f"{prefix}base", pos=list(pos), quat=list(quat))
    _set_inertial(body, arm.bodies[0].inertial)
    _add_geoms(body, f"{prefix}base", arm.bodies[0].geoms, LINK_RGBA)
    n = len(arm.hinges)
    for i, link in enumerate(arm.bodies[1:], start=1):
        body = body.add_body(name=f"{prefix}link{i}", **_pose(link.pose))
        _set_inertial(body, link.inertial)
        _add_geoms(body, f"{prefix}link{i}", link.geoms, LAST_RGBA if i == n else LINK_RGBA)
        hinge = link.hinge
        add_driven_joint(spec, body, f"{prefix}j{i}", hinge.axis, np.rad2deg([hinge.lower, hinge.upper]),
                         arm_spec.armature[i - 1], arm_spec.damping[i - 1], arm_spec.torque_limits[i - 1])
    R_flange_tool = compute_rotation_rpy(arm_spec.tool_rpy) if any(arm_spec.tool_rpy) else None
    tool = body.add_body(name=f"{prefix}tool", **_pose(arm.flange.compose(Transform(None, R_flange_tool))))
    tool_from_flange = Transform(None, None if R_flange_tool is None else R_flange_tool.T)
    parts, geoms = [], []
    for part in arm.tool_parts:
        T = tool_from_flange.compose(part.pose)
        if part.inertial is not None:
            parts.append(part.inertial.moved(T))
        geoms += [g.moved(T) for g in part.geoms]
    if arm_spec.tool_mass > 0.0:
        parts.append(compute_tool_cylinder(arm_spec.tool_mass, arm_spec.tool_radius, arm_spec.tool_length))
        geoms.append(Geom("capsule", (arm_spec.tool_radius,), fromto=np.array([0, 0, 0, 0, 0, arm_spec.tool_length],
                                                                              dtype=float)))
    _set_inertial(tool, merge_inertials(parts))
    _add_geoms(tool, f"{prefix}tool", geoms, LAST_RGBA)
    add_wrist_and_grip(spec, tool, prefix, arm_spec.tool_length)
    return tool


def make_urdf_arm_model(arm_spec: UrdfArmSpec) -> ArmModel:
    """The :class:`~models.arms.ArmModel` of a URDF arm table."""
    arm = read_arm(arm_spec)
    description = arm_spec.description or f"{arm.robot} from {Path(arm_spec.urdf).name} ({len(arm.hinges)} joints)"
    return ArmModel(name=arm_spec.name, description=description, n_joints=len(arm.hinges),
                    posture=arm_spec.posture, tool_length=arm_spec.tool_length,
                    add=functools.partial(add_urdf_arm, arm_spec))


def build_arm_specs(tables: Mapping, base_dir: str | Path | None = None) -> tuple[UrdfArmSpec, ...]:
    """The arm specs of a scenario's ``[arms]`` table (arm name → its table; see the module docstring)."""
    check_table(tables, "arms", "tables [arms.<name>]")
    return tuple(build_urdf_arm_spec(str(name), table, base_dir) for name, table in tables.items())
