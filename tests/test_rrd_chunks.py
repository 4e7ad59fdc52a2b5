"""The .rrd written as chunks in one call: what it stores equals what rerun's per-entity ``log`` and
``send_columns`` store; the stacked entities get their own slices; the body shapes are made once per model."""

import dataclasses

import mujoco
import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader
from test_record import XML, _record

from sim.record.rrd import BodyPoses, describe_body_shapes, write_run_rrd
from sim.record.rrd_chunks import RecordingChunks


def _stored(path) -> dict:
    """Every component column of the recording (not the blueprint) in ``path``: (entity, column, static, Arrow
    type, field metadata) → its (time [ns] or None, value) pairs in time order, read with rerun's own reader."""
    reader = RrdReader(str(path))
    out = {}
    for chunk in reader.stream(store=reader.recordings()[0]).to_chunks():
        batch = chunk.to_record_batch()
        times = batch.column("sim_time").cast("int64").to_pylist() if "sim_time" in batch.schema.names else \
            [None] * batch.num_rows
        for name in batch.schema.names:
            if name == "sim_time" or name.startswith("rerun.controls"):
                continue
            field = batch.schema.field(name)
            key = (chunk.entity_path, name, chunk.is_static, str(field.type), tuple(sorted(field.metadata.items())))
            out.setdefault(key, []).extend(zip(times, batch.column(name).to_pylist(), strict=True))
    return {k: sorted(v, key=lambda tv: -1 if tv[0] is None else tv[0]) for k, v in out.items()}


def _write(path, send) -> None:
    rec = rr.RecordingStream("coopsim", recording_id="test", send_properties=False)
    rec.save(str(path))
    send(rec)
    rec.flush()
    rec.disconnect()


def test_chunks_store_what_the_per_entity_calls_store(tmp_path):
    rng = np.random.default_rng(0)
    t = 0.01 * np.arange(7)
    pos, quat = rng.normal(size=(3, 7, 3)), rng.normal(size=(3, 7, 4))
    scalars = rng.normal(size=(2, 7))
    box = rr.Boxes3D(half_sizes=[[0.1, 0.2, 0.3]], colors=[[1, 2, 3, 255]])
    names = [f"world/b{b}" for b in range(3)]

    def per_entity(rec):
        rec.log("world/box", box, static=True)
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for b, name in enumerate(names):
            rec.send_columns(name, indexes=[rr.TimeColumn("sim_time", duration=t)],
                             columns=rr.Transform3D.columns(translation=pos[b], quaternion=quat[b]))
        for e in range(2):
            rec.send_columns(f"plots/s{e}", indexes=[rr.TimeColumn("sim_time", duration=t)],
                             columns=rr.Scalars.columns(scalars=scalars[e]))
        rec.send_columns("world/points", indexes=[rr.TimeColumn("sim_time", duration=t)],
                         columns=rr.Points3D.columns(positions=pos.transpose(1, 0, 2).reshape(-1, 3)).partition(
                             np.full(7, 3)))

    def chunked(rec):
        chunks = RecordingChunks()
        chunks.add_static("world/box", box)
        chunks.add_static("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP)
        time = rr.TimeColumn("sim_time", duration=t)
        chunks.add_stacked(names, time, rr.Transform3D.columns(translation=pos.reshape(-1, 3),
                                                               quaternion=quat.reshape(-1, 4)))
        chunks.add_stacked(["plots/s0", "plots/s1"], time, rr.Scalars.columns(scalars=scalars.reshape(-1)))
        chunks.add_columns("world/points", time, rr.Points3D.columns(
            positions=pos.transpose(1, 0, 2).reshape(-1, 3)).partition(np.full(7, 3)))
        chunks.send(rec)
        assert chunks.chunks == []

    _write(tmp_path / "a.rrd", per_entity)
    _write(tmp_path / "b.rrd", chunked)
    a, b = _stored(tmp_path / "a.rrd"), _stored(tmp_path / "b.rrd")
    assert len(a) == 12  # box: 2 components, view coordinates 1, bodies 3 × 2, series 2, points 1
    assert a == b
    # the third body's slice is its own rows (float32 as rerun stores them)
    got = next(v for k, v in b.items() if k[0] == "/world/b2" and k[1] == "Transform3D:translation")
    np.testing.assert_array_equal(np.array([value[0] for _, value in got]), pos[2].astype(np.float32))


def test_stacked_columns_must_hold_one_block_per_entity():
    columns = rr.Scalars.columns(scalars=np.zeros(10))
    with pytest.raises(ValueError, match=r"10 instances .* for 3 entities of 9 rows in all \(per_row=1\)"):
        RecordingChunks().add_stacked(["a", "b", "c"], rr.TimeColumn("sim_time", duration=[0.0, 1.0, 2.0]),
                                      columns)
    time = rr.TimeColumn("sim_time", duration=[0.0, 1.0])
    with pytest.raises(ValueError, match="2 time columns for 3 entities"):
        RecordingChunks().add_stacked(["a", "b", "c"], [time, time], rr.Scalars.columns(scalars=np.zeros(6)))


def test_the_run_recording_puts_each_edge_and_body_in_its_own_entity(tmp_path):
    """Two edges and two bodies stacked: each entity holds its own edge's series and its own body's poses."""
    model = mujoco.MjModel.from_xml_string(XML.replace('<body name="box_body">', '<body name="other"><geom '
                                                       'type="sphere" size=".1"/></body><body name="box_body">'))
    base = _record(n_rows=50, seed=4)
    record = dataclasses.replace(base, f_axial=np.stack([np.sin(base.t), np.cos(base.t)], axis=1),
                                 distance=np.stack([base.t, 2 * base.t], axis=1),
                                 f_axial_true=np.stack([base.t**2, -base.t], axis=1),
                                 edges=np.array([[0, 1], [1, 0]]), rest_length=np.array([0.5, 0.6]))
    rng = np.random.default_rng(5)
    poses = BodyPoses(t=record.t[::5], names=("box_body", "other"), xpos=rng.normal(size=(10, 2, 3)),
                      xquat=rng.normal(size=(10, 2, 4)))
    write_run_rrd(tmp_path / "run.rrd", record, shapes=describe_body_shapes(model, ["box_body", "other"]),
                  poses=poses)
    stored = _stored(tmp_path / "run.rrd")

    def values(entity, column):
        (v,) = [v for k, v in stored.items() if k[0] == entity and k[1] == column]
        return np.array([value for _, value in v], dtype=float)

    for k in range(2):
        np.testing.assert_allclose(values(f"/plots/f_axial/edge_{k}", "Scalars:scalars")[:, 0], record.f_axial[:, k])
        np.testing.assert_allclose(values(f"/plots/distance/edge_{k}", "Scalars:scalars")[:, 0],
                                   record.distance[:, k])
        np.testing.assert_allclose(values(f"/plots/f_axial_true/edge_{k}", "Scalars:scalars")[:, 0],
                                   record.f_axial_true[:, k])
    for b, name in enumerate(poses.names):
        np.testing.assert_allclose(values(f"/world/bodies/{name}", "Transform3D:translation")[:, 0],
                                   poses.xpos[:, b], rtol=1e-6)
        np.testing.assert_allclose(values(f"/world/bodies/{name}", "Transform3D:quaternion")[:, 0],
                                   poses.xquat[:, b][:, [1, 2, 3, 0]], rtol=1e-6)
    geoms = sorted(k[0] for k in stored if k[0].startswith("/world/bodies/") and k[1].endswith(":colors"))
    assert geoms == [f"/world/bodies/box_body/geom_{j}" for j in range(4)] + ["/world/bodies/other/geom_0"]


def test_body_shapes_are_made_once_per_model_and_anew_for_a_changed_one():
    model = mujoco.MjModel.from_xml_string(XML)
    first, again = describe_body_shapes(model, ["box_body"]), describe_body_shapes(model, ["box_body"])
    assert first[0] is again[0]
    assert first[0].static_chunks is again[0].static_chunks
    assert len(first[0].static_chunks) == 4
    changed = mujoco.MjModel.from_xml_string(XML.replace('size=".1 .2 .3"', 'size=".1 .2 .4"'))
    (shapes,) = describe_body_shapes(changed, ["box_body"])
    assert shapes is not first[0]
    box = shapes.archetypes[0].half_sizes.as_arrow_array().to_pylist()
    np.testing.assert_allclose(box, [[0.1, 0.2, 0.4]], rtol=1e-6)  # float32


def _write_per_entity(path, record, *, shapes, poses, goal, settings, events, path_stride=10, overlay_stride=1):
    """The readable reference of :func:`write_run_rrd`'s recording: every entity with its own ``log`` or
    ``send_columns`` call, each archetype made where it is used (what the chunked writer must store)."""
    from sim.record.rrd import (
        FORCE_ARROWS,
        _take_rows,
        choose_arrow_scale,
        color_by_force,
        format_settings_md,
    )

    rec = rr.RecordingStream("coopsim", recording_id="test", send_properties=False)
    rec.save(str(path))
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    edges, n_robots = record.edges, record.xi.shape[1]
    series = {"distance": record.distance, "formation_error": record.formation_error, "f_axial": record.f_axial,
              "f_axial_true": record.f_axial_true}
    legend_names = {"f_axial": "sensors", "f_axial_true": "truth"}
    for k, (i, j) in enumerate(edges):
        for name, values in series.items():
            rec.log(f"plots/{name}/edge_{k}", rr.SeriesLines(names=[f"{legend_names.get(name, name)} {i + 1}–{j + 1}"]),
                    static=True)
            rec.send_columns(f"plots/{name}/edge_{k}", indexes=[rr.TimeColumn("sim_time", duration=record.t)],
                             columns=rr.Scalars.columns(scalars=values[:, k]))
    for i in range(n_robots):
        rec.log(f"world/paths/ee_{i}", rr.LineStrips3D([record.xi[::path_stride, i]], colors=[[30, 120, 220]]),
                static=True)
        rec.log(f"world/paths/desired_{i}", rr.LineStrips3D([record.xi_d[::path_stride, i]],
                                                            colors=[[230, 120, 30]]), static=True)
    r = _take_rows(record, overlay_stride)
    n_rows = r.t.size
    peak = max(float(np.nanmax(np.linalg.norm(getattr(r, f), axis=-1), initial=0.0))
               if np.isfinite(getattr(r, f)).any() else 0.0 for f in FORCE_ARROWS)
    scale = choose_arrow_scale(peak)
    scale_text = f"{100 * scale:g} cm per N"
    legend = [f"arrows at the grip points, {scale_text}: " + "; ".join(w for _, w, _ in FORCE_ARROWS.values())]
    for field_name, (entity, _, rgb) in FORCE_ARROWS.items():
        f = getattr(r, field_name)
        rows = np.flatnonzero(np.isfinite(f).all(axis=(1, 2)))
        if not rows.size:
            continue
        rec.log(entity, rr.Arrows3D.from_fields(labels=[f"{field_name},{i + 1} ({scale_text})" for i in range(n_robots)],
                                                colors=[rgb] * n_robots, radii=[0.012] * n_robots, show_labels=False),
                static=True)
        rec.send_columns(entity, indexes=[rr.TimeColumn("sim_time", duration=r.t[rows])],
                         columns=rr.Arrows3D.columns(vectors=(scale * f[rows]).reshape(-1, 3),
                                                     origins=r.xi[rows].reshape(-1, 3)).partition(
                             np.full(rows.size, n_robots)))
    rec.log("world/xi_d", rr.Points3D.from_fields(labels=[f"ξ_d,{i + 1}" for i in range(n_robots)],
                                                  colors=[[230, 120, 30]] * n_robots, radii=[0.012] * n_robots),
            static=True)
    rec.send_columns("world/xi_d", indexes=[rr.TimeColumn("sim_time", duration=r.t)],
                     columns=rr.Points3D.columns(positions=r.xi_d.reshape(-1, 3)).partition(np.full(n_rows, n_robots)))
    legend.append("orange points: the desired positions ξ_d,i; blue/orange lines: the grip points' and ξ_d's paths")
    goal = np.asarray(goal, float).reshape(-1, 3)
    rec.log("world/goal", rr.Points3D(goal, colors=[[20, 170, 20]], radii=0.02,
                                      labels=[f"goal {i + 1}" for i in range(len(goal))]), static=True)
    legend.append("green points: the goal")
    f_ref = float(np.nanmax(np.abs(r.f_axial), initial=0.0)) or 1.0
    strips = np.stack([r.xi[:, edges[:, 0]], r.xi[:, edges[:, 1]]], axis=2)
    rec.log("world/formation", rr.LineStrips3D.from_fields(labels=[f"edge {i + 1}–{j + 1}" for i, j in edges],
                                                           radii=[0.006] * len(edges)), static=True)
    rec.send_columns("world/formation", indexes=[rr.TimeColumn("sim_time", duration=r.t)],
                     columns=rr.LineStrips3D.columns(strips=strips.reshape(-1, 2, 3),
                                                     colors=color_by_force(r.f_axial, f_ref).reshape(-1, 4)
                                                     ).partition(np.full(n_rows, len(edges))))
    legend.append(f"formation edges coloured by their internal force (sensors): grey 0, red stretch, blue squeeze, "
                  f"saturated at ±{f_ref:.3g} N (the run's peak)")
    for body in shapes:
        for j, archetype in enumerate(body.archetypes):
            rec.log(f"world/bodies/{body.name}/geom_{j}", archetype, static=True)
    for b, name in enumerate(poses.names):
        rec.send_columns(f"world/bodies/{name}", indexes=[rr.TimeColumn("sim_time", duration=poses.t)],
                         columns=rr.Transform3D.columns(translation=poses.xpos[:, b],
                                                        quaternion=poses.xquat[:, b][:, [1, 2, 3, 0]]))
    rec.log("info/settings", rr.TextDocument(format_settings_md({"recording_id": "test", **settings}, legend),
                                             media_type=rr.MediaType.MARKDOWN), static=True)
    rec.send_columns("info/events", indexes=[rr.TimeColumn("sim_time", duration=[e[0] for e in events])],
                     columns=rr.TextLog.columns(text=[e[2] for e in events], level=[e[1] for e in events]))
    rec.flush()
    rec.disconnect()


@pytest.mark.parametrize("overlay_stride", [1, 3])
def test_the_run_recording_stores_what_the_per_entity_writer_stores(tmp_path, overlay_stride):
    """Every column of the whole recording (series, paths, arrows, ξ_d, goal, formation, bodies, settings, events)
    equals the per-entity reference's; f_int_true is missing in some rows (its arrows' rows differ from the
    others'), f_wrist in all (no arrows)."""
    model = mujoco.MjModel.from_xml_string(XML.replace('<body name="box_body">', '<body name="other"><geom '
                                                       'type="sphere" size=".1"/></body><body name="box_body">'))
    base = _record(n_rows=60, seed=7)
    f_int_true = base.f_int_true.copy()
    f_int_true[10:17, 1] = np.nan
    record = dataclasses.replace(base, f_axial=np.stack([np.sin(base.t), np.cos(base.t)], axis=1),
                                 distance=np.stack([base.t, 2 * base.t], axis=1),
                                 f_axial_true=np.stack([base.t**2, -base.t], axis=1),
                                 edges=np.array([[0, 1], [1, 0]]), rest_length=np.array([0.5, 0.6]),
                                 f_int_true=f_int_true, f_wrist=np.full_like(base.f_wrist, np.nan))
    rng = np.random.default_rng(8)
    poses = BodyPoses(t=record.t[::6], names=("box_body", "other"), xpos=rng.normal(size=(10, 2, 3)),
                      xquat=rng.normal(size=(10, 2, 4)))
    shapes = describe_body_shapes(model, ["box_body", "other"])
    kwargs = dict(shapes=shapes, poses=poses, goal=np.array([[1.0, 2.0, 0.5], [1.0, 1.5, 0.5]]),
                  settings={"gain": "lqr"}, events=[(0.0, "INFO", "start"), (0.05, "WARN", "stop")])
    for run in range(2):  # the second run takes the chunks the first one made (static, once per process)
        write_run_rrd(tmp_path / f"chunked_{run}.rrd", record, recording_id="test", overlay_stride=overlay_stride,
                      **kwargs)
    _write_per_entity(tmp_path / "reference.rrd", record, overlay_stride=overlay_stride, **kwargs)
    reference = _stored(tmp_path / "reference.rrd")
    # series 2 × 4, paths 4, arrows 2, ξ_d + goal + formation, geoms 5, bodies 2, world + settings + events
    assert len({k[0] for k in reference}) == 8 + 4 + 2 + 3 + 5 + 2 + 3
    for run in range(2):
        assert _stored(tmp_path / f"chunked_{run}.rrd") == reference
