"""A run's rerun recording ``run.rrd``, written atomically (``run.npz`` is :mod:`sim.record.npz`).

``run.rrd`` holds a 3-D view (the bodies' simple
geometry moving, end-effector and desired paths, force arrows, the formation's edges) and time series of the
distance, the formation error and the internal force (sensors and truth), every entity's data gathered as chunks and
sent in one call (:class:`sim.record.rrd_chunks.RecordingChunks`), with its blueprint (:mod:`sim.record.rrd_blueprint`).

Units: SI throughout — time [s], positions [m], velocities [m/s], forces [N], torques [N·m], angles [rad].
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
from rerun.chunk import Chunk

from coopsim.atomic import atomic_path
from coopsim.errors import ConfigError
from sim.record.rrd_blueprint import make_run_blueprint
from sim.record.rrd_chunks import RecordingChunks
from sim.record.schema import RECORD_FIELDS, RECORD_PLOTS, RunRecord

# --- rerun ------------------------------------------------------------------------------------------------------


_WARMED: list[bool] = []


def warm_up() -> None:
    """Make one rerun archetype from a numpy array, once per process: pyarrow imports pandas at its first conversion
    of a numpy array, which would otherwise fall in a process's first run (its body shapes, at the end; the cost:
    docs/speed.md, "A fresh process")."""
    if not _WARMED:
        _WARMED.append(True)
        rr.Boxes3D(half_sizes=np.ones((1, 3)))


@dataclass(frozen=True)
class BodyShapes:
    """The simple geometry of one body, in the body frame: rerun archetypes to log once, statically, at
    ``world/bodies/<name>/geom_<j>``."""

    name: str
    archetypes: tuple[rr.AsComponents, ...]

    @functools.cached_property
    def static_chunks(self) -> tuple[Chunk, ...]:
        """The archetypes as static chunks, made once (every recording of the body sends the same ones)."""
        chunks = RecordingChunks()
        for j, archetype in enumerate(self.archetypes):
            chunks.add_static(f"world/bodies/{self.name}/geom_{j}", archetype)
        return tuple(chunks.chunks)


def _rgba8(rgba: np.ndarray) -> list[int]:
    return [int(round(255 * float(c))) for c in rgba]


_SHAPES_CACHE: dict[bytes, tuple[BodyShapes, ...]] = {}
_SHAPES_CACHE_SIZE = 16


def describe_body_shapes(model: mujoco.MjModel, body_names: Sequence[str]) -> list[BodyShapes]:
    """Boxes, capsules, cylinders and spheres of the named bodies' visual geoms, as rerun archetypes (body frame).

    Made once per process for the same bodies and geoms (keyed by the names and the geoms' type, size, pose and
    colour, so a changed model makes new ones): every run of a scene draws the same shapes, and making them
    (rerun converts each archetype to Arrow) would otherwise be a cost of every run's end (docs/speed.md)."""
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name) for name in body_names]
    unknown = [name for name, body_id in zip(body_names, ids, strict=True) if body_id < 0]
    if unknown:
        raise ConfigError(f"unknown body {unknown[0]!r} for the 3-D view")
    geoms = [np.flatnonzero(model.geom_bodyid == body_id) for body_id in ids]
    key = repr(tuple(body_names)).encode() + b"".join(
        np.ascontiguousarray(a[g]).tobytes() for g in geoms
        for a in (model.geom_type, model.geom_size, model.geom_pos, model.geom_quat, model.geom_rgba))
    if key not in _SHAPES_CACHE:
        if len(_SHAPES_CACHE) >= _SHAPES_CACHE_SIZE:
            _SHAPES_CACHE.pop(next(iter(_SHAPES_CACHE)))
        _SHAPES_CACHE[key] = tuple(_make_body_shapes(model, name, g) for name, g in zip(body_names, geoms,
                                                                                        strict=True))
    return list(_SHAPES_CACHE[key])


def _make_body_shapes(model: mujoco.MjModel, name: str, geoms: np.ndarray) -> BodyShapes:
    """One body's shapes from its geoms ``geoms`` (ids)."""
    archetypes: list[rr.AsComponents] = []
    for g in geoms:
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
    return BodyShapes(name=name, archetypes=tuple(archetypes))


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


#: arrows of the 3-D view: record field -> (entity, what it is, RGB)
FORCE_ARROWS: dict[str, tuple[str, str, tuple[int, int, int]]] = {
    "f_int": ("world/forces/f_int", "red: f_int from the wrist sensors (eq. 6)", (220, 40, 40)),
    "f_int_true": ("world/forces/f_int_true", "magenta: f_int, the simulator's truth", (200, 50, 200)),
    "f_wrist": ("world/forces/f_wrist", "green: the measured wrist force (it carries the object's weight)",
                (40, 170, 60)),
}
_SQUEEZE, _NEUTRAL, _STRETCH = np.array([30, 90, 230]), np.array([150, 150, 150]), np.array([230, 30, 30])


def choose_arrow_scale(max_force: float, length: float = 0.15) -> float:
    """Arrow length per newton [m/N]: a 1-2-5 step such that the run's largest force draws at most ``length`` [m]
    (0.01 m/N when there is no force to draw)."""
    if not math.isfinite(max_force) or max_force <= 1e-9:
        return 0.01
    raw = length / max_force
    decade = 10.0 ** math.floor(math.log10(raw))
    return next(m * decade for m in (5.0, 2.0, 1.0) if m * decade <= raw * (1 + 1e-12))


def color_by_force(f: np.ndarray, f_ref: float) -> np.ndarray:
    """RGBA8 (…, 4) of internal forces ``f`` [N]: grey at 0, blue towards a squeeze of ``f_ref``, red towards a stretch
    of ``f_ref`` (saturated beyond)."""
    s = np.clip(np.nan_to_num(np.asarray(f, float)) / max(f_ref, 1e-9), -1.0, 1.0)[..., None]
    rgb = _NEUTRAL + np.where(s > 0, s * (_STRETCH - _NEUTRAL), -s * (_SQUEEZE - _NEUTRAL))
    return np.concatenate([rgb, np.full(rgb.shape[:-1] + (1,), 255.0)], axis=-1).round().astype(np.uint8)


def format_settings_md(settings: Mapping[str, object], legend: Sequence[str]) -> str:
    """The settings document of a recording: a two-column Markdown table and the legend of the 3-D view."""
    def cell(value: object) -> str:
        return str(value).replace("|", "\\|").replace("\n", " ")

    rows = [f"| {cell(k)} | {cell(v)} |" for k, v in settings.items()]
    return "\n".join(["| setting | value |", "|---|---|", *rows, "", *[f"- {line}" for line in legend]])


def write_run_rrd(
    path: str | Path,
    record: RunRecord,
    *,
    shapes: Sequence[BodyShapes] = (),
    poses: BodyPoses | None = None,
    recording_id: str = "coopsim-run",
    path_stride: int = 10,
    goal: np.ndarray | None = None,
    settings: Mapping[str, object] | None = None,
    events: Sequence[tuple[float, str, str]] = (),
    spawn: bool = False,
    overlay_stride: int = 1,
) -> None:
    """Write the rerun recording of ``record`` to ``path`` atomically (replay: ``rerun path``), with its blueprint;
    with ``spawn``, also stream it to a rerun viewer started for it (see :func:`spawn_viewer`). The 3-D overlays
    (arrows, ξ_d, formation edges) are sent every ``overlay_stride``-th row (the scalar plots every row).

    Entities (every time-varying one in columns on the timeline ``sim_time``; every entity's data gathered as
    chunks and sent in one call, :class:`sim.record.rrd_chunks.RecordingChunks`):

    - ``world/bodies/<body>``: transforms over time, geometry static (from ``shapes`` and ``poses``);
    - ``world/paths/ee_<i>``, ``world/paths/desired_<i>``: static line strips, every ``path_stride``-th row;
    - ``world/forces/f_int`` and ``world/forces/f_int_true``: per row, one arrow per robot at its grip point ξ_i,
      vector = force × the scale [m/N] named in each arrow's label (see :func:`choose_arrow_scale`);
    - ``world/xi_d``: the desired positions ξ_d,i per row; ``world/goal``: the goal points (static, if given);
    - ``world/formation``: per row, the formation edges ξ_i–ξ_j as lines coloured by their internal force along the
      edge (:func:`color_by_force`, saturating at the run's peak);
    - ``plots/<name>/edge_<k>``: scalars, one per :data:`sim.record.schema.RECORD_PLOTS` entry (distance, formation
      error, f_axial, f_axial_true) and edge;
    - ``info/settings``: a Markdown TextDocument of ``settings`` and the legend; ``info/events``: a TextLog of
      ``events`` given as (time [s], level, text).
    """
    n_rows, n_robots = record.xi.shape[:2]
    edges = record.edges
    # the camera close to the team where the viewer opens, at the end of the timeline (the arrows are centimetres
    # long, the route metres; following the platform with EyeControls3D.tracking_entity lost the team in rerun 0.41)
    blueprint = make_run_blueprint(*_choose_eye(record, goal, close=True))  # = make_blueprint's content
    rec = rr.RecordingStream("coopsim", recording_id=recording_id, send_properties=False)
    chunks = RecordingChunks()
    chunks.add_static("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP)
    time = rr.TimeColumn("sim_time", duration=record.t)
    series = {plot.name: getattr(record, plot.name) for plot in RECORD_PLOTS}  # the schema's plots, (T, E) each
    labels = {plot.name: plot.label for plot in RECORD_PLOTS}
    entities = [f"plots/{name}/edge_{k}" for k in range(len(edges)) for name in series]
    for k, (i, j) in enumerate(edges):
        for name in series:
            chunks.add_chunks([_series_names_chunk(f"plots/{name}/edge_{k}", f"{labels[name]} {i + 1}–{j + 1}")])
    if entities:  # (edge, series) after (edge, series), each its rows in time order
        stacked = np.stack([series[name][:, k] for k in range(len(edges)) for name in series])
        chunks.add_stacked(entities, time, rr.Scalars.columns(scalars=stacked.reshape(-1)))
    if n_robots:  # static, one strip each: converted at once, each entity its strip
        chunks.add_stacked([f"world/paths/{kind}_{i}" for i in range(n_robots) for kind in ("ee", "desired")], None,
                           rr.LineStrips3D.columns(
                               strips=[path[::path_stride, i] for i in range(n_robots) for path in (record.xi,
                                                                                                    record.xi_d)],
                               colors=[[30, 120, 220], [230, 120, 30]] * n_robots))
    legend = []
    if n_rows:
        legend = _add_forces_and_formation(chunks, _take_rows(record, overlay_stride), goal)
    for body in shapes:
        chunks.add_chunks(body.static_chunks)
    if poses is not None and poses.names:
        # every body's transforms converted at once (body after body), each body's chunk its slice
        translation = np.ascontiguousarray(poses.xpos.transpose(1, 0, 2)).reshape(-1, 3)
        quat_xyzw = np.ascontiguousarray(poses.xquat[:, :, [1, 2, 3, 0]].transpose(1, 0, 2)).reshape(-1, 4)
        chunks.add_stacked([f"world/bodies/{name}" for name in poses.names], rr.TimeColumn("sim_time", duration=poses.t),
                           rr.Transform3D.columns(translation=translation, quaternion=quat_xyzw))
    info = {"recording_id": recording_id, **(settings or {})}
    chunks.add_static("info/settings", rr.TextDocument(format_settings_md(info, legend),
                                                       media_type=rr.MediaType.MARKDOWN))
    if events:
        chunks.add_columns("info/events", rr.TimeColumn("sim_time", duration=[e[0] for e in events]),
                           rr.TextLog.columns(text=[e[2] for e in events], level=[e[1] for e in events]))
    with atomic_path(path) as tmp:
        if spawn and spawn_viewer(rec):
            rec.set_sinks(rr.FileSink(str(tmp)), rr.GrpcSink(), default_blueprint=blueprint)
        else:
            rec.save(str(tmp), default_blueprint=blueprint)
        chunks.send(rec)
        rec.flush()
        rec.disconnect()


@functools.lru_cache(maxsize=256)
def _series_names_chunk(entity: str, label: str) -> Chunk:
    """The static chunk naming the series at ``entity`` (the same for every run of a team: made once)."""
    chunks = RecordingChunks()
    chunks.add_static(entity, rr.SeriesLines(names=[label]))
    return chunks.chunks[0]


def _choose_eye(record: RunRecord, goal: np.ndarray | None, close: bool = False
                ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """A 3-D camera (look target, eye position [m]): with ``close``, 1.6 m from the team's last position, in front
    of it and above; otherwise seeing the whole route from its side (middle of start and end, the goal if given); (None, None)
    for an empty record."""
    if not record.t.size or not np.isfinite(record.xi).all():
        return None, None
    start = record.xi[0].mean(axis=0)
    end = np.asarray(goal, float).reshape(-1, 3).mean(axis=0) if goal is not None else record.xi[-1].mean(axis=0)
    if close:
        last = record.xi[-1].mean(axis=0)
        front = last[:2] - record.platform[-1, :2]
        front = front / np.linalg.norm(front) if np.linalg.norm(front) > 1e-6 else np.array([1.0, 0.0])
        return last, last + 1.6 * np.array([0.8 * front[0], 0.8 * front[1], 0.6])
    target = 0.5 * (start + end)
    route = end - start
    side = np.array([-route[1], route[0], 0.0])
    side = side / np.linalg.norm(side) if np.linalg.norm(side) > 1e-6 else np.array([1.0, 0.0, 0.0])
    reach = max(1.5, float(np.linalg.norm(route)))
    return target, target + reach * (0.9 * side + np.array([0.0, 0.0, 0.7]))


def _take_rows(record: RunRecord, stride: int) -> RunRecord:
    """Every ``stride``-th row of ``record`` (the record itself for 1)."""
    if stride == 1:
        return record
    per_row = {f.name for f in RECORD_FIELDS if f.dims[0] == "T"}
    return dataclasses.replace(record, **{n: getattr(record, n)[::stride] for n in per_row})


def _add_forces_and_formation(chunks: RecordingChunks, record: RunRecord, goal: np.ndarray | None) -> list[str]:
    """The 3-D view's time-varying overlays (arrows, ξ_d, formation edges) and the goal; returns the legend lines.

    The arrows of the three forces are converted to Arrow at once (each entity its block); the static chunks that
    style them (labels, colours, radii), ξ_d's and the formation's, and the goal's, repeat between the runs of a team
    and are made once per process (:func:`_static_chunk`)."""
    n_rows, n_robots = record.xi.shape[:2]
    time = rr.TimeColumn("sim_time", duration=record.t)
    per_row = np.full(n_rows, n_robots)
    peak = max(float(np.nanmax(np.linalg.norm(getattr(record, f), axis=-1), initial=0.0))
               if np.isfinite(getattr(record, f)).any() else 0.0 for f in FORCE_ARROWS)
    scale = choose_arrow_scale(peak)
    scale_text = f"{100 * scale:g} cm per N"
    legend = [f"arrows at the grip points, {scale_text}: " + "; ".join(w for _, w, _ in FORCE_ARROWS.values())]
    arrows = []  # (entity, rows with every arrow finite, force)
    for field_name, (entity, _, rgb) in FORCE_ARROWS.items():
        f = getattr(record, field_name)
        rows = np.flatnonzero(np.isfinite(f).all(axis=(1, 2)))
        if not rows.size:
            continue
        chunks.add_chunks([_static_chunk(entity, "Arrows3D", (
            ("labels", tuple(f"{field_name},{i + 1} ({scale_text})" for i in range(n_robots))),
            ("colors", (rgb,) * n_robots), ("radii", (0.012,) * n_robots), ("show_labels", False)))])
        arrows.append((entity, rows, f))
    if arrows:
        chunks.add_stacked(
            [entity for entity, _, _ in arrows],
            [time if rows.size == n_rows else rr.TimeColumn("sim_time", duration=record.t[rows])
             for _, rows, _ in arrows],
            rr.Arrows3D.columns(vectors=np.concatenate([scale * f[rows] for _, rows, f in arrows]).reshape(-1, 3),
                                origins=np.concatenate([record.xi[rows] for _, rows, _ in arrows]).reshape(-1, 3)),
            per_row=n_robots)
    chunks.add_chunks([_static_chunk("world/xi_d", "Points3D", (
        ("labels", tuple(f"ξ_d,{i + 1}" for i in range(n_robots))), ("colors", ((230, 120, 30),) * n_robots),
        ("radii", (0.012,) * n_robots)))])
    chunks.add_columns("world/xi_d", time,
                       rr.Points3D.columns(positions=record.xi_d.reshape(-1, 3)).partition(per_row))
    legend.append("orange points: the desired positions ξ_d,i; blue/orange lines: the grip points' and ξ_d's paths")
    if goal is not None:
        goal = np.asarray(goal, float).reshape(-1, 3)
        chunks.add_chunks([_static_chunk("world/goal", "Points3D", (
            ("positions", tuple(map(tuple, goal.tolist()))), ("colors", ((20, 170, 20),)), ("radii", (0.02,)),
            ("labels", tuple(f"goal {i + 1}" for i in range(len(goal))))))])
        legend.append("green points: the goal")
    edges = record.edges
    if len(edges):
        f_ref = float(np.nanmax(np.abs(record.f_axial), initial=0.0)) or 1.0
        strips = np.stack([record.xi[:, edges[:, 0]], record.xi[:, edges[:, 1]]], axis=2)  # (T, E, 2, 3)
        chunks.add_chunks([_static_chunk("world/formation", "LineStrips3D", (
            ("labels", tuple(f"edge {i + 1}–{j + 1}" for i, j in edges)), ("radii", (0.006,) * len(edges))))])
        chunks.add_columns("world/formation", time, rr.LineStrips3D.columns(
            strips=strips.reshape(-1, 2, 3), colors=color_by_force(record.f_axial, f_ref).reshape(-1, 4)
        ).partition(np.full(n_rows, len(edges))))
        legend.append(f"formation edges coloured by their internal force (sensors): grey 0, red stretch, blue squeeze, "
                      f"saturated at ±{f_ref:.3g} N (the run's peak)")
    return legend


#: the archetypes :func:`_static_chunk` makes, by name
_STATIC_ARCHETYPES = {"Arrows3D": rr.Arrows3D, "Points3D": rr.Points3D, "LineStrips3D": rr.LineStrips3D}


@functools.lru_cache(maxsize=256)
def _static_chunk(entity: str, archetype: str, fields: tuple[tuple[str, object], ...]) -> Chunk:
    """The static chunk of the archetype named ``archetype`` made from ``fields`` ((name, value) pairs, hashable:
    tuples) at ``entity``: made once per process for the same arguments (what repeats between runs of a team)."""
    chunks = RecordingChunks()
    chunks.add_static(entity, _STATIC_ARCHETYPES[archetype].from_fields(**dict(fields)))
    return chunks.chunks[0]


def spawn_viewer(rec: rr.RecordingStream) -> bool:
    """Start rerun's native viewer for ``rec`` (not connected yet: the caller adds a GrpcSink); False, with a message
    on stderr saying how to see the recording instead, when there is no display to open it on."""
    import os
    import sys

    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        print("coopsim: no display for rerun's viewer (DISPLAY and WAYLAND_DISPLAY unset): the recording is only "
              "written; open it later with `rerun RUN.rrd`, or in a browser with `rerun --serve-web RUN.rrd`",
              file=sys.stderr)
        return False
    rec.spawn(connect=False)
    return True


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
