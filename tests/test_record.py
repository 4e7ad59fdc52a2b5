"""Run recording: npz round trip, rerun round trip read with rerun's own reader, atomic writes."""

import dataclasses
import os

import mujoco
import numpy as np
import pytest

from coopsim.errors import ConfigError, ShapeError
from sim.record import (
    BodyPoses,
    RunRecord,
    describe_body_shapes,
    load_run_npz,
    read_rrd_scalars,
    save_run_npz,
    write_run_rrd,
)

XML = """
<mujoco><worldbody><body name="box_body"><joint name="j" type="free"/>
  <geom name="g1" type="box" size=".1 .2 .3"/><geom name="g2" type="capsule" size=".05 .2" pos="0 0 .5"/>
  <geom name="g3" type="cylinder" size=".05 .1"/><geom name="g4" type="sphere" size=".05"/>
</body></worldbody></mujoco>"""


def _record(n_rows=200, seed=0, n_edges=1):
    """A record whose every field holds its own distinct values (so that a swapped or dropped field shows)."""
    rng = np.random.default_rng(seed)
    k = np.arange(n_rows)
    xi = rng.normal(size=(n_rows, 2, 3))
    return RunRecord(
        t=1e-3 * k, xi=xi, xi_d=xi + 0.1, xi_dot=rng.normal(size=(n_rows, 2, 3)), u=rng.normal(size=(n_rows, 2, 6)),
        f_int=rng.normal(size=(n_rows, 2, 3)), f_axial=np.sin(k / 10.0)[:, None],
        f_axial_true=np.cos(k / 10.0)[:, None],
        f_int_true=rng.normal(size=(n_rows, 2, 3)), distance=(0.56 + 0.01 * np.sin(k / 20.0))[:, None],
        q=rng.normal(size=(n_rows, 7)), tau=rng.normal(size=(n_rows, 2, 7)), platform=rng.normal(size=(n_rows, 3)),
        edges=np.array([[0, 1]] * n_edges), rest_length=np.full(n_edges, 0.56),
    )


def _read_component(path, entity, column):
    """The values of one component column of an entity in a .rrd, read with rerun's own reader (one chunk)."""
    from rerun.chunk import RrdReader

    for chunk in RrdReader(str(path)).stream().to_chunks():
        if chunk.entity_path == entity and column in chunk.to_record_batch().schema.names:
            return chunk.to_record_batch().column(column).to_pylist()
    raise AssertionError(f"no {column} in {entity}")


def test_npz_round_trip(tmp_path):
    rec = _record()
    save_run_npz(tmp_path / "run.npz", rec)
    back = load_run_npz(tmp_path / "run.npz")
    for field in dataclasses.fields(rec):  # every array back under its own name, exactly
        np.testing.assert_array_equal(getattr(back, field.name), getattr(rec, field.name), err_msg=field.name)
    np.testing.assert_array_equal(back.formation_error, rec.distance - 0.56)
    assert [p.name for p in tmp_path.iterdir()] == ["run.npz"]  # no temporary file left behind
    mask = os.umask(0)
    os.umask(mask)
    assert (tmp_path / "run.npz").stat().st_mode & 0o777 == 0o666 & ~mask  # not mkstemp's 0600


def test_rrd_series_read_back_with_rerun_reader_equal_the_npz(tmp_path):
    rec = _record()
    model = mujoco.MjModel.from_xml_string(XML)
    shapes = describe_body_shapes(model, ["box_body"])
    assert len(shapes[0].archetypes) == 4
    turn = np.array([np.cos(0.01 * np.arange(20)), 0 * np.arange(20), 0 * np.arange(20), np.sin(0.01 * np.arange(20))])
    poses = BodyPoses(t=rec.t[::10], names=("box_body",), xpos=np.arange(60.0).reshape(20, 1, 3),
                      xquat=turn.T[:, None, :])  # wxyz, turning about z
    write_run_rrd(tmp_path / "run.rrd", rec, shapes=shapes, poses=poses)
    t, f = read_rrd_scalars(tmp_path / "run.rrd", "plots/f_axial/edge_0")
    np.testing.assert_allclose(t, rec.t, atol=1e-9)
    np.testing.assert_array_equal(f, rec.f_axial[:, 0])
    _, err = read_rrd_scalars(tmp_path / "run.rrd", "plots/formation_error/edge_0")
    np.testing.assert_allclose(err, rec.distance[:, 0] - 0.56, atol=1e-12)
    # the 3-D view: body transforms over time (rerun's quaternions are xyzw) and the static paths
    translation = _read_component(tmp_path / "run.rrd", "/world/bodies/box_body", "Transform3D:translation")
    quaternion = _read_component(tmp_path / "run.rrd", "/world/bodies/box_body", "Transform3D:quaternion")
    np.testing.assert_allclose(np.reshape(translation, (20, 3)), poses.xpos[:, 0], rtol=1e-6)  # float32 in rerun
    np.testing.assert_allclose(np.reshape(quaternion, (20, 4)), turn.T[:, [1, 2, 3, 0]], atol=1e-7)
    for i in range(2):
        for name, xs in (("ee", rec.xi), ("desired", rec.xi_d)):
            strip = _read_component(tmp_path / "run.rrd", f"/world/paths/{name}_{i}", "LineStrips3D:strips")
            np.testing.assert_allclose(np.array(strip[0][0]), xs[::10, i], rtol=1e-6, atol=1e-6)
    with pytest.raises(ConfigError, match="no scalar series"):
        read_rrd_scalars(tmp_path / "run.rrd", "plots/nothing")


def test_failed_write_keeps_the_old_file(tmp_path):
    rec = _record()
    target = tmp_path / "run.npz"
    save_run_npz(target, rec)
    before = target.read_bytes()
    with pytest.raises(TypeError):
        save_run_npz(target, object())  # the writer fails half-way
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.npz"]


def test_record_validates_shapes():
    with pytest.raises(ShapeError, match=r"RunRecord.f_axial must have shape \(200, 2\)"):
        _record(n_edges=2)
