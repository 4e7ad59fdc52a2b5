"""A run's ``run.npz``: the record's arrays under the names of :data:`sim.record.schema.RECORD_FIELDS` (plus
``edges``, ``rest_length`` and an optional JSON ``metadata`` string), written atomically and read back by name.

Units: SI throughout — time [s], positions [m], velocities [m/s], forces [N], torques [N·m], angles [rad].
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from coopsim.atomic import atomic_path
from coopsim.errors import ConfigError
from sim.record.schema import RECORD_FIELDS, RunRecord


def save_run_npz(path: str | Path, record: RunRecord, metadata: Mapping | None = None) -> None:
    """Write ``record`` to ``path`` (``run.npz``) atomically, one array per field plus ``edges`` and ``rest_length``.

    ``metadata`` (JSON-serialisable: e.g. the design's hash and path, the scenario, the seed, package versions) is
    stored as one JSON string under the key ``metadata``; read it with :func:`load_run_metadata`.
    """
    arrays = {k.name: getattr(record, k.name) for k in dataclasses.fields(record)}
    if metadata is not None:
        arrays[METADATA_KEY] = np.array(json.dumps(dict(metadata), sort_keys=True))
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez(f, **arrays)


#: the key of the JSON metadata string in ``run.npz`` (absent in files written without metadata)
METADATA_KEY = "metadata"


def load_run_npz(path: str | Path) -> RunRecord:
    """Read a ``run.npz`` written by :func:`save_run_npz`; missing fields are named in the error. Extra keys (the
    metadata string) are ignored."""
    with np.load(path) as data:
        names = [k.name for k in dataclasses.fields(RunRecord)]
        optional = {f.name for f in RECORD_FIELDS if f.optional}
        missing = [n for n in names if n not in data.files and n not in optional]
        if missing:
            raise ConfigError(f"{path} is not a coopsim run file: missing {missing}; it has {sorted(data.files)}")
        return RunRecord(**{n: data[n] for n in names if n in data.files})


def load_run_metadata(path: str | Path) -> dict | None:
    """The metadata dict stored by :func:`save_run_npz`, or None for a file written without it."""
    with np.load(path) as data:
        if METADATA_KEY not in data.files:
            return None
        return json.loads(str(data[METADATA_KEY][()]))
