"""Recording of one run: preallocated buffers in the loop, then ``run.npz`` and a rerun ``run.rrd``, both atomic.

The loop fills its own preallocated rows and hands a frozen :class:`RunRecord` over at the end. ``run.npz`` holds the record's arrays under the names of
:data:`RUN_FIELDS`; ``run.rrd`` holds a 3-D view (the bodies' simple geometry moving, end-effector and desired paths)
and time series of the distance, the formation error and the internal force, all sent in columns
(``send_columns``: one call per entity, not one per step).

Units: SI throughout — time [s], positions [m], velocities [m/s], forces [N], torques [N·m], angles [rad].
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr

from coopsim.atomic import atomic_path
from coopsim.errors import ConfigError, ShapeError

#: name -> (shape in terms of T rows, N robots, E edges, Q = nq, J = arm joints per robot, doc)
RUN_FIELDS: dict[str, tuple[tuple[str, ...], str]] = {
    "t": (("T",), "time [s]"),
    "xi": (("T", "N", "3"), "grip-point positions ξ_i [m] (world)"),
    "xi_d": (("T", "N", "3"), "desired positions ξ_d,i [m], integrated by the controller"),
    "xi_dot": (("T", "N", "3"), "grip-point velocities ξ̇_i [m/s]"),
    "u": (("T", "N", "6"), "input u_i = [ξ̇_d,i ; f_d,i] [m/s ; N]"),
    "f_int": (("T", "N", "3"), "internal forces f_int,i from the wrist sensors [N] (world, eq. 6)"),
    "f_axial": (("T", "E"), "internal force along each edge from the sensors [N], + = stretch"),
    "f_axial_true": (("T", "E"), "the simulator's ground truth of f_axial [N]: the bar's axial spring-damper, else "
                                 "from f_int_true; NaN without an object"),
    "f_int_true": (("T", "N", "3"), "ground truth of f_int [N] (world, eq. 6 of the forces the simulator transmits "
                                    "between grips and object: arm 1's hinge, the others' connects); NaN without an "
                                    "object"),
    "distance": (("T", "E"), "distance ‖ξ_i − ξ_j‖ of each edge [m]"),
    "q": (("T", "Q"), "MuJoCo qpos"),
    "tau": (("T", "N", "J"), "arm joint torques after clipping [N·m]"),
    "platform": (("T", "3"), "platform pose (x [m], y [m], yaw [rad])"),
    "sensor_true": (("T", "N", "6"), "each wrist sensor's reading as MuJoCo computed it [N, N·m] (sensor frame)"),
    "sensor_measured": (("T", "N", "6"), "what the controller read of it (noise, bias, filter, delay applied)"),
    "disturbance": (("T", "6"), "the push applied on the object in this row's step: force [N], torque about its "
                                "com [N·m] (world)"),
    "platform_command": (("T", "3"), "the velocity sent to the platform's servo (after its limits) [m/s, rad/s]"),
    "platform_velocity": (("T", "3"), "the platform's realised velocity [m/s, rad/s]"),
}
OPTIONAL_FIELDS = ("f_int_true", "sensor_true", "sensor_measured", "disturbance", "platform_command",
                   "platform_velocity")
"""Fields a record made before they existed lacks; they load as NaN."""


@dataclass(frozen=True)
class RunRecord:
    """The recorded arrays of one run (see :data:`RUN_FIELDS`) and its formation edges and rest lengths."""

    t: np.ndarray
    xi: np.ndarray
    xi_d: np.ndarray
    xi_dot: np.ndarray
    u: np.ndarray
    f_int: np.ndarray
    f_axial: np.ndarray
    f_axial_true: np.ndarray
    f_int_true: np.ndarray
    distance: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    platform: np.ndarray
    edges: np.ndarray  # (E, 2) int
    rest_length: np.ndarray  # (E,) [m], the formation's distances at t0
    sensor_true: np.ndarray | None = None
    sensor_measured: np.ndarray | None = None
    disturbance: np.ndarray | None = None
    platform_command: np.ndarray | None = None
    platform_velocity: np.ndarray | None = None

    def __post_init__(self) -> None:
        n_rows = self.t.shape[0]
        sizes = {"T": n_rows, "N": self.xi.shape[1], "E": self.edges.shape[0], "3": 3, "6": 6}
        sizes["Q"] = self.q.shape[1]
        sizes["J"] = self.tau.shape[2]
        for name in OPTIONAL_FIELDS:  # absent (an older record): NaN of the field's shape
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.full(tuple(sizes[d] for d in RUN_FIELDS[name][0]), np.nan))
        for name, (dims, _) in RUN_FIELDS.items():
            expected = tuple(sizes[d] for d in dims)
            got = getattr(self, name).shape
            if got != expected:
                raise ShapeError(f"RunRecord.{name} must have shape {expected} {dims}; received {got}")

    @property
    def formation_error(self) -> np.ndarray:
        """distance − rest length per edge [m], shape (T, E)."""
        return self.distance - self.rest_length


def save_run_npz(path: str | Path, record: RunRecord) -> None:
    """Write ``record`` to ``path`` (``run.npz``) atomically, one array per field plus ``edges`` and ``rest_length``."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **{k.name: getattr(record, k.name) for k in dataclasses.fields(record)})


def load_run_npz(path: str | Path) -> RunRecord:
    """Read a ``run.npz`` written by :func:`save_run_npz`; missing fields are named in the error."""
    with np.load(path) as data:
        names = [k.name for k in dataclasses.fields(RunRecord)]
        missing = [n for n in names if n not in data.files and n not in OPTIONAL_FIELDS]
        if missing:
            raise ConfigError(f"{path} is not a coopsim run file: missing {missing}; it has {sorted(data.files)}")
        return RunRecord(**{n: data[n] for n in names if n in data.files})


# --- rerun ------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BodyShapes:
    """The simple geometry of one body, in the body frame: rerun archetypes to log once, statically."""

    name: str
    archetypes: tuple[rr.AsComponents, ...]


def _rgba8(rgba: np.ndarray) -> list[int]:
    return [int(round(255 * float(c))) for c in rgba]


def describe_body_shapes(model: mujoco.MjModel, body_names: Sequence[str]) -> list[BodyShapes]:
    """Boxes, capsules, cylinders and spheres of the named bodies' visual geoms, as rerun archetypes (body frame)."""
    shapes = []
    for name in body_names:
        body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if body_id < 0:
            raise ConfigError(f"unknown body {name!r} for the 3-D view")
        archetypes: list[rr.AsComponents] = []
        for g in np.flatnonzero(model.geom_bodyid == body_id):
            kind, size = mujoco.mjtGeom(int(model.geom_type[g])), model.geom_size[g]
            pos, quat_wxyz = model.geom_pos[g], model.geom_quat[g]
            quat = rr.Quaternion(xyzw=[*quat_wxyz[1:], quat_wxyz[0]])
            color = [_rgba8(model.geom_rgba[g])]
            if kind == mujoco.mjtGeom.mjGEOM_BOX:
                archetypes.append(rr.Boxes3D(half_sizes=[size], centers=[pos], quaternions=[quat], colors=color))
            elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
                archetypes.append(rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], centers=[pos], colors=color))
            elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                # MuJoCo's capsule is centred on its z axis; rerun's starts at its translation and runs along +z
                base = pos - _rotate(quat_wxyz, np.array([0.0, 0.0, size[1]]))
                archetypes.append(rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[base],
                                                quaternions=[quat], colors=color))
            elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:  # rerun's cylinder is centred, like MuJoCo's
                archetypes.append(rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], centers=[pos],
                                                 quaternions=[quat], colors=color))
        shapes.append(BodyShapes(name=name, archetypes=tuple(archetypes)))
    return shapes


def _rotate(quat_wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, v, quat_wxyz)
    return out


@dataclass(frozen=True)
class BodyPoses:
    """World poses of bodies over time, for the 3-D view: ``xpos`` (T, B, 3) [m], ``xquat`` (T, B, 4) wxyz."""

    t: np.ndarray
    names: tuple[str, ...]
    xpos: np.ndarray
    xquat: np.ndarray


def write_run_rrd(
    path: str | Path,
    record: RunRecord,
    *,
    shapes: Sequence[BodyShapes] = (),
    poses: BodyPoses | None = None,
    recording_id: str = "coopsim-run",
    path_stride: int = 10,
) -> None:
    """Write the rerun recording of ``record`` to ``path`` atomically (replay: ``rerun path``).

    Entities: ``world/bodies/<body>`` (transforms over time, geometry static), ``world/paths/ee_<i>`` and
    ``world/paths/desired_<i>`` (static line strips, every ``path_stride``-th row), ``world/ee_<i>`` (points over
    time), and the time series ``plots/distance/edge_<k>``, ``plots/formation_error/edge_<k>``,
    ``plots/f_axial/edge_<k>`` and ``plots/f_axial_true/edge_<k>`` on the timeline ``sim_time``.
    """
    rec = rr.RecordingStream("coopsim", recording_id=recording_id, send_properties=False)
    with atomic_path(path) as tmp:
        rec.save(str(tmp))
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        time = [rr.TimeColumn("sim_time", duration=record.t)]
        for k in range(record.edges.shape[0]):
            series = {
                "distance": record.distance[:, k],
                "formation_error": record.formation_error[:, k],
                "f_axial": record.f_axial[:, k],
                "f_axial_true": record.f_axial_true[:, k],
            }
            for name, values in series.items():
                rec.send_columns(f"plots/{name}/edge_{k}", indexes=time, columns=rr.Scalars.columns(scalars=values))
        n_robots = record.xi.shape[1]
        for i in range(n_robots):
            rec.log(f"world/paths/ee_{i}", rr.LineStrips3D([record.xi[::path_stride, i]], colors=[[30, 120, 220]]),
                    static=True)
            rec.log(f"world/paths/desired_{i}",
                    rr.LineStrips3D([record.xi_d[::path_stride, i]], colors=[[230, 120, 30]]), static=True)
        for body in shapes:
            for j, archetype in enumerate(body.archetypes):
                rec.log(f"world/bodies/{body.name}/geom_{j}", archetype, static=True)
        if poses is not None:
            pose_time = [rr.TimeColumn("sim_time", duration=poses.t)]
            for b, name in enumerate(poses.names):
                quat_xyzw = poses.xquat[:, b][:, [1, 2, 3, 0]]
                rec.send_columns(
                    f"world/bodies/{name}",
                    indexes=pose_time,
                    columns=rr.Transform3D.columns(translation=poses.xpos[:, b], quaternion=quat_xyzw),
                )
        rec.flush()
        rec.disconnect()


def read_rrd_scalars(path: str | Path, entity: str) -> tuple[np.ndarray, np.ndarray]:
    """Read a scalar series back from a ``.rrd`` with rerun's own reader: (time [s], values), sorted by time."""
    from rerun.chunk import RrdReader

    want = "/" + entity.strip("/")
    times, values = [], []
    for chunk in RrdReader(str(path)).stream().to_chunks():
        if chunk.entity_path != want:
            continue
        batch = chunk.to_record_batch()
        if "Scalars:scalars" not in batch.schema.names:
            continue
        times.append(batch.column("sim_time").cast("int64").to_numpy())
        values.append(batch.column("Scalars:scalars").flatten().to_numpy().astype(float))
    if not times:
        raise ConfigError(f"no scalar series {entity!r} in {path}")
    t = np.concatenate(times) * 1e-9
    v = np.concatenate(values)
    order = np.argsort(t, kind="stable")
    return t[order], v[order]
