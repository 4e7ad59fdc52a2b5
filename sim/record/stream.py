"""A run's record streamed to disk while it runs: ``run.partial/`` in the run's folder.

The loop's buffers hold at most one chunk of each table; everything older is on disk, so a run's memory does not grow
with its duration, and a run that is killed (SIGKILL, an OOM kill, a second Ctrl-C while the files are written) leaves
its rows up to the last flush (every :data:`FLUSH_STEPS` steps: 1 s of simulated time at 1 kHz) readable.

Layout of ``run.partial/``:

- ``stream.json`` — what the tables need to be read back into a :class:`~sim.record.schema.RunRecord` (the dimensions, the
  step, the edges, the platform's qpos indices, the carried masses, the scene's gravity, the bodies drawn) and what the run was (scenario,
  controller, initial condition, settings, goal, scene file), written once, atomically, before the first step;
- ``rows.arrows`` — the rows every ``record_every`` steps: ``k`` (the step) and one column per sampled field of
  :data:`sim.record.schema.SAMPLED_FIELDS` (a fixed-size list of the field's values, C order);
- ``poses.arrows`` — each row's body poses: ``xpos`` (nbody · 3) and ``xquat`` (nbody · 4), MuJoCo's order;
- ``steps.arrows`` — every physics step: ``edges`` (6 E: each edge's force difference and length vector) and
  ``bar_spring`` (the bar's axial spring force, −qfrc_passive; 0 without a bar).

Each table is an Arrow IPC *stream* (``pyarrow.ipc``; pandas, polars and DuckDB read it too): record batches appended
one after another with no footer, so a file cut anywhere holds every batch before the cut, and the reader here stops
at a torn last batch. One file per table, not one file per chunk: a 1e5 s run appends 1e5 batches, not 1e5 files.
Writes go straight to the file descriptor (``pyarrow.OSFile``, unbuffered), so a killed process loses only the rows
after its last flush; nothing is fsynced (a machine crash may lose what the OS had not written yet).

The streamed values are the loop's own float64 bits: a record read back from the stream is bit-identical to the one
the loop would have kept in memory (tests/test_record_stream.py).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from coopsim.atomic import write_json_atomic
from coopsim.errors import ConfigError

STREAM_DIR = "run.partial"
"""The folder inside a run's folder that holds the streamed record (removed once the run's files are written)."""
META_FILE = "stream.json"
FLUSH_STEPS = 1000
"""The loop writes what is new to the stream every this many steps (1 s simulated at 1 kHz): what a kill loses."""
FORMAT = "coopsim-stream-1"
TABLES = ("rows", "poses", "steps")


class StreamError(ConfigError):
    """A streamed record that cannot be read (no ``stream.json``, another format, a table missing)."""


class _Table:
    """One Arrow IPC stream file, opened at its first batch (its schema is that batch's)."""

    def __init__(self, path: Path) -> None:
        self.path, self._sink, self._writer, self.rows = path, None, None, 0

    def append(self, columns: Mapping[str, np.ndarray]) -> None:
        """Append one batch: each column (rows, width) float64 as a fixed-size list (width 1: a plain column)."""
        arrays, names, n = [], [], None
        for name, values in columns.items():
            values = np.ascontiguousarray(values)
            n = len(values) if n is None else n
            flat = pa.array(values.reshape(-1))
            width = int(np.prod(values.shape[1:], dtype=np.int64))
            arrays.append(flat if values.ndim == 1 else pa.FixedSizeListArray.from_arrays(flat, width))
            names.append(name)
        if not n:
            return
        batch = pa.RecordBatch.from_arrays(arrays, names=names)
        if self._writer is None:
            self._sink = pa.OSFile(str(self.path), "wb")
            self._writer = pa.ipc.new_stream(self._sink, batch.schema)
        self._writer.write_batch(batch)
        self._sink.flush()
        self.rows += n

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._sink.close()
            self._writer = self._sink = None


class StreamWriter:
    """The writer of a ``run.partial/`` folder (see the module docstring): ``meta`` is written at once (the folder is
    made, a stream left there by an earlier run is replaced); :meth:`append` adds a batch to one table."""

    def __init__(self, folder: str | os.PathLike[str], meta: Mapping[str, Any]) -> None:
        self.folder = Path(folder)
        remove_stream(self.folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        write_json_atomic(self.folder / META_FILE, {"format": FORMAT, **meta})
        self.tables = {name: _Table(self.folder / f"{name}.arrows") for name in TABLES}

    def append(self, table: str, columns: Mapping[str, np.ndarray]) -> None:
        self.tables[table].append(columns)

    def close(self) -> None:
        for t in self.tables.values():
            t.close()


def remove_stream(folder: str | os.PathLike[str]) -> None:
    """Remove a ``run.partial/`` folder's files and the folder (nothing else: a folder of other files, a file or a
    link of that name is refused with :class:`ConfigError`, and nothing is removed)."""
    folder = Path(folder)
    if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
        kind = "a symbolic link" if folder.is_symlink() else "a file"
        raise ConfigError(f"{folder} is {kind}, not a coopsim stream folder; remove it or choose another output "
                          "folder")
    if not folder.exists():
        return
    names = {META_FILE, *(f"{t}.arrows" for t in TABLES)}
    others = sorted(p.name for p in folder.iterdir()
                    if (p.name not in names and not p.name.startswith(f".{META_FILE}")) or not p.is_file()
                    or p.is_symlink())
    if others:
        raise ConfigError(f"{folder} is not a coopsim stream folder (it holds {others[:5]}); remove it or choose "
                          "another output folder")
    for p in folder.iterdir():
        p.unlink()
    folder.rmdir()


def _read_table(path: Path) -> tuple[dict[str, np.ndarray], bool]:
    """A table's columns (name → (rows, *width) float64) and whether the file ended cleanly (False: a torn last
    batch, or no end-of-stream marker: the writer was killed)."""
    if not path.exists():
        return {}, False
    batches, clean = [], True
    with pa.OSFile(str(path), "rb") as source:
        try:
            reader = pa.ipc.open_stream(source)
        except (pa.ArrowInvalid, OSError):  # killed before its first batch was whole
            return {}, False
        while True:
            try:
                batches.append(reader.read_next_batch())
            except StopIteration:
                break
            except (pa.ArrowInvalid, OSError):  # the batch the writer was killed in
                clean = False
                break
    out: dict[str, np.ndarray] = {}
    if not batches:
        return out, clean
    # each column joined in Arrow first, then turned into numpy once (a call per column, not per column and batch:
    # a 180 s run's ~400 batches took 34 ms, ~5 ms so); the same values, in a fresh writeable array as before
    table = pa.Table.from_batches(batches)
    for i, name in enumerate(table.schema.names):
        col = table.column(i).combine_chunks()
        if pa.types.is_fixed_size_list(col.type):
            values = col.flatten().to_numpy(zero_copy_only=False).reshape(len(col), col.type.list_size)
        else:
            values = col.to_numpy(zero_copy_only=False)
        out[name] = np.array(values)  # a copy: Arrow's buffers are read-only and belong to the file's batches
    return out, clean


@dataclass(frozen=True)
class StreamedRun:
    """A ``run.partial/`` folder read back: its ``meta`` (``stream.json``), the ``rows`` (field name → (T, ...) as
    the loop's row buffer gives them, ``k`` as integers), the rows' body poses ``xpos`` (T, nbody, 3) and ``xquat``
    (T, nbody, 4) (NaN for a row whose step never came), and the per-step series ``edges`` (S, 6 E) and
    ``bar_spring`` (S,)."""

    meta: dict
    rows: dict[str, np.ndarray]
    xpos: np.ndarray
    xquat: np.ndarray
    edges: np.ndarray
    bar_spring: np.ndarray

    def history(self, n_steps: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The first ``n_steps`` (default all) steps' ``edges`` and ``bar_spring``, at least one row: NaN for a run
        that took no step, as the loop's in-memory chunk holds then (its first row, never written)."""
        edges, spring = self.edges[:n_steps], self.bar_spring[:n_steps]
        if not len(edges):
            edges, spring = np.full((1, edges.shape[1]), np.nan), np.full(1, np.nan)
        return edges, spring


def read_stream(folder: str | os.PathLike[str], *, rows: int | None = None) -> StreamedRun:
    """Read a ``run.partial/`` folder (see the module docstring), a killed run's included: every whole batch of each
    table. The rows are cut to those whose poses and steps are on disk as well (a kill between the tables'
    flushes), or to ``rows``. :class:`StreamError` names what is missing."""
    folder = Path(folder)
    meta_path = folder / META_FILE
    try:
        meta = json.loads(meta_path.read_text())
    except FileNotFoundError:
        raise StreamError(f"{folder}: no {META_FILE}; not a streamed coopsim record") from None
    except (OSError, ValueError) as exc:
        raise StreamError(f"{meta_path} cannot be read ({exc}); not a streamed coopsim record") from exc
    if meta.get("format") != FORMAT:
        raise StreamError(f"{meta_path}: format {meta.get('format')!r}; expected {FORMAT!r}")
    sizes, nbody = meta["sizes"], int(meta["nbody"])
    table, _ = _read_table(folder / "rows.arrows")
    poses, _ = _read_table(folder / "poses.arrows")
    steps, _ = _read_table(folder / "steps.arrows")
    n_rows = len(table.get("k", ()))
    if rows is not None:
        n_rows = min(n_rows, rows)
    k = table["k"][:n_rows].astype(int) if n_rows else np.zeros(0, int)
    n_steps = len(steps.get("bar_spring", ()))
    if n_rows:  # a row's step must be on disk too (a kill between the tables' flushes)
        n_rows = int(np.searchsorted(k, n_steps, side="left"))
        k = k[:n_rows]
    out = {"k": k}
    for name, shape in meta["shapes"].items():
        values = table.get(name, np.zeros((0, int(np.prod(shape)))))
        out[name] = values[:n_rows].reshape(n_rows, *shape)
    xpos = np.full((n_rows, nbody, 3), np.nan)
    xquat = np.full((n_rows, nbody, 4), np.nan)
    have = min(n_rows, len(poses.get("xpos", ())))
    if have:
        xpos[:have] = poses["xpos"][:have].reshape(have, nbody, 3)
        xquat[:have] = poses["xquat"][:have].reshape(have, nbody, 4)
    n_edges = int(sizes["E"])
    edges = steps.get("edges", np.zeros((0, 6 * n_edges))).reshape(-1, 6 * n_edges)
    spring = steps.get("bar_spring", np.zeros(0))
    return StreamedRun(meta=meta, rows=out, xpos=xpos, xquat=xquat, edges=edges, bar_spring=spring)


__all__ = ["FLUSH_STEPS", "STREAM_DIR", "StreamError", "StreamWriter", "StreamedRun", "read_stream", "remove_stream"]
