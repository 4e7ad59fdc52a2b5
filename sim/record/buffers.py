"""What a run keeps while it runs: rows every ``record_every`` steps and a few values every step, in buffers that grow
in chunks — memory follows the work done, not the duration bound asked for (a run bounded at 1e5 s that settles
after 21 s holds 21 s of data).

:class:`GrowingArray` is the one buffer type: ``append`` writes a row into the current chunk (a new chunk of
``chunk`` rows is allocated when it is full), ``view`` concatenates what was written. The per-step edge values are
written by the impedance step's compiled tail into a chunk the record stage hands it
(:meth:`GrowingArray.new_chunk`, ``ImpedanceLayer.bind_history``; the last chunk cut to the rows written by
:meth:`GrowingArray.trim_last`); a row of :class:`RowBuffer` is a compiled gather into the slot
:meth:`GrowingArray.claim_row` gives.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numba
import numpy as np

from coopsim.errors import ConfigError
from sim.entry import entry_point
from sim.record.schema import SAMPLED_FIELDS, RecordSources, field_shape


class GrowingArray:
    """A (rows, *shape) float array that grows by chunks of ``chunk`` rows, filled row by row."""

    def __init__(self, shape: tuple[int, ...], chunk: int = 4096, fill: float = np.nan, dtype=float) -> None:
        if chunk < 1:
            raise ValueError(f"chunk must be >= 1; received {chunk}")
        self.shape, self.chunk, self.fill, self.dtype = tuple(shape), int(chunk), fill, dtype
        self._chunks: list[np.ndarray] = []
        self._cur: np.ndarray | None = None
        self._i = self.chunk  # index into the current chunk (full: a new one is needed)
        self.rows = 0
        self.taken = 0
        """Rows handed over by :meth:`take` (to a stream on disk) so far."""
        self._base = 0  # rows in the chunks dropped after :meth:`take` (they are on disk)

    def next_row(self) -> np.ndarray:
        """The next row (a view into the current chunk) to write into; counts it as written."""
        chunk, i = self.claim_row()
        return chunk[i]

    def claim_row(self) -> tuple[np.ndarray, int]:
        """The current chunk and the index in it of the next row, counted as written: for a caller that writes the
        row itself (a compiled copy into ``chunk[i]``, with no view made per row)."""
        if self._i == self.chunk:
            self._cur = np.full((self.chunk, *self.shape), self.fill, dtype=self.dtype)
            self._chunks.append(self._cur)
            self._i = 0
        i = self._i
        self._i += 1
        self.rows += 1
        return self._cur, i

    def new_chunk(self) -> np.ndarray:
        """A new chunk (``chunk`` rows) for a caller that fills rows itself (the loop's per-step values: one index
        per step instead of a method call); the caller passes the rows it wrote to :meth:`view`."""
        self._cur = np.full((self.chunk, *self.shape), self.fill, dtype=self.dtype)
        self._chunks.append(self._cur)
        self._i = self.chunk
        return self._cur

    def trim_last(self, rows: int) -> None:
        """Keep only the first ``rows`` rows of the last chunk (a caller that filled it itself and goes on in a new
        one before it is full): :meth:`view` then joins the chunks without the rows never written."""
        if not self._chunks or not 0 <= rows <= len(self._chunks[-1]):
            raise ValueError(f"trim_last: rows must be within the last chunk's {len(self._chunks[-1]) if self._chunks else 0}; "
                             f"received {rows}")
        self._chunks[-1] = self._chunks[-1][:rows]

    def append(self, values) -> None:
        """Write one row."""
        if self._i == self.chunk:
            self.new_chunk()
            self._i = 0
        self._cur[self._i] = values
        self._i += 1
        self.rows += 1

    def peek(self, upto: int) -> np.ndarray:
        """Rows [:attr:`taken`, ``upto``) as one array (a copy), for a stream on disk; :meth:`release` them once
        they are written (a failed write loses nothing: they are still held)."""
        start, stop, pos, parts = self.taken - self._base, int(upto) - self._base, 0, []
        if stop < start:
            raise ValueError(f"peek: upto must be >= the rows taken ({self.taken}); received {upto}")
        for c in self._chunks:
            lo, hi = max(start - pos, 0), min(stop - pos, len(c))
            if lo < hi:
                parts.append(c[lo:hi])
            pos += len(c)
        if pos < stop:
            raise ValueError(f"peek: upto {upto} is beyond the {self._base + pos} rows held")
        return np.concatenate(parts) if len(parts) > 1 else parts[0].copy() if parts else \
            np.zeros((0, *self.shape), self.dtype)

    def release(self, upto: int) -> None:
        """Count the rows before ``upto`` as taken (on disk) and drop the chunks wholly taken before the current one
        (memory then holds at most the current chunk and what is not taken yet). After a release, :meth:`view` is
        no longer whole: read the record back from the stream."""
        self.taken = max(self.taken, int(upto))
        while len(self._chunks) > 1 and self._base + len(self._chunks[0]) <= self.taken:
            self._base += len(self._chunks.pop(0))

    def view(self, rows: int | None = None) -> np.ndarray:
        """The first ``rows`` rows written (default all) as one array (a copy)."""
        if self._base:
            raise ValueError("view: rows were handed to a stream and dropped (GrowingArray.release); read the stream")
        rows = self.rows if rows is None else min(int(rows), sum(len(c) for c in self._chunks))
        if not self._chunks:
            return np.full((0, *self.shape), self.fill, dtype=self.dtype)
        out = np.concatenate(self._chunks) if len(self._chunks) > 1 else self._chunks[0]
        return out[:rows].copy()

    @property
    def nbytes(self) -> int:
        """Memory held now [bytes]."""
        return sum(c.nbytes for c in self._chunks)


ROW_CHUNK = 1024
"""Rows grow by this many at a time."""
MAX_SOURCES = 16
"""The arrays one compiled row gather reads from (one signature of :func:`gather_row`: unused places are empty)."""


@numba.njit(cache=True)
def gather_row(rows, i, bases, table):
    """rows[i, table[j, 0]] = bases[table[j, 1]][table[j, 2]] for every entry j: row ``i`` of a chunk gathered
    from the live arrays ``bases`` (flat float64) in one call."""
    for j in range(table.shape[0]):
        rows[i, table[j, 0]] = bases[table[j, 1]][table[j, 2]]


@numba.njit(cache=True)
def copy_poses(pos, quat, i, xpos, xquat):
    """pos[i] = xpos, quat[i] = xquat (chunks of (nbody, 3) and (nbody, 4) rows) in one call."""
    for b in range(pos.shape[1]):
        for a in range(3):
            pos[i, b, a] = xpos[b, a]
        for a in range(4):
            quat[i, b, a] = xquat[b, a]


def _flat_root(a: np.ndarray) -> np.ndarray | None:
    """The flat (1-D, contiguous, writeable float64) array whose memory ``a`` views, or None (another dtype, a
    read-only array, memory not one contiguous block)."""
    root = a
    while isinstance(root.base, np.ndarray):
        root = root.base
    if root.dtype != np.float64 or a.dtype != np.float64 or not root.flags.c_contiguous or \
            not root.flags.writeable:
        return None
    return root.reshape(-1)


def _element_indices(a: np.ndarray, root: np.ndarray) -> np.ndarray | None:
    """The indices into ``root`` of ``a``'s elements in C order (``a.ravel()``'s), or None if some lie outside."""
    offset = np.full(a.shape, a.__array_interface__["data"][0] - root.__array_interface__["data"][0], np.int64)
    for axis, (size, stride) in enumerate(zip(a.shape, a.strides, strict=True)):
        shape = [1] * a.ndim
        shape[axis] = size
        offset = offset + (np.arange(size, dtype=np.int64) * stride).reshape(shape)
    offset = offset.ravel()
    if offset.size and (np.any(offset % 8) or offset.min() < 0 or offset.max() >= 8 * root.size):
        return None
    return offset // 8


class RowBuffer:
    """The rows of a run (every ``record_every`` steps), in one growing buffer: each row is the step number and
    then every sampled field of :data:`sim.record.schema.SAMPLED_FIELDS`, concatenated.

    ``sources``: a :class:`sim.record.schema.RecordSources`, each sampled field's live array (read at each row) or a
    callable returning the array (for what is computed or gathered at a row); ``sizes``: the record's dimensions N, Q, J (:func:`sim.record.schema.field_shape`);
    ``nbody``: MuJoCo's body count (the poses). A row is one compiled gather (:func:`gather_row`) from the live
    arrays' memory (each array source is a view of a flat float64 array: the table holds, per entry of the row,
    which array and which index); a callable's result is first copied into a buffer of its own, which the gather
    reads like any other source. The numbers are copies, so a row holds its sources' values bit for bit.
    """

    def __init__(self, sources: RecordSources, sizes: Mapping[str, int], nbody: int) -> None:
        warm_up()
        if not isinstance(sources, RecordSources):
            raise ConfigError(f"RowBuffer: sources must be a sim.record.schema.RecordSources (one per sampled field); "
                              f"received {type(sources).__name__}")
        self.slices, start = {"k": slice(0, 1)}, 1
        self.shapes = {}
        self._k = np.zeros(1)
        self._calls: list[tuple[np.ndarray, Callable[[], np.ndarray]]] = []  # (its buffer, callable) per row
        self._copies: list[tuple[np.ndarray, np.ndarray]] = []  # (its buffer, array) per row: not a view
        roots: dict[tuple[int, int], int] = {}
        bases: list[np.ndarray] = []
        table = []

        def add(values: np.ndarray, dst: int) -> bool:
            root = _flat_root(values)
            idx = None if root is None else _element_indices(values, root)
            if idx is None:
                return False
            key = (root.__array_interface__["data"][0], root.size)
            if key not in roots:
                if len(bases) == MAX_SOURCES:
                    return False
                roots[key] = len(bases)
                bases.append(root)
            table.append(np.stack([np.arange(dst, dst + idx.size), np.full(idx.size, roots[key]), idx], axis=1))
            return True

        add(self._k, 0)
        for f in SAMPLED_FIELDS:
            shape = field_shape(f, {**sizes, "T": 0})[1:]
            size = int(np.prod(shape))
            self.slices[f.name], self.shapes[f.name] = slice(start, start + size), shape
            src = getattr(sources, f.name)
            if not isinstance(src, np.ndarray) or not add(src, start):  # computed at each row, or not a view
                buffer = np.zeros(size)
                if isinstance(src, np.ndarray):
                    self._copies.append((buffer.reshape(src.shape), src))
                else:
                    self._calls.append((buffer.reshape(shape), src))
                if not add(buffer, start):
                    raise ConfigError(f"RowBuffer: more than {MAX_SOURCES} source arrays")
            start += size
        self._bases = tuple(bases) + tuple(np.zeros(0) for _ in range(MAX_SOURCES - len(bases)))
        self._table = np.ascontiguousarray(np.concatenate(table), np.int64)
        self._gather = self._copy_poses = None
        self._pose_sources: tuple = (None, None)
        self.buffer = GrowingArray((start,), ROW_CHUNK)
        self.pos, self.quat = GrowingArray((nbody, 3), ROW_CHUNK), GrowingArray((nbody, 4), ROW_CHUNK)
        self.count = 0
        self.last_step = -1

    def append(self, k: int) -> None:
        """One row: step ``k`` and every source's value now."""
        self._k[0] = k
        for buffer, array in self._copies:
            buffer[...] = array
        for buffer, call in self._calls:
            buffer[...] = call()
        chunk, i = self.buffer.claim_row()
        if self._gather is None:  # the compiled entry point (loaded once; every row has the same types)
            self._gather = entry_point(gather_row, chunk, i, self._bases, self._table)
        self._gather(chunk, i, self._bases, self._table)
        self.count += 1
        self.last_step = k

    def set_poses(self, xpos: np.ndarray, xquat: np.ndarray) -> None:
        """The body poses of the last row (written once per row, after its physics step)."""
        if self.pos.rows < self.count - 1:
            self._pad_poses(self.count - 1)
        (pos, i), (quat, _) = self.pos.claim_row(), self.quat.claim_row()
        if xpos is not self._pose_sources[0] or xquat is not self._pose_sources[1]:  # typed for these arrays
            self._copy_poses = entry_point(copy_poses, pos, quat, i, xpos, xquat)
            self._pose_sources = (xpos, xquat)
        self._copy_poses(pos, quat, i, xpos, xquat)

    def _pad_poses(self, rows: int) -> None:
        """NaN poses up to ``rows`` (rows whose step never came: an interrupt between a row and its step)."""
        while self.pos.rows < rows:
            self.pos.next_row()
            self.quat.next_row()

    def arrays(self) -> dict[str, np.ndarray]:
        """Each sampled field's rows (count, *shape), and ``k`` (count,) as integers."""
        rows = self.buffer.view(self.count)
        out = {name: rows[:, sl].reshape(self.count, *self.shapes[name]) for name, sl in self.slices.items()
               if name != "k"}
        out["k"] = rows[:, 0].astype(int)
        return out

    def flush(self, stream) -> None:
        """Hand the rows written since the last flush, and the poses set since, to ``stream`` (a
        :class:`sim.record.stream.StreamWriter`); the chunks wholly on disk are dropped, and rows whose write
        failed (OSError: a full disk) are kept for the next flush."""
        count = self.count
        if self.buffer.taken < count:
            rows = self.buffer.peek(count)
            stream.append("rows", {name: rows[:, 0] if name == "k" else rows[:, sl]
                                   for name, sl in self.slices.items()})
            self.buffer.release(count)
        n = self.pos.rows
        if self.pos.taken < n:
            stream.append("poses", {"xpos": self.pos.peek(n), "xquat": self.quat.peek(n)})
            self.pos.release(n)
            self.quat.release(n)

    def poses(self) -> tuple[np.ndarray, np.ndarray]:
        self._pad_poses(self.count)
        return self.pos.view(self.count), self.quat.view(self.count)


_WARMED: list[bool] = []


def warm_up() -> None:
    """Compile (or load from numba's cache) the row gather and the pose copy once per process, on throw-away
    arrays (a RowBuffer does it when built, so that compiling is never inside a run's loop), and the rerun
    writer's first conversion to Arrow (:func:`sim.record.warm_up`)."""
    if _WARMED:
        return
    _WARMED.append(True)
    from sim.record import rrd as record

    record.warm_up()
    gather_row(np.zeros((1, 1)), 0, tuple(np.zeros(1) for _ in range(MAX_SOURCES)), np.zeros((1, 3), np.int64))
    copy_poses(np.zeros((1, 1, 3)), np.zeros((1, 1, 4)), 0, np.zeros((1, 3)), np.zeros((1, 4)))
