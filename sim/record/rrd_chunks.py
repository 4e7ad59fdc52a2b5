"""A rerun recording's data gathered as chunks and sent in one call: what :func:`sim.record.write_run_rrd` uses
instead of one ``log`` or ``send_columns`` call per entity.

Each ``log``/``send_columns`` call has a fixed cost in Python (argument checks, the archetype's conversion to
Arrow, the error wrapper) whatever its size, and a run's recording has many entities (every body's transforms, every
edge's series): per entity, that fixed cost rather than the data dominates (figures: docs/speed.md). Here the entities
that share a layout (the bodies' transforms, the scalar series, the force arrows, the paths) are converted to Arrow
once, stacked entity after entity, and each entity's chunk takes its slice; static archetypes become one-row
static chunks (``rerun.chunk.Chunk.from_columns`` with no index, which is what ``log(..., static=True)`` stores);
all chunks go to the stream in one :meth:`rerun.RecordingStream.send_chunks`. The components, their descriptors and their
values are those the per-entity calls store (rerun's own archetype ``columns``/``as_component_batches`` make
them): a reader (``rerun.chunk.RrdReader``) sees the same entities with the same values.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import pyarrow as pa
import rerun as rr
from rerun.chunk import Chunk


class _Column:
    """A component column whose Arrow list array (one list of instances per row) is made: what
    ``Chunk.from_columns`` asks of a column (``component_descriptor``, ``as_arrow_array``)."""

    __slots__ = ("array", "descriptor")

    def __init__(self, descriptor: rr.ComponentDescriptor, array: pa.Array) -> None:
        self.descriptor, self.array = descriptor, array

    def component_descriptor(self) -> rr.ComponentDescriptor:
        return self.descriptor

    def as_arrow_array(self) -> pa.Array:
        return self.array


class RecordingChunks:
    """The chunks of one recording, in the order they were added; :meth:`send` sends them all."""

    def __init__(self) -> None:
        self.chunks: list[Chunk] = []

    def add_static(self, entity: str, archetype: rr.AsComponents) -> None:
        """``archetype`` at ``entity``, static: one row holding each of its components' batch."""
        columns = []
        for batch in archetype.as_component_batches():
            n = len(batch.as_arrow_array())
            columns.append(rr.ComponentColumn(batch.component_descriptor(), batch,
                                              offsets=np.array([0, n], dtype=np.int32)))
        self.chunks.append(Chunk.from_columns(entity, [], columns))

    def add_columns(self, entity: str, index: rr.TimeColumn, columns: rr.ComponentColumnList) -> None:
        """Columns (one row per time of ``index``) at ``entity``, as ``send_columns`` would send them."""
        self.chunks.append(Chunk.from_columns(entity, [index], list(columns)))

    def add_stacked(self, entities: Sequence[str], index: rr.TimeColumn | Sequence[rr.TimeColumn] | None,
                    columns: rr.ComponentColumnList, per_row: int = 1) -> None:
        """One chunk per entity from ``columns`` made for all of them at once (one conversion to Arrow): entity after
        entity, each its block of rows of ``per_row`` instances. ``index``: one time column that every entity shares,
        one per entity (entities of different lengths), or None for one static row per entity.

        ``columns`` are unpartitioned (rerun's ``Archetype.columns``: one instance per element); entity e's rows are
        the rows of its block, its row r the instances ``(start_e + r)·per_row … (start_e + r + 1)·per_row − 1``.
        The rows of all entities form one Arrow list array, which each chunk takes a slice of (no copy)."""
        if index is None:
            indexes: list[rr.TimeColumn | None] = [None] * len(entities)
            counts = [1] * len(entities)
        elif isinstance(index, rr.TimeColumn):
            indexes, counts = [index] * len(entities), [len(index.as_arrow_array())] * len(entities)
        else:
            indexes = list(index)
            if len(indexes) != len(entities):
                raise ValueError(f"add_stacked: {len(indexes)} time columns for {len(entities)} entities")
            counts = [len(i.as_arrow_array()) for i in indexes]
        n_rows = sum(counts)
        flat = [(c.component_descriptor(), c.component_batch.as_arrow_array()) for c in columns]
        for descriptor, values in flat:
            if len(values) != n_rows * per_row:
                raise ValueError(f"add_stacked: {len(values)} instances of {descriptor} for {len(entities)} "
                                 f"entities of {n_rows} rows in all (per_row={per_row})")
        offsets = np.arange(0, n_rows * per_row + 1, per_row, dtype=np.int32)
        lists = [(descriptor, pa.ListArray.from_arrays(offsets, values)) for descriptor, values in flat]
        start = 0
        for entity, entity_index, count in zip(entities, indexes, counts, strict=True):
            sliced = [_Column(descriptor, rows.slice(start, count)) for descriptor, rows in lists]
            self.chunks.append(Chunk.from_columns(entity, [] if entity_index is None else [entity_index], sliced))
            start += count

    def add_chunks(self, chunks: Iterable[Chunk]) -> None:
        """Chunks made before (e.g. once per process for what every recording of a scene holds)."""
        self.chunks.extend(chunks)

    def send(self, rec: rr.RecordingStream) -> None:
        """Every chunk to ``rec`` in one call (the chunks take ``rec``'s recording id)."""
        rec.send_chunks(self.chunks)
        self.chunks = []
