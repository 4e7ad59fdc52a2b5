"""The record of a run: what the loop keeps, how it reaches the disk, and the files it leaves.

- :mod:`sim.record.schema` — the one list of recorded fields (:data:`RECORD_FIELDS`), :class:`RunRecord`, the
  record's sources, what the recording plots, the derivations after the loop;
- :mod:`sim.record.buffers` — the loop's growing buffers (rows every ``record_every`` steps, their body poses);
- :mod:`sim.record.stream` — the record streamed to ``run.partial/`` as the run goes (Arrow IPC streams);
- :mod:`sim.record.npz` — ``run.npz``; :mod:`sim.record.rrd` (with ``rrd_chunks``, ``rrd_blueprint``) — ``run.rrd``;
- :mod:`sim.record.files` — a run's folder as one unit (``summary.json`` last), and reading one back, a killed run's
  stream included.

The names users read records with are here too: ``from sim.record import load_run_npz, load_run_folder``.
"""

from sim.record.files import load_run_folder
from sim.record.npz import load_run_metadata, load_run_npz, save_run_npz
from sim.record.rrd import BodyPoses, read_rrd_scalars, write_run_rrd
from sim.record.schema import RECORD_FIELDS, RunRecord
from sim.record.stream import read_stream

__all__ = ["RECORD_FIELDS", "BodyPoses", "RunRecord", "load_run_folder", "load_run_metadata", "load_run_npz",
           "read_rrd_scalars", "read_stream", "save_run_npz", "write_run_rrd"]
