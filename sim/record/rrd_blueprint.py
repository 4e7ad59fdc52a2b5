"""The layout a run's recording opens on (its rerun blueprint), and the same layout made cheaply for every run.

rerun turns a :class:`rerun.blueprint.Blueprint` into its stored form by logging one archetype per view, container
and panel (one ``log`` call each, in Python, for every recording). Only the 3-D camera (``EyeControls3D``: where the
viewer opens, near the team's last position) differs between runs; :func:`make_run_blueprint` therefore converts the
rest to chunks once per process and adds one chunk for the camera: what rerun's sinks store is what they store for
:func:`make_blueprint` with the same camera (the same entities, components and values, on the same ``blueprint``
timeline at sequence 0), except for the views' and containers' ids (random in rerun, made once per process here) and
the ``log_time`` of the layout's chunks (when they were made). Timings: docs/speed.md.
"""

from __future__ import annotations

import functools
import time

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import Chunk

from sim.record.schema import RECORD_PLOTS


def make_blueprint(look_target: np.ndarray | None = None, eye: np.ndarray | None = None,
                   tracking_entity: str | None = None) -> rrb.Blueprint:
    """The layout every recording opens on: the 3-D view (left; its camera at ``eye`` looking at ``look_target``
    [m], if given, and following ``tracking_entity``) beside the force, distance and formation-error plots, the
    run's settings and its events (right)."""
    return _make_layout(_make_3d_view(_make_eye_controls(look_target, eye, tracking_entity)))


def _make_eye_controls(look_target: np.ndarray | None, eye: np.ndarray | None,
                       tracking_entity: str | None = None) -> rrb.EyeControls3D | None:
    if look_target is None or eye is None:
        return None
    return rrb.EyeControls3D(position=[float(v) for v in eye], look_target=[float(v) for v in look_target],
                             eye_up=[0.0, 0.0, 1.0], tracking_entity=tracking_entity)


def _make_3d_view(controls: rrb.EyeControls3D | None) -> rrb.Spatial3DView:
    return rrb.Spatial3DView(origin="/world", name="3-D: bodies, f_int arrows, formation edges by force",
                             eye_controls=controls)


#: the schema's plot views, force first (its rows 3, the others' 2)
_VIEW_ORDER = tuple(dict.fromkeys([p.view for p in RECORD_PLOTS if p.name.startswith("f_")]
                                  + [p.view for p in RECORD_PLOTS]))
_PLOT_SHARES = tuple(3 if i == 0 else 2 for i in range(len(_VIEW_ORDER)))


def _make_plot_views() -> list[rrb.TimeSeriesView]:
    """One time-series view per distinct ``view`` of :data:`sim.record.schema.RECORD_PLOTS`, holding its plots."""
    return [rrb.TimeSeriesView(origin="/", contents=[f"/plots/{p.name}/**" for p in RECORD_PLOTS if p.view == view],
                               name=view) for view in _VIEW_ORDER]


def _make_layout(view_3d: rrb.Spatial3DView) -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            view_3d,
            rrb.Vertical(
                *_make_plot_views(),
                rrb.Horizontal(rrb.TextDocumentView(origin="/info/settings", name="settings"),
                               rrb.TextLogView(origin="/info/events", name="events")),
                row_shares=[*_PLOT_SHARES, 2],
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


class ChunkedBlueprint:
    """A blueprint given as its chunks, accepted wherever rerun takes a ``default_blueprint`` (``save``,
    ``set_sinks``): rerun's ``create_in_memory_blueprint`` asks a blueprint for ``to_blueprint()`` and then for
    ``_log_to_stream(stream)``, which here sends the chunks as they are (one call)."""

    def __init__(self, chunks: tuple[Chunk, ...]) -> None:
        self.chunks = chunks

    def to_blueprint(self) -> ChunkedBlueprint:
        return self

    def _log_to_stream(self, stream: rr.RecordingStream) -> None:
        stream.send_chunks(list(self.chunks))


class _Capture:
    """Stands in for rerun's blueprint stream: remembers what a blueprint logs, in order."""

    def __init__(self) -> None:
        self.logged: list[tuple[str, rr.AsComponents]] = []

    def log(self, entity: str, archetype: rr.AsComponents) -> None:
        self.logged.append((entity, archetype))


def _blueprint_chunk(entity: str, archetype: rr.AsComponents, log_time_ns: int) -> Chunk:
    """``archetype`` at ``entity`` as the one-row chunk a blueprint stream's ``log`` makes (timelines ``blueprint``
    at sequence 0 and ``log_time``)."""
    columns = []
    for batch in archetype.as_component_batches():
        n = len(batch.as_arrow_array())
        columns.append(rr.ComponentColumn(batch.component_descriptor(), batch,
                                          offsets=np.array([0, n], dtype=np.int32)))
    index = [rr.TimeColumn("blueprint", sequence=[0]),
             rr.TimeColumn("log_time", timestamp=np.array([log_time_ns], dtype="datetime64[ns]"))]
    return Chunk.from_columns(entity, index, columns)


@functools.lru_cache(maxsize=1)
def _layout_chunks() -> tuple[tuple[Chunk, ...], tuple[Chunk, ...], str]:
    """The layout without a camera as chunks, split where the 3-D view's camera goes (after the view's own chunk,
    where rerun logs it), and the entity of that camera."""
    view_3d = _make_3d_view(None)
    capture = _Capture()
    _make_layout(view_3d)._log_to_stream(capture)
    now = time.time_ns()
    chunks = [_blueprint_chunk(entity, archetype, now) for entity, archetype in capture.logged]
    split = 1 + [entity for entity, _ in capture.logged].index(view_3d.blueprint_path())
    return tuple(chunks[:split]), tuple(chunks[split:]), f"{view_3d.blueprint_path()}/EyeControls3D"


def make_run_blueprint(look_target: np.ndarray | None = None, eye: np.ndarray | None = None) -> ChunkedBlueprint:
    """:func:`make_blueprint` (camera at ``eye`` [m] looking at ``look_target`` [m], if both are given) as chunks:
    the layout's made once per process, the camera's now."""
    before, after, camera_entity = _layout_chunks()
    controls = _make_eye_controls(look_target, eye)
    if controls is None:
        return ChunkedBlueprint(before + after)
    return ChunkedBlueprint((*before, _blueprint_chunk(camera_entity, controls, time.time_ns()), *after))
