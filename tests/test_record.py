"""Run recording: npz round trip, rerun round trip read with rerun's own reader, atomic writes."""

import dataclasses
import os

import mujoco
import numpy as np
import pytest

from coopsim.errors import ConfigError, ShapeError
from sim.record.npz import load_run_metadata, load_run_npz, save_run_npz
from sim.record.rrd import (
    BodyPoses,
    choose_arrow_scale,
    color_by_force,
    describe_body_shapes,
    read_rrd_scalars,
    write_run_rrd,
)
from sim.record.schema import RunRecord

XML = """
<mujoco><worldbody><body name="box_body"><joint name="j" type="free"/>
  <geom name="g1" type="box" size=".1 .2 .3"/><geom name="g2" type="capsule" size=".05 .2" pos="0 0 .5"/>
  <geom name="g3" type="cylinder" size=".05 .1"/><geom name="g4" type="sphere" size=".05"/>
</body></worldbody></mujoco>"""


def _record(n_rows=200, seed=0, n_edges=1, n_bases=1, **fields):
    """A record whose every field holds its own distinct values (so that a swapped or dropped field shows);
    ``fields``: optional fields given."""
    rng = np.random.default_rng(seed)
    k = np.arange(n_rows)
    xi = rng.normal(size=(n_rows, 2, 3))
    return RunRecord(
        t=1e-3 * k, xi=xi, xi_d=xi + 0.1, xi_dot=rng.normal(size=(n_rows, 2, 3)), u=rng.normal(size=(n_rows, 2, 6)),
        f_int=rng.normal(size=(n_rows, 2, 3)), f_axial=np.sin(k / 10.0)[:, None],
        f_axial_true=np.cos(k / 10.0)[:, None],
        f_int_true=rng.normal(size=(n_rows, 2, 3)), distance=(0.56 + 0.01 * np.sin(k / 20.0))[:, None],
        q=rng.normal(size=(n_rows, 7)), tau=rng.normal(size=(n_rows, 2, 7)),
        platform=rng.normal(size=(n_rows, 3 * n_bases)), edges=np.array([[0, 1]] * n_edges),
        rest_length=np.full(n_edges, 0.56), f_wrist=10.0 + rng.normal(size=(n_rows, 2, 3)), **fields,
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


def test_the_platform_fields_are_3_per_base():
    """Two bases: the platform fields are (T, 6); one of another width is refused naming its shape and (T, 3B);
    an absent optional one loads as NaN of the bases' width; a width that is not 3 per base is refused."""
    rec = _record(n_bases=2, platform_command=np.zeros((200, 6)))
    assert rec.platform_command.shape == rec.platform_velocity.shape == (200, 6)
    assert np.isnan(rec.platform_believed).all() and rec.platform_believed.shape == (200, 6)
    with pytest.raises(ShapeError, match=r"RunRecord.platform_command must have shape \(200, 6\) \('T', '3B'\)"):
        _record(n_bases=2, platform_command=np.zeros((200, 3)))
    with pytest.raises(ShapeError, match=r"3 per base"):
        dataclasses.replace(rec, platform=np.zeros((200, 4)))


def _arrows(path, entity):
    """(times [s], vectors (T, N, 3), origins (T, N, 3)) of an Arrows3D entity, read with rerun's own reader."""
    from rerun.chunk import RrdReader

    times, vectors, origins = [], [], []
    for chunk in RrdReader(str(path)).stream().to_chunks():
        batch = chunk.to_record_batch()
        if chunk.entity_path != entity or "Arrows3D:vectors" not in batch.schema.names or "sim_time" not in \
                batch.schema.names:
            continue
        times.append(batch.column("sim_time").cast("int64").to_numpy() * 1e-9)
        vectors += [np.array(v) for v in batch.column("Arrows3D:vectors").to_pylist()]
        origins += [np.array(o) for o in batch.column("Arrows3D:origins").to_pylist()]
    return np.concatenate(times), np.stack(vectors), np.stack(origins)


def _label(path, entity, column):
    return _read_component(path, entity, column)[0]


def test_rrd_holds_force_arrows_at_the_grip_points_and_a_blueprint(tmp_path):
    """Arrows3D at ξ_i equal to scale × f_int (float32 in rerun: 1e-6 relative + 1e-7 N·m/N absolute), ξ_d and the
    goal as points, the formation coloured by force, the settings and events, and one blueprint."""
    from rerun.chunk import RrdReader

    rec = _record()
    goal = np.array([[1.0, 2.0, 1.0], [1.0, 1.4, 1.0]])
    write_run_rrd(tmp_path / "run.rrd", rec, goal=goal, settings={"gain": "lqr", "label | with bar": 1},
                  events=[(0.0, "INFO", "start"), (0.199, "INFO", "stop: duration")], recording_id="coopsim-test-1")
    scale = choose_arrow_scale(max(np.linalg.norm(getattr(rec, f), axis=-1).max()
                                   for f in ("f_int", "f_int_true", "f_wrist")))
    for entity, field in (("/world/forces/f_int", "f_int"), ("/world/forces/f_int_true", "f_int_true"),
                          ("/world/forces/f_wrist", "f_wrist")):
        t, vectors, origins = _arrows(tmp_path / "run.rrd", entity)
        np.testing.assert_allclose(t, rec.t, atol=1e-9)
        np.testing.assert_allclose(vectors / scale, getattr(rec, field), rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(origins, rec.xi, rtol=1e-6, atol=1e-6)
        assert f"{100 * scale:g} cm per N" in _label(tmp_path / "run.rrd", entity, "Arrows3D:labels")[0]
    strips = _read_component(tmp_path / "run.rrd", "/world/formation", "LineStrips3D:strips")
    np.testing.assert_allclose(np.array(strips[5][0]), rec.xi[5, [0, 1]], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(np.reshape(_read_component(tmp_path / "run.rrd", "/world/goal", "Points3D:positions"),
                                          (2, 3)), goal, rtol=1e-6)
    assert "label \\| with bar" in _label(tmp_path / "run.rrd", "/info/settings", "TextDocument:text")[0]
    assert len(RrdReader(str(tmp_path / "run.rrd")).blueprints()) == 1


def test_force_colours_and_arrow_scale():
    rgba = color_by_force(np.array([-2.0, 0.0, 1.0, 5.0]), 2.0)
    assert rgba[0, 2] > 200 and rgba[0, 0] < 60  # full squeeze: blue
    assert tuple(rgba[1, :3]) == (150, 150, 150)  # none: grey
    assert 150 < rgba[2, 0] < 230 and tuple(rgba[3]) == (230, 30, 30, 255)  # half and saturated stretch: red
    # (through libm's log10 and pow: within a rounding of the literals on any CPU)
    assert choose_arrow_scale(12.0) == pytest.approx(0.01, rel=1e-12) and \
        choose_arrow_scale(1.0) == pytest.approx(0.1, rel=1e-12) and choose_arrow_scale(0.0) == pytest.approx(0.01, rel=1e-12)
    assert choose_arrow_scale(12.0) * 12.0 <= 0.15


def test_npz_metadata_round_trip_and_old_files(tmp_path):
    rec = _record(n_rows=5)
    meta = {"design_hash": "abc123", "scenario": "paper_bar", "seed": 0, "versions": {"mujoco": "4.0.1"}}
    save_run_npz(tmp_path / "new.npz", rec, metadata=meta)
    save_run_npz(tmp_path / "old.npz", rec)
    assert load_run_metadata(tmp_path / "new.npz") == meta
    assert load_run_metadata(tmp_path / "old.npz") is None
    np.testing.assert_array_equal(load_run_npz(tmp_path / "new.npz").f_int, rec.f_int)


def test_recording_ids_differ_between_the_fast_and_paper_runs_of_one_case(tmp_path):
    """One case (paper_bar, relaxed, IC 0, 0.1 s) run with two designs: two IDs, each naming the case and its design's
    hash, and different even when no hash is passed (``coopsim paper`` passes none: the digest of the run's commands
    tells them apart); written twice, the same run keeps its ID. The second design stands in for the ``paper`` one
    (the fast design with another relaxed gain and the paper preset's hash): designing the paper preset takes ~10 s."""
    from rerun.chunk import RrdReader
    from threadpoolctl import threadpool_limits

    from controller.config import hash_config, preset
    from controller.pipeline import run_design
    from coopsim.scenario import load_scenario
    from sim.loop import run_simulation
    from sim.record.files import write_run

    with threadpool_limits(1):  # one BLAS thread: ~10x faster on 2 shared cores than oversubscribed
        fast = dataclasses.replace(run_design(preset("fast")).to_design(), config_hash=hash_config(preset("fast")))
    designs = {"fast": fast, "paper": dataclasses.replace(fast, gains={**fast.gains, "relaxed": fast.gains["lqr"]},
                                                          config_hash=hash_config(preset("paper")))}
    scenario = load_scenario("paper_bar")
    ids, unnamed = {}, {}
    for name, design in designs.items():
        result = run_simulation(design, scenario, gain="relaxed", ic=0, duration=0.1)
        for copy in ("a", "b"):
            write_run(tmp_path / name / copy, result, design_hash=design.config_hash)
        write_run(tmp_path / name / "unnamed", result)
        (entry,) = RrdReader(str(tmp_path / name / "a" / "run.rrd")).recordings()
        (again,) = RrdReader(str(tmp_path / name / "b" / "run.rrd")).recordings()
        assert entry.recording_id == again.recording_id
        assert entry.recording_id.startswith(f"coopsim-paper_bar-relaxed-ic0-design-{design.config_hash[:12]}-run-")
        ids[name] = entry.recording_id
        unnamed[name] = RrdReader(str(tmp_path / name / "unnamed" / "run.rrd")).recordings()[0].recording_id
    assert ids["fast"] != ids["paper"]
    assert unnamed["fast"] != unnamed["paper"]


def test_row_buffer_gathers_every_kind_of_source_as_a_copy_of_its_values():
    """The compiled row gather against the plain concatenation of the sources, for views with strides, a view of a
    view, a read-only array, an array that is not float64, a callable and a scalar-backed array; later changes of
    the sources reach later rows only (a row is a copy)."""
    from sim.record.buffers import RowBuffer
    from sim.record.schema import SAMPLED_FIELDS, RecordSources, field_shape

    rng = np.random.default_rng(3)
    sizes = {"N": 2, "Q": 5, "J": 3, "T": 0}
    big = rng.normal(size=400)
    read_only = rng.normal(size=400)
    read_only.flags.writeable = False
    sources, start = {}, 0
    for f in SAMPLED_FIELDS:
        shape = field_shape(f, sizes)[1:]
        size = int(np.prod(shape))
        kind = len(sources) % 5
        if kind == 0:  # a strided view of a view
            sources[f.name] = big[start : start + 2 * size][::2].reshape(shape)
        elif kind == 1:  # transposed (not C order)
            sources[f.name] = big[start : start + size].reshape(shape[::-1]).T if len(shape) > 1 else \
                big[start : start + size]
        elif kind == 2:
            sources[f.name] = read_only[start : start + size].reshape(shape)
        elif kind == 3:
            sources[f.name] = (lambda s=start, n=size, sh=shape: big[s : s + n].reshape(sh) * 2.0)
        else:
            sources[f.name] = np.arange(size, dtype=np.float32).reshape(shape)
        start += 2 * size
    rows = RowBuffer(RecordSources(**sources), sizes, nbody=3)

    def expected(k):
        parts = [np.array([float(k)])]
        for f in SAMPLED_FIELDS:
            src = sources[f.name]
            parts.append(np.ravel(src() if callable(src) else src).astype(float))
        return np.concatenate(parts)

    want = []
    for k in range(3):
        rows.append(10 * k)
        want.append(expected(10 * k))
        big[:] = rng.normal(size=big.size)  # the next row sees new values; this one keeps its own
    got = rows.buffer.view()
    assert got.shape == (3, want[0].size)
    assert np.array_equal(got, np.array(want))
    assert rows.arrays()["k"].tolist() == [0, 10, 20]


def test_record_sources_are_typed_by_the_schema():
    """One source per sampled field, by name: a missing or unknown one is refused when the sources are made."""
    from sim.record.schema import SAMPLED_FIELDS, RecordSources

    full = {f.name: np.zeros(1) for f in SAMPLED_FIELDS}
    assert RecordSources(**full).xi is full["xi"]
    missing = dict(full)
    del missing["grip_slip"]
    with pytest.raises(TypeError, match="grip_slip"):
        RecordSources(**missing)
    with pytest.raises(TypeError, match="xi_typo"):
        RecordSources(**full, xi_typo=np.zeros(1))
