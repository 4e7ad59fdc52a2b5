"""A run's folder: ``run.npz``, the rerun recording and ``summary.json`` — and, while the run goes (or after it was
killed), its streamed record ``run.partial/`` (:mod:`sim.record.stream`).

Two ways to write it: :func:`write_run` replaces a folder that is the run's own (a sweep's ``runs/<name>/``) whole;
:func:`write_run_in_place` writes into a folder that may hold other files (``coopsim simulate --out DIR``): only the
run's own files (:data:`RUN_FILES`) are replaced, each atomically, ``summary.json`` last (it marks the run complete),
then the stream is removed. :func:`clear_run_files` removes a previous run's own files before a new run streams into
the folder, so the folder never mixes two runs. :func:`load_run_folder` reads either a complete folder or the stream
of a run that never finished (a kill), marked partial.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coopsim.atomic import atomic_directory, write_json_atomic
from coopsim.errors import ConfigError
from sim.record.npz import load_run_npz, save_run_npz
from sim.record.rrd import BodyPoses, write_run_rrd
from sim.record.schema import RunRecord, assemble_record
from sim.record.stream import STREAM_DIR, read_stream, remove_stream
from sim.summary import normalise_summary, read_summary

RUN_FILES = ("summary.json", "run.npz", "run.rrd", "provenance.json")
"""A run folder's own files (``summary.json`` first: removed first, written last; ``provenance.json``: an earlier
version's, removed with the rest)."""


def write_run(out_dir: str | Path, result, *, rrd_name: str = "run.rrd", pose_stride: int = 4,
              design_hash: str | None = None, scene_file: str | Path | None = None,
              metadata: dict | None = None, spawn: bool = False, rrd: bool = True) -> None:
    """Write ``run.npz``, ``rrd_name`` and ``summary.json`` into ``out_dir`` as one unit: into a temporary folder
    that then replaces ``out_dir`` whole (:func:`coopsim.atomic.atomic_directory`), so that a folder never mixes the
    files of two runs, and an interrupted write leaves the earlier folder as it was. See :func:`write_run_files`
    for what goes in; ``rrd=False`` leaves the recording out (sweeps)."""
    with atomic_directory(out_dir) as out:
        write_run_files(out, result, rrd_name=rrd_name, pose_stride=pose_stride, design_hash=design_hash,
                        scene_file=scene_file, metadata=metadata, spawn=spawn, rrd=rrd)


def write_run_files(out: Path, result, *, rrd_name: str = "run.rrd", pose_stride: int = 4,
                    design_hash: str | None = None, scene_file: str | Path | None = None,
                    metadata: dict | None = None, spawn: bool = False, rrd: bool = True) -> None:
    """Write a run's files into the existing folder ``out`` (each file atomically; :func:`write_run` makes the
    folder one unit): ``run.npz`` (with ``metadata``, e.g. provenance, as JSON), the rerun recording (bodies and
    plots; force arrows, desired positions, goal, formation edges coloured by their force, settings and events as
    text, a blueprint; ``spawn``: also streamed to a live viewer) and ``summary.json`` (with ``scene_file`` and the
    ``recording_id``, unique per run: scenario, controller, IC, the design's hash and a digest of the run's settings
    and commands). The .rrd's time series have every recorded row; its 3-D view every ``pose_stride``-th (25 Hz by
    default: the bodies' transforms are most of a recording's size, ~6 MB per simulated minute at 100 Hz)."""
    import hashlib

    out = Path(out)
    run, s = result.settings, result.summary
    name, controller, ic = result.scenario.name, result.controller, result.ic
    save_run_npz(out / "run.npz", result.record, metadata=metadata)
    scene_file = scene_file if scene_file is not None else result.scene_file
    # the digest's input keeps its first key names ("scene", "gain"): a run keeps the recording id it always had
    what = {"scene": name, "gain": controller, "ic": ic, "settings": dataclasses.asdict(run),
            "impedance": dataclasses.asdict(result.scenario.impedance),
            "imperfections": repr(result.scenario.imperfections)}
    digest = hashlib.sha256(json.dumps(what, sort_keys=True, default=str).encode())
    digest.update(np.ascontiguousarray(result.record.u).tobytes())
    recording_id = f"coopsim-{name}-{controller}-ic{ic}-design-{(design_hash or 'unknown')[:12]}-run-" \
                   f"{digest.hexdigest()[:12]}"
    if rrd:
        settings = {"scenario": name, "scene file": scene_file, "controller": controller, "initial condition": ic,
                    "design hash": design_hash, "seed": run.seed, "duration bound [s]": run.duration,
                    "record every [steps]": run.record_every, "ramp [s]": run.ramp_time, "contacts": run.contacts,
                    "imperfections": ", ".join(s.get("imperfections") or []) or "none",
                    "stop": f"{result.stop_reason} at t = {s['sim_time']:.2f} s",
                    "peak / RMS force along the edges (sensors) [N]":
                        f"{s['peak_axial_force']:.3g} / {s['rms_axial_force']:.3g}"
                        if s["has_object"] and s["peak_axial_force"] is not None else
                        "no object" if not s["has_object"] else "no step taken",
                    "time to within 1 cm of the goal [s]": s.get("time_to_goal")}
        t0 = float(result.record.t[0]) if result.record.t.size else 0.0
        events = [(t0, "INFO", f"start: controller {controller} from initial condition {ic}")]
        if s.get("time_to_goal") is not None:
            events.append((float(s["time_to_goal"]), "INFO", "every robot within 1 cm of its goal from here on"))
        if s.get("clip_count"):
            events.append((s["sim_time"], "WARN", f"torques clipped {s['clip_count']} times (joint-steps)"))
        events.append((s["sim_time"], "ERROR" if result.failed else "INFO",
                       f"stop: {result.stop_reason} ({'abnormal' if result.failed else 'normal'})"
                       + (f": {result.stop_message}" if result.failed and result.stop_message else "")))
        p = result.poses
        poses = BodyPoses(t=p.t[::pose_stride], names=p.names, xpos=p.xpos[::pose_stride],
                          xquat=p.xquat[::pose_stride])
        write_run_rrd(out / rrd_name, result.record, shapes=result.shapes, poses=poses, recording_id=recording_id,
                      goal=result.goal, settings=settings, events=sorted(events, key=lambda e: e[0]), spawn=spawn,
                      overlay_stride=pose_stride)
    write_json_atomic(out / "summary.json", {**s, "scene_file": None if scene_file is None else str(scene_file),
                                             "recording_id": recording_id})


def clear_run_files(out: str | Path) -> None:
    """Remove a previous run's own files from ``out`` (:data:`RUN_FILES` and a stream ``run.partial/``), nothing
    else; ``summary.json`` first, so that an interrupted clear never leaves a folder that looks complete."""
    out = Path(out)
    for name in RUN_FILES:
        (out / name).unlink(missing_ok=True)
    remove_stream(out / STREAM_DIR)


def write_run_in_place(out_dir: str | Path, result, **options) -> None:
    """Write a run's files (:func:`write_run_files`, the same ``options``) into ``out_dir`` — made if missing — next
    to whatever else it holds: each of the run's files replaced atomically, ``summary.json`` last, then the streamed
    record ``run.partial/`` removed (the run is complete on disk). Files the run does not write are never touched."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_run_files(out, result, **options)
    remove_stream(out / STREAM_DIR)


@dataclass(frozen=True)
class LoadedRun:
    """A run folder read back: its ``record`` and body ``poses``; ``summary`` (``summary.json``; for a partial run
    what the stream says of it); ``partial``: True when the run never finished writing its files (killed: the rows
    up to its last flush, read from ``run.partial/``)."""

    record: RunRecord
    poses: BodyPoses | None
    summary: dict
    partial: bool


def load_run_folder(run_dir: str | Path) -> LoadedRun:
    """Read a run folder: ``run.npz`` and ``summary.json`` when the run completed; else its streamed record
    ``run.partial/`` (a run killed before its files were written: SIGKILL, an OOM kill, a second Ctrl-C), marked
    ``partial`` with ``summary["stop_reason"] == "killed"``. :class:`ConfigError` when the folder holds neither.
    The summary has today's keys whatever wrote it (:func:`sim.summary.read_summary`: an older run's ``scene`` and
    ``gain`` read as ``scenario`` and ``controller``)."""
    run_dir = Path(run_dir)
    summary_path, npz = run_dir / "summary.json", run_dir / "run.npz"
    if summary_path.is_file() and npz.is_file():
        summary = read_summary(summary_path)
        return LoadedRun(record=load_run_npz(npz), poses=None, summary=summary, partial=False)
    if not (run_dir / STREAM_DIR).is_dir():
        raise ConfigError(f"{run_dir} holds no run: neither run.npz with summary.json (a finished run) nor "
                          f"{STREAM_DIR}/ (a run that was stopped before its files were written)")
    return load_streamed_run(run_dir / STREAM_DIR)


def load_streamed_run(folder: str | Path) -> LoadedRun:
    """The record of a streamed run (``run.partial/``, :mod:`sim.record.stream`) with its poses, marked partial:
    every row whose step is on disk (a killed run loses at most the last :data:`~sim.record.stream.FLUSH_STEPS`
    steps). A stream written before 2026-12-24 names the scenario and controller ``scene`` and ``gain`` in its
    ``stream.json``: read the same."""
    back = read_stream(folder)
    meta = normalise_summary(back.meta)
    hist, spring = back.history()
    record, *_ = assemble_record(back.rows, hist, spring, dt=float(meta["dt"]),
                                 edges=np.asarray(meta["edges"], int).reshape(-1, 2), bar=bool(meta["bar"]),
                                 platform_qpos=np.asarray(meta["platform_qpos"], int),
                                 carried_mass=np.asarray(meta["carried_mass"], float),
                                 gravity=np.asarray(meta["gravity"], float),
                                 arm_base=None if meta.get("arm_base") is None else np.asarray(meta["arm_base"], int))
    ids = np.asarray(meta["body_ids"], int)
    poses = BodyPoses(t=record.t.copy(), names=tuple(meta["drawn_bodies"]), xpos=back.xpos[:, ids],
                      xquat=back.xquat[:, ids])
    sim_time = float(record.t[-1]) if record.t.size else 0.0
    summary = {"scenario": meta["scenario"], "controller": meta["controller"], "ic": meta["ic"],
               "seed": meta["seed"], "stop_reason": "killed", "failed": True, "partial": True, "sim_time": sim_time,
               "stop_message": f"the run stopped before its files were written; its rows up to t = {sim_time:.3f} s "
                               f"were read from {folder}", "scene_file": meta.get("scene_file"),
               "has_object": meta.get("has_object"), "goal": meta.get("goal")}
    return LoadedRun(record=record, poses=poses, summary=summary, partial=True)
