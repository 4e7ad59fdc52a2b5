"""The .rrd written as chunks in one call: what it stores equals what rerun's per-entity ``log`` and
``send_columns`` store; the stacked entities get their own slices; the body shapes are made once per model."""

import dataclasses

import mujoco
import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader
from test_record import XML, _record

from sim.record import BodyPoses, describe_body_shapes, write_run_rrd
from sim.rrd_chunks import RecordingChunks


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
