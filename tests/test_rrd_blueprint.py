"""The run's blueprint made from chunks stores what rerun stores for the blueprint object with the same camera."""

import itertools
import uuid

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

import sim.record.rrd_blueprint as rb


def _stored_blueprint(path) -> dict:
    """Every blueprint column in ``path`` but the row ids and ``log_time``: (entity, column, static, Arrow type,
    field metadata) → its values, read with rerun's own reader."""
    reader = RrdReader(str(path))
    (store,) = reader.blueprints()
    out = {}
    for chunk in reader.stream(store=store).to_chunks():
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if name in ("rerun.controls.RowId", "log_time"):
                continue
            field = batch.schema.field(name)
            key = (chunk.entity_path, name, chunk.is_static, str(field.type), tuple(sorted(field.metadata.items())))
            out.setdefault(key, []).extend(batch.column(name).to_pylist())
    return out


def _save(path, blueprint) -> None:
    rec = rr.RecordingStream("coopsim", recording_id="test", send_properties=False)
    rec.save(str(path), default_blueprint=blueprint)
    rec.log("a", rr.Scalars(1.0))
    rec.flush()
    rec.disconnect()


@pytest.fixture
def same_ids(monkeypatch):
    """rerun's views and containers take the ids 1, 2, … from each call of the returned function on."""
    counter = itertools.count(1)

    def restart():
        nonlocal counter
        counter = itertools.count(1)

    monkeypatch.setattr(uuid, "uuid4", lambda: uuid.UUID(int=next(counter)))
    rb._layout_chunks.cache_clear()
    yield restart
    rb._layout_chunks.cache_clear()  # not to leave the ids 1, 2, … to later tests


@pytest.mark.parametrize("camera", [(np.array([0.1, 0.2, 0.3]), np.array([1.5, -0.5, 1.0])), (None, None)])
def test_the_run_blueprint_stores_what_the_blueprint_object_stores(tmp_path, same_ids, camera):
    look_target, eye = camera
    same_ids()
    _save(tmp_path / "chunks.rrd", rb.make_run_blueprint(look_target, eye))
    same_ids()
    _save(tmp_path / "object.rrd", rb.make_blueprint(look_target, eye))
    chunks, reference = _stored_blueprint(tmp_path / "chunks.rrd"), _stored_blueprint(tmp_path / "object.rrd")
    assert chunks == reference
    cameras = {k: v for k, v in reference.items() if k[1] == "EyeControls3D:position"}
    if eye is None:
        assert not cameras
    else:  # the camera is there, where this run put it (float32 as rerun stores it)
        ((_, position),) = cameras.items()
        np.testing.assert_allclose(np.ravel(position[0]), eye, rtol=1e-6)


def test_each_run_blueprint_has_its_own_camera(tmp_path):
    """The layout is made once; the camera is each run's own."""
    for k, eye in enumerate([np.array([1.0, 0.0, 1.0]), np.array([0.0, 2.0, 1.5])]):
        _save(tmp_path / f"{k}.rrd", rb.make_run_blueprint(np.zeros(3), eye))
        stored = _stored_blueprint(tmp_path / f"{k}.rrd")
        (position,) = [v for key, v in stored.items() if key[1] == "EyeControls3D:position"]
        np.testing.assert_allclose(np.ravel(position[0]), eye, rtol=1e-6)
    assert rb._layout_chunks.cache_info().misses <= 1
