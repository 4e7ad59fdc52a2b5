"""Scene builder: N arms on a planar mobile platform, optionally holding one object, written as plain MJCF.

``python -m models.build`` regenerates the committed model files: each built-in arm model alone (``models/<arm>.xml``
for every name of :data:`models.arms.ARMS`) and the scene of every built-in scenario (``models/scene_<scenario>.xml``,
from :data:`models.layout.BUILT_IN_LAYOUTS`); ``--check`` only compares them with what the builder makes now and
exits 1 on a difference. A layout that is not a built-in's (a scenario file's own team) is built on demand into a
cache folder by :func:`find_scene_file`, so that MuJoCo and Pinocchio read it from a file as they read the built-ins.

Layout of every scene, designed for Pinocchio's MJCF reader (first body under ``<worldbody>`` only, no ``<frame>``,
no ``<include>``, several joints in one body merged into one composite joint):

    worldbody
      platform_xstage   slide  platform_x    (5 kg carriage; bodies with a joint must have mass in MuJoCo)
        platform_ystage slide  platform_y    (5 kg carriage)
          platform      hinge  platform_yaw  (80 kg base; the arms are mounted on its top)
            armK_base → armK_link1..J (armK_j1..J) → armK_tool (sites armK_wrist, armK_ee)
      floor (a plain geom of the world body, which Pinocchio ignores), light

The platform joints are nested bodies rather than three joints in one body, so that each joint keeps its own name
in Pinocchio. Each is driven by a velocity servo (``platform_x_vel``, ``platform_y_vel``, ``platform_yaw_vel``).
Each arm's base sits on the platform top at its mount (x, y), turned by the mount's yaw (and tilted by the layout's
``mount_tilts``); the arms may be of different models and joint counts.

The object hangs from every grip point through an unactuated hinge about the object's vertical (the tool axis when
the tool points down): the object body is a child of arm 1's tool through ``{obj}_arm1_yaw``; at every other arm k a
small grip body ``{obj}_armK_grip`` (hinge ``{obj}_armK_yaw``) is tied to the object by two site-based ``connect``
equalities 5 cm apart on that vertical (``{obj}_armK_connect_a``/``_b``): together a yaw hinge closing the loop.
What the object itself is comes from its kind (:mod:`models.objects`: the bar with its axial force gauge
``bar_axial``, the plate, the box).
"""

from __future__ import annotations

import argparse
import functools
import hashlib
import importlib.metadata
import re
import sys
import tempfile
from pathlib import Path

import mujoco
import numpy as np

from coopsim.atomic import write_text_atomic
from coopsim.errors import ConfigError
from models import home
from models.arms import ARMS, build_standalone_spec, get_arm
from models.layout import BUILT_IN_LAYOUTS, SceneLayout, rotation_z
from models.objects import GripFrame, get_object_kind

MODELS_DIR = Path(__file__).resolve().parent
TIMESTEP = 0.001
"""[s]"""
EQ_SOLREF = (0.002, 1.0)
"""Equality time constant [s] and damping ratio: 0.002 cuts the static violation from ~1e-4 m (MuJoCo's default
0.02) to ~1e-6 m."""
EQ_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)
"""Stiffer than MuJoCo's default (0.9, 0.95, ...), and so written into the file."""
GRIP_MASS = 0.05
"""The small hinged grip body on the tool of every arm but the first [kg]."""
CONNECT_HALF_SPACING = 0.025
"""The two connects of a closure sit ±2.5 cm from the grip point on the vertical [m]."""
PLATFORM_MASS = 80.0
CARRIAGE_MASS = 5.0
PLATFORM_HALF_SIZE = (0.30, 0.45, 0.215)
"""The base box, its top at ``PLATFORM_TOP`` and its bottom 2 cm above the floor [m]."""
PLATFORM_TOP = 0.45
"""Height of the arms' mounting flanges above the floor [m]. With the grip points at 1.0 m the shoulders (joint 2,
0.76 m) sit 0.42 m below the wrist centres (1.178 m), so that the wrist can come over the shoulder without folding
the elbow past its limit: measured by the sweep in ``tests/test_models.py``, every arm keeps ≥ 4° joint margin when
the formation moves ±0.3 m along x or y or turns ±45° relative to the platform (heights 0.38–0.87 m and reaches
0.30–0.55 m were searched; this pair had the best worst-case margin)."""
PLATFORM_KV = (2000.0, 2000.0, 300.0)
"""Velocity-servo gains x, y [N·s/m] and yaw [N·m·s/rad]."""
PLATFORM_CTRL = (2.0, 2.0, 2.0)
"""Velocity command limits x, y [m/s] and yaw [rad/s]."""


def _quat_z(yaw: float) -> np.ndarray:
    return np.array([np.cos(0.5 * yaw), 0.0, 0.0, np.sin(0.5 * yaw)])


def _mat_to_quat(rot: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rot).reshape(-1))
    return quat


def _add_platform(spec: mujoco.MjSpec, parent: mujoco.MjsBody, prefix: str, half_size) -> mujoco.MjsBody:
    """One holonomic base under ``parent``: bodies ``{prefix}_xstage`` → ``{prefix}_ystage`` → ``{prefix}`` with the
    slides ``{prefix}_x``, ``{prefix}_y`` and the hinge ``{prefix}_yaw``, a box ``{prefix}_geom`` of ``half_size``
    (x, y, z) [m] with its top at ``PLATFORM_TOP``, and the velocity servos ``{prefix}_x_vel`` ... (gains
    ``PLATFORM_KV``, limits ``PLATFORM_CTRL``). Returns the base body (the arms' parent)."""
    slide, hinge = mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE
    xstage = parent.add_body(
        name=f"{prefix}_xstage", mass=CARRIAGE_MASS, inertia=[0.1, 0.1, 0.1], ipos=[0.0, 0.0, 0.1]
    )
    xstage.explicitinertial = True
    xstage.add_joint(name=f"{prefix}_x", type=slide, axis=[1.0, 0.0, 0.0])
    ystage = xstage.add_body(
        name=f"{prefix}_ystage", mass=CARRIAGE_MASS, inertia=[0.1, 0.1, 0.1], ipos=[0.0, 0.0, 0.1]
    )
    ystage.explicitinertial = True
    ystage.add_joint(name=f"{prefix}_y", type=slide, axis=[0.0, 1.0, 0.0])
    platform = ystage.add_body(name=prefix)
    platform.add_joint(name=f"{prefix}_yaw", type=hinge, axis=[0.0, 0.0, 1.0])
    hx, hy, hz = half_size
    platform.mass = PLATFORM_MASS
    platform.ipos = [0.0, 0.0, PLATFORM_TOP - hz]
    platform.inertia = [
        PLATFORM_MASS * (4 * hy**2 + 4 * hz**2) / 12,
        PLATFORM_MASS * (4 * hx**2 + 4 * hz**2) / 12,
        PLATFORM_MASS * (4 * hx**2 + 4 * hy**2) / 12,
    ]
    platform.explicitinertial = True
    platform.add_geom(
        name=f"{prefix}_geom",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hx, hy, hz],
        pos=[0.0, 0.0, PLATFORM_TOP - hz],
        mass=0.0,
        rgba=[0.3, 0.32, 0.36, 1.0],
        contype=0,
        conaffinity=0,
    )  # the slides carry it: no floor contact, no friction
    for joint, kv, limit in zip(
        (f"{prefix}_x", f"{prefix}_y", f"{prefix}_yaw"), PLATFORM_KV, PLATFORM_CTRL, strict=True
    ):
        act = spec.add_actuator(
            name=f"{joint}_vel", target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT, ctrlrange=[-limit, limit]
        )
        act.set_to_velocity(kv=kv)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    return platform


def name_bases(n_bases: int) -> tuple[str, ...]:
    """The name prefix of each base's bodies, joints and servos: ``("platform",)`` for one base (today's names),
    ``("base0", "base1", ...)`` for several."""
    return ("platform",) if n_bases == 1 else tuple(f"base{b}" for b in range(n_bases))


def _add_bases(spec: mujoco.MjSpec, layout: SceneLayout) -> list[mujoco.MjsBody]:
    """The layout's bases: one is today's platform, the first body of the world; several hang under a jointless root
    ``bases`` at the origin (Pinocchio reads only the first body under the world body, and ignores a jointless
    root's pose), each a square of half side ``layout.base_footprint``, as separate bodies."""
    if layout.n_bases == 1:
        return [_add_platform(spec, spec.worldbody, "platform", PLATFORM_HALF_SIZE)]
    root = spec.worldbody.add_body(name="bases")
    half = (layout.base_footprint, layout.base_footprint, PLATFORM_HALF_SIZE[2])
    return [_add_platform(spec, root, prefix, half) for prefix in name_bases(layout.n_bases)]


def _add_closure(
    spec: mujoco.MjSpec,
    obj_body: mujoco.MjsBody,
    obj_name: str,
    tool: mujoco.MjsBody,
    k: int,
    R_tool_obj: np.ndarray,
    p_obj_grip: np.ndarray,
    tool_length: float,
) -> None:
    """Tie the object to arm k's grip point: a hinged small body on the tool, two connects on its vertical axis."""
    # ipos is not zero because MjSpec.to_xml drops an <inertial> whose pos is exactly zero
    grip = tool.add_body(
        name=f"{obj_name}_arm{k}_grip",
        pos=[0.0, 0.0, tool_length],
        quat=_mat_to_quat(R_tool_obj),
        mass=GRIP_MASS,
        inertia=[2e-5, 2e-5, 2e-5],
        ipos=[0.0, 0.0, 0.01],
    )
    grip.add_joint(name=f"{obj_name}_arm{k}_yaw", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 0.0, 1.0])
    grip.add_geom(
        name=f"{obj_name}_arm{k}_grip_geom",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.025, 0.03, 0.0],
        mass=0.0,
        rgba=[0.9, 0.8, 0.2, 1.0],
        contype=0,
        conaffinity=0,
    )
    for tag, dz in (("a", CONNECT_HALF_SPACING), ("b", -CONNECT_HALF_SPACING)):
        grip.add_site(name=f"{obj_name}_arm{k}_grip_{tag}", pos=[0.0, 0.0, dz], size=[0.006, 0.0, 0.0])
        obj_body.add_site(
            name=f"{obj_name}_arm{k}_{tag}", pos=list(p_obj_grip + [0.0, 0.0, dz]), size=[0.006, 0.0, 0.0]
        )
        spec.add_equality(
            name=f"{obj_name}_arm{k}_connect_{tag}",
            type=mujoco.mjtEq.mjEQ_CONNECT,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            name1=f"{obj_name}_arm{k}_{tag}",
            name2=f"{obj_name}_arm{k}_grip_{tag}",
            solref=list(EQ_SOLREF),
            solimp=list(EQ_SOLIMP),
        )


def _add_object(spec: mujoco.MjSpec, layout: SceneLayout, tools: list[mujoco.MjsBody]) -> None:
    """The object's frame (origin at grip 1, z up, x towards grip 2: a yaw only), its root body on arm 1's grip point
    through ``{kind}_arm1_yaw``, the kind's own bodies (:mod:`models.objects`), and the closures of arms 2..N."""
    obj = layout.obj
    kind = get_object_kind(obj.kind)
    grips = np.asarray(layout.grips)
    delta = grips[1] - grips[0]
    R_world_obj = rotation_z(np.arctan2(delta[1], delta[0]))
    R_tool1_obj = layout.tool_rotation_home(0).T @ R_world_obj
    p_obj = (grips - grips[0]) @ R_world_obj  # grip points in the object frame
    tool_lengths = [layout.arm_model(k).tool_length for k in range(layout.n_arms)]
    root = tools[0].add_body(name=obj.kind, pos=[0.0, 0.0, tool_lengths[0]], quat=_mat_to_quat(R_tool1_obj))
    root.add_joint(name=f"{obj.kind}_arm1_yaw", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 0.0, 1.0])
    tool_axes = np.array([R_world_obj.T @ layout.tool_rotation_home(k)[:, 2] for k in range(layout.n_arms)])
    try:
        closure_body, p_closure = kind.add(spec, root, GripFrame(p_obj, tool_axes), obj)
    except ConfigError as exc:
        raise ConfigError(f"layout {layout.name!r}: {exc}") from exc
    for k in range(1, layout.n_arms):
        R_toolk_obj = layout.tool_rotation_home(k).T @ R_world_obj
        _add_closure(spec, closure_body, obj.kind, tools[k], k + 1, R_toolk_obj, p_closure[k], tool_lengths[k])


def _build_spec_without_key(layout: SceneLayout) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.modelname = layout.name
    spec.compiler.degree = True
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    bases = _add_bases(spec, layout)
    tools = []
    for k, (mx, my, myaw) in enumerate(layout.mounts):
        quat = _quat_z(myaw) if not any(layout.mount_tilts[k]) else _mat_to_quat(layout.compute_mount_rotation(k))
        parent = bases[layout.arm_bases[k]]
        tools.append(layout.arm_model(k).add(spec, parent, f"arm{k + 1}_", [mx, my, PLATFORM_TOP], list(quat)))
    if layout.obj is not None:
        _add_object(spec, layout, tools)
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[6.0, 6.0, 0.05],
        rgba=[0.8, 0.8, 0.78, 1.0],
        contype=1,
        conaffinity=3,
    )
    spec.worldbody.add_light(
        name="light", pos=[0.0, 0.0, 4.0], dir=[0.0, 0.0, -1.0], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    )
    return spec


def solve_home(model: mujoco.MjModel, layout: SceneLayout) -> tuple[np.ndarray, np.ndarray]:
    """(qpos, ctrl) of the ``home`` keyframe: each base at its home (the platform at ``platform_home``), each ee site
    on its grip point with the tool as ``layout.tool_rotation_home`` says, object joints at zero, arm motors holding
    the configuration (``compute_holding_qfrc``)."""
    data = mujoco.MjData(model)
    for prefix, pose in zip(name_bases(layout.n_bases), layout.base_poses, strict=True):
        for axis, value in zip(("x", "y", "yaw"), pose, strict=True):
            data.qpos[model.joint(f"{prefix}_{axis}").qposadr[0]] = value
    for k in range(layout.n_arms):
        qpos_adr, dof_adr = home.find_arm_addresses(model, k, layout.joint_counts[k])
        try:
            q = home.solve_arm_ik(
                model,
                data,
                qpos_adr,
                dof_adr,
                model.site(f"arm{k + 1}_ee").id,
                np.asarray(layout.grips[k]),
                layout.tool_rotation_home(k),
                np.asarray(layout.postures[k]),
            )
        except ConfigError as exc:
            raise ConfigError(f"layout {layout.name!r}: team.grips[{k}] = {list(layout.grips[k])}: {exc}") from exc
        limits = model.jnt_range[model.dof_jntid[dof_adr]]
        outside = [i for i in range(len(q)) if not limits[i, 0] < q[i] < limits[i, 1]]
        if outside:
            i = outside[0]
            raise ConfigError(
                f"layout {layout.name!r}: team.grips[{k}] = {list(layout.grips[k])}: the home IK of arm {k + 1} "
                f"({layout.arms[k]}) reaches it only with joint j{i + 1} at {np.degrees(q[i]):.1f}°, outside its "
                f"range [{np.degrees(limits[i, 0]):.1f}°, {np.degrees(limits[i, 1]):.1f}°]: move the grip point or "
                "give a team.postures hint"
            )
        data.qpos[qpos_adr] = q
    qpos = data.qpos.copy()
    mujoco.mj_forward(model, data)
    object_body = model.body(layout.obj.kind).id if layout.obj is not None else None
    ee_ids = np.array([model.site(f"arm{k + 1}_ee").id for k in range(layout.n_arms)])
    qfrc = home.compute_holding_qfrc(model, data, object_body, ee_ids, home.find_closures(model))
    ctrl = np.zeros(model.nu)
    for k in range(layout.n_arms):
        _, dof_adr = home.find_arm_addresses(model, k, layout.joint_counts[k])
        for i, dof in enumerate(dof_adr, start=1):
            ctrl[model.actuator(f"arm{k + 1}_j{i}_motor").id] = qfrc[dof]
    return qpos, ctrl


def build_scene_spec(layout: SceneLayout) -> mujoco.MjSpec:
    """The scene's MjSpec, ``home`` keyframe included."""
    spec = _build_spec_without_key(layout)
    qpos, ctrl = solve_home(spec.compile(), layout)
    spec.add_key(name="home", time=0.0, qpos=qpos, qvel=np.zeros(len(qpos)), ctrl=ctrl)
    return spec


def build_scene_xml(layout: SceneLayout) -> str:
    """The scene as MJCF text, exactly as written to ``models/<layout.name>.xml``."""
    return build_scene_spec(layout).to_xml()


def build_arm_xml(name: str = "lwr") -> str:
    """One arm model alone as MJCF text (``models/<name>.xml``), base fixed at the world origin; ConfigError listing
    the arm models if ``name`` is none of them."""
    return build_standalone_spec(name, get_arm(name).add).to_xml()


def build_all() -> dict[str, str]:
    """File name → MJCF text of every committed model file."""
    return {
        **{f"{name}.xml": build_arm_xml(name) for name in ARMS},
        **{f"{layout.name}.xml": build_scene_xml(layout) for layout in BUILT_IN_LAYOUTS.values()},
    }


def hash_layout(layout: SceneLayout) -> str:
    """A short digest of a layout (every field, floats by repr) and of the builder (:func:`fingerprint_builder`):
    the cache key of a built-on-demand scene, so that a scene built by another version of coopsim, MuJoCo or
    example-robot-data is built again instead of read from the cache."""
    return hashlib.sha256(repr(layout).encode() + fingerprint_builder().encode()).hexdigest()[:16]


#: the files of models/ that the builder reads or is (its code, the arms' and objects' definitions and assets)
_BUILDER_SUFFIXES = frozenset({".py", ".toml", ".xml", ".urdf", ".stl", ".obj"})


@functools.lru_cache(maxsize=1)
def fingerprint_builder() -> str:
    """A digest of what makes a scene file besides its layout: every file of ``models/`` the builder reads or is
    (the scene files it writes, ``scene_*.xml``, aside), and the versions of MuJoCo and example-robot-data. Read
    once per process (~5 ms)."""
    digest = hashlib.sha256()
    for path in sorted(MODELS_DIR.rglob("*")):
        if path.suffix in _BUILDER_SUFFIXES and path.is_file() and not path.name.startswith("scene_") and \
                "__pycache__" not in path.parts:
            digest.update(path.relative_to(MODELS_DIR).as_posix().encode() + b"\0" + path.read_bytes())
    for package in ("mujoco", "example-robot-data"):
        try:
            digest.update(f"{package} {importlib.metadata.version(package)}".encode())
        except importlib.metadata.PackageNotFoundError:
            digest.update(f"{package} absent".encode())
    return digest.hexdigest()[:16]


def find_scene_file(layout: SceneLayout, cache_dir: Path | None = None) -> Path:
    """The MJCF file of ``layout``: the committed ``models/<name>.xml`` if it is a built-in's layout, else the file
    built from it into ``cache_dir`` (default ``$TMPDIR/coopsim-scenes``; written once, atomically, named by
    :func:`hash_layout`). Raises ConfigError if the layout cannot be built (e.g. a grip point out of reach)."""
    for built_in in BUILT_IN_LAYOUTS.values():
        if built_in == layout:
            return MODELS_DIR / f"{layout.name}.xml"
    folder = Path(cache_dir) if cache_dir is not None else Path(tempfile.gettempdir()) / "coopsim-scenes"
    path = folder / f"{layout.name}-{hash_layout(layout)}.xml"
    if not path.is_file():
        write_text_atomic(path, build_scene_xml(layout))
    return path


NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
"""A number in MJCF text."""


def find_model_text_difference(committed: str, built: str) -> str | None:
    """Where the MJCF text ``built`` differs from ``committed`` beyond the writer's last digit, or None.

    The text between numbers must be the same; each number agrees to rtol 1e-5, one unit of the 6 significant
    digits MuJoCo's writer keeps (a unit of the 6th digit is at most 1e-5 of the value), and atol 1e-12 (a value
    that is 0 in exact arithmetic, written as a rounding residue). The committed files were written on one CPU;
    another's OpenBLAS kernels sum in another order (the home pose's IK, the holding torques' Jᵀf), which moves the
    last bits and can tip a 6th digit: four_arm_box's ctrl -2.27101 is -2.27102 with OPENBLAS_CORETYPE=Sandybridge.
    """
    lines_a, lines_b = committed.splitlines(), built.splitlines()
    if len(lines_a) != len(lines_b):
        return f"{len(lines_b)} lines against {len(lines_a)}"
    for row, (a, b) in enumerate(zip(lines_a, lines_b, strict=True)):
        if NUMBER.split(a) != NUMBER.split(b):
            return f"line {row + 1}: {b!r} against {a!r}"
        x, y = (np.array([float(n) for n in NUMBER.findall(line)]) for line in (a, b))
        if not np.allclose(y, x, rtol=1e-5, atol=1e-12):
            k = int(np.flatnonzero(~np.isclose(y, x, rtol=1e-5, atol=1e-12))[0])
            return f"line {row + 1}, number {k + 1}: {float(y[k])!r} against {float(x[k])!r}"
    return None


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check`` compare) every committed model file; 1 if a file is out of date, else 0."""
    parser = argparse.ArgumentParser(prog="python -m models.build", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=Path, default=MODELS_DIR, help="directory to write into (default: models/)"
    )
    parser.add_argument("--check", action="store_true", help="compare with the files instead of writing them")
    args = parser.parse_args(argv)
    stale = []
    files = build_all()
    for name, text in files.items():
        path = args.out / name
        if args.check:
            # to the writer's last digit: the files were written on one CPU, another sums in another order
            if not path.exists() or find_model_text_difference(path.read_text(encoding="utf-8"), text) is not None:
                stale.append(name)
        else:
            write_text_atomic(path, text)
            print(f"wrote {path}")
    if stale:
        print(f"out of date: {', '.join(stale)} (run python -m models.build)", file=sys.stderr)
        return 1
    if args.check:
        print(f"up to date: {len(files)} model files in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
