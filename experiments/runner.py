"""One batch runner for every multi-run command (``coopsim paper``, ``coopsim sweep``), on a ``concurrent.futures``
executor: a local process pool (``--jobs N``), a Dask LocalCluster (``--dask-local``) or an existing Dask cluster
(``--scheduler ADDRESS``, through ``Client(address).get_executor()``).

A run is :func:`execute_run` of one :class:`RunTask`: a pure module-level function of the scenario, its dotted
overrides, the design file, the gain, the initial condition, the seed and the duration. It writes its folder as one
unit — into a temporary sibling ``.<name>.tmp-<id>``, ``manifest.json`` last, then renamed into place — and returns
one small row (``{"name", **summary}``). A folder is *complete* when its manifest says so, its configuration hash
(:meth:`RunTask.config_hash`) matches and every file it lists has the listed size and sha256 checksum; complete
folders are skipped (counted as skipped), anything else (a truncated or bit-flipped ``run.npz``, a missing summary,
another configuration) is redone, and a folder that claims to be complete but is not is named once on the log
("runs/<name>: run.npz does not match its checksum; running it again"). Manifests written before the checksums
(no ``sha256`` table) are still read, and checked by size only, as then. A damaged ``run.npz`` read anyway (such an
old manifest, or damage after the check) raises :class:`DamagedRunFile` naming the file (:func:`read_run_record`),
and its folder is marked incomplete so that the next call runs it again.

A run is a result whether it ended normally or was stopped by a safety check (``"failed": true`` in its summary:
"stopped abnormally", counted apart on the progress line); a run that *failed* could not run (it raised, or its
worker died). A full disk (``ENOSPC``, ``EDQUOT``) while a run writes its folder stops the batch at once
(:class:`BatchDiskFull`): every later run would compute for nothing and then fail the same way.

Ctrl-C (SIGINT) in the parent: queued runs are cancelled, the local workers are stopped (the process pool's are
terminated, a LocalCluster is closed), the temporary folders are removed and :class:`BatchInterrupted` is raised
(the commands exit 130; 143 for a SIGTERM the console command turned into an interrupt); the finished runs stay,
and the next call finishes the rest. A remote cluster's running runs cannot be stopped from here: they finish on
their workers and either land complete or not at all.

Workers: a local pool or LocalCluster gets at most as many workers as there are runs to do and usable cores
(:func:`count_usable_cores`), whatever ``--jobs`` asks (the log says when it capped): the runs are CPU-bound, so
more workers only cost memory (a worker holds ~150–300 MB) and slow each other down. Runs are submitted a window
at a time (:data:`SUBMIT_WINDOW` per worker), so that a plan of 10⁶ runs does not become 10⁶ queued futures. A
local pool's workers end with their parent even when it is killed (SIGKILL): see :func:`end_with_parent`.

The numba kernels (:mod:`sim.impedance.kernels`, ``cache=True``) are loaded once per worker by :func:`warm_worker` (the
process pool's initializer; ``Client.run`` on Dask workers), from the on-disk cache when it is there.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import functools
import hashlib
import itertools
import json
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Executor, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from coopsim.atomic import TMP_MARK as ATOMIC_TMP_MARK
from coopsim.atomic import atomic_directory, write_json_atomic
from coopsim.errors import ConfigError, CoopsimError
from coopsim.scenario import Scenario

MANIFEST = "manifest.json"
TMP_MARK = ATOMIC_TMP_MARK
"""Temporary run folders are ``.<name>.tmp-<id>`` beside the run's folder."""
SUBMIT_WINDOW = 4
"""Runs queued per worker at any time (at least :data:`MIN_QUEUED`): enough that no worker waits for the next."""
MIN_QUEUED = 64
PARENT_POLL = 0.5
"""[s] how often a pool worker without ``PR_SET_PDEATHSIG`` (not Linux) checks that its parent is alive."""


@dataclass(frozen=True)
class RunTask:
    """One run: ``scenario`` with ``overrides`` (dotted paths, :func:`coopsim.scenario.apply_overrides`) applied, run
    by the controller ``gain`` (a design gain, a built-in controller or ``file.py:Class``: the summary's
    ``controller``; the field keeps its name, which configuration hashes and manifests hold) with the design
    ``design_path`` (whose configuration hash is ``design_hash``), initial condition ``ic``, seed ``seed``, at most
    ``duration`` [s]; written to ``folder``. ``rrd_path``: where the rerun recording goes
    (None: no recording — sweeps' default); it may lie outside the folder (``coopsim paper`` keeps its recordings
    beside its summary)."""

    name: str
    folder: str
    scenario: Scenario
    design_path: str
    design_hash: str
    gain: str
    ic: int
    seed: int
    duration: float
    overrides: tuple[tuple[str, Any], ...] = ()
    rrd_path: str | None = None

    def __post_init__(self) -> None:
        # absolute paths: a worker of a cluster started elsewhere (dask worker in another folder) finds the files
        for name in ("folder", "design_path", "rrd_path"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, os.path.abspath(value))

    def config_hash(self) -> str:
        """sha256 of everything the run's result depends on (not where it is written)."""
        content = {"scenario": repr(self.scenario), "overrides": [[k, repr(v)] for k, v in self.overrides],
                   "design_hash": self.design_hash, "gain": self.gain, "ic": int(self.ic), "seed": int(self.seed),
                   "duration": float(self.duration), "rrd": self.rrd_path is not None}
        return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()


@dataclass(frozen=True)
class ExecutorChoice:
    """Where runs go: ``jobs`` local processes, a Dask LocalCluster of ``jobs`` workers (``dask_local``), or the Dask
    scheduler at ``scheduler``."""

    jobs: int = 1
    dask_local: bool = False
    scheduler: str | None = None

    def __post_init__(self) -> None:
        if isinstance(self.jobs, bool) or not isinstance(self.jobs, int) or self.jobs < 1:
            raise ConfigError(f"--jobs must be an integer >= 1; received {self.jobs!r}")
        if self.dask_local and self.scheduler:
            raise ConfigError("--dask-local and --scheduler exclude each other; received both")

    def describe(self) -> str:
        if self.scheduler:
            return f"the Dask cluster at {self.scheduler}"
        return f"a Dask LocalCluster of {self.jobs} workers" if self.dask_local else f"{self.jobs} processes"


@dataclass
class BatchResult:
    """``rows``: run name → its row (``{"name", **summary}``, or ``{"name", "error"}`` for a run that raised);
    ``skipped``: the runs found complete; ``failed``: the runs that raised; ``wall_time`` [s]."""

    rows: dict[str, dict]
    skipped: list[str]
    failed: list[str]
    wall_time: float


class BatchInterrupted(CoopsimError):
    """Ctrl-C (or SIGTERM, where the command turned it into :class:`coopsim.errors.Terminated`) stopped a batch;
    ``result`` holds what finished, ``exit_status`` is the command's: 130 for Ctrl-C, 143 for SIGTERM."""

    def __init__(self, result: BatchResult, cause: BaseException | None = None) -> None:
        from coopsim.errors import describe_interrupt, interrupt_exit_status

        cause = cause if cause is not None else KeyboardInterrupt()
        super().__init__(f"{describe_interrupt(cause)}: {len(result.rows)} runs finished and kept")
        self.result = result
        self.exit_status = interrupt_exit_status(cause)
        self.what = describe_interrupt(cause)


DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT})
"""The errors of a full disk or an exhausted quota: a batch stops at the first (:class:`BatchDiskFull`)."""


def find_disk_full(exc: BaseException | None) -> OSError | None:
    """The OSError of a full disk (:data:`DISK_FULL_ERRNOS`) that ``exc`` is or was caused by, else None."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        if isinstance(exc, OSError) and exc.errno in DISK_FULL_ERRNOS:
            return exc
        exc = exc.__cause__ or exc.__context__
    return None


def count_kept_runs(rows: dict[str, dict]) -> int:
    """The runs of ``rows`` whose folders are complete (every row but those of runs that raised)."""
    return sum("error" not in row for row in rows.values())


def describe_disk_full(path, kept: int, total: int, cause: OSError | None = None) -> str:
    """The one message of a batch command stopped by a full disk while writing ``path``."""
    why = f" ({cause.strerror or cause})" if cause is not None else ""
    return (f"disk full while writing {path}{why}: stopped after {kept} of {total} runs; the {kept} runs kept are "
            "complete; free some space and run the same command again to finish the rest")


def describe_interrupted_batch(exc: BatchInterrupted, total: int, runs_dir: Path) -> str:
    """The log line of a stopped batch: how many runs are complete and kept, and how many stopped mid-way keep
    their rows so far in ``runs/<name>/run.partial/`` (readable with :func:`sim.record.files.load_run_folder`; the next
    call runs them again)."""
    from sim.record.stream import STREAM_DIR

    partial = sum(1 for d in runs_dir.glob(f"*/{STREAM_DIR}") if not (d.parent / MANIFEST).exists()) \
        if runs_dir.is_dir() else 0
    verb = "keeps its rows" if partial == 1 else "keep their rows"
    kept = f"; {partial} stopped mid-way {verb} so far in runs/<name>/{STREAM_DIR}/" if partial else ""
    return (f"{exc.what}: {len(exc.result.rows)} of {total} runs complete and kept in {runs_dir}{kept}; run the same "
            "command again to finish the rest")


class BatchDiskFull(CoopsimError):
    """A run could not write its folder: the disk (or the quota) is full. ``result`` holds the runs kept (complete),
    ``path`` the folder that could not be written, ``total`` the runs of the batch."""

    def __init__(self, result: BatchResult, path: str, total: int, cause: OSError) -> None:
        super().__init__(describe_disk_full(path, count_kept_runs(result.rows), total, cause))
        self.result, self.path, self.total, self.cause = result, path, total, cause


class DamagedRunFile(CoopsimError):
    """A finished run's file cannot be read back (damaged on disk); the message names it."""


def count_usable_cores() -> int:
    """The cores this process may run on (its CPU affinity where the OS tells it, else ``os.cpu_count()``)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def cap_workers(choice: ExecutorChoice, runs: int, log: Callable[[str], None]) -> ExecutorChoice:
    """``choice`` with a local pool's or LocalCluster's ``jobs`` at most ``runs`` and the usable cores (a remote
    scheduler's workers are its own); says so in ``log`` when it capped."""
    if choice.scheduler:
        return choice
    cores = count_usable_cores()
    workers = max(1, min(choice.jobs, runs, cores))
    if workers < choice.jobs:
        limits = [f"{n} {what}" for n, what in ((runs, "run(s) to do"), (cores, "usable core(s)")) if n == workers]
        log(f"--jobs {choice.jobs}: capped at {workers} worker(s), the number of {' and of '.join(limits)} "
            "(the runs are CPU-bound: more workers only cost memory)")
    return dataclasses.replace(choice, jobs=workers)


def add_executor_arguments(parser) -> None:
    """``--jobs N | --dask-local | --scheduler ADDRESS`` on an argparse parser."""
    group = parser.add_argument_group("where the runs go")
    group.add_argument("--jobs", type=int, default=count_usable_cores(),
                       help="local processes, or LocalCluster workers with --dask-local (default: the usable "
                            "cores; never more than the runs to do and the cores)")
    group.add_argument("--dask-local", action="store_true", help="run on a Dask LocalCluster of --jobs workers")
    group.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on an existing Dask cluster, e.g. tcp://127.0.0.1:8786")


def executor_choice_from_args(args) -> ExecutorChoice:
    return ExecutorChoice(jobs=args.jobs, dask_local=args.dask_local, scheduler=args.scheduler)


# --- the worker side ---------------------------------------------------------------------------------------------
def end_with_parent(parent_pid: int) -> str:
    """Make this process end when ``parent_pid`` (its parent) dies, however it dies; return the mechanism used.

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)``, so that the kernel kills this worker the moment its parent is gone
    — even a parent killed by SIGKILL, which runs no clean-up, and whatever the worker is doing (a run inside
    MuJoCo's C code, or blocked on the call queue, whose pipe every sibling holds open so it never reads EOF). It
    is tied to the thread that forked the worker: the process pool forks all its workers (start method ``fork``)
    from the thread that submits first, which is the one that waits in :func:`run_batch` until the pool is closed.
    A parent that died before the call is caught by comparing ``os.getppid()`` afterwards. Elsewhere (no prctl), a
    daemon thread polls ``os.getppid()`` every :data:`PARENT_POLL` s and ends the process when it changes.
    A worker killed so leaves at most its run's temporary folder, which the next call removes."""
    if sys.platform.startswith("linux"):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        pr_set_pdeathsig = 1  # <linux/prctl.h>
        if libc.prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0) == 0:
            if os.getppid() != parent_pid:  # the parent died before the death signal was armed
                os._exit(1)
            return "PR_SET_PDEATHSIG"

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_POLL)
        os._exit(1)

    if os.getppid() != parent_pid:
        os._exit(1)
    threading.Thread(target=watch, name="coopsim-parent-watch", daemon=True).start()
    return "watchdog"


def _init_pool_worker(parent_pid: int) -> None:
    """The local pool's initializer: end with the parent, leave Ctrl-C to it, load the kernels. SIGTERM gets its
    default action back (the parent's command may have made it an interrupt, which a forked worker inherits): a run
    interrupted inside a worker would otherwise end as ``interrupted`` and be written as a complete folder; the
    parent, which stops the batch, keeps what finished."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    end_with_parent(parent_pid)
    warm_worker(ignore_sigint=True)


def warm_worker(ignore_sigint: bool = False) -> float:
    """Load the numba kernels once in this worker (from numba's on-disk cache when present) and limit BLAS to one
    thread; return the seconds it took. ``ignore_sigint``: a local pool's workers leave Ctrl-C to the parent, which
    stops them (a terminal sends SIGINT to the whole process group)."""
    if ignore_sigint:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    t0 = time.perf_counter()
    from experiments.threads import limit_blas_threads
    from sim import platform
    from sim.impedance import kernels
    from sim.record import buffers as recorder

    limit_blas_threads(1)
    kernels.warm_up()  # one signature for every team size
    platform.warm_up()  # the compiled platform law and row gather, so that a worker's first run compiles nothing
    recorder.warm_up()
    return time.perf_counter() - t0


@functools.lru_cache(maxsize=4)
def _load_design(path: str, digest: str):
    from controller.io import load_design

    design = load_design(path)
    if design.config_hash and design.config_hash != digest:  # "": a design file from before hashes were stored
        raise ConfigError(f"{path}: the design's configuration hash {design.config_hash[:12]} is not the one the "
                          f"run was planned with ({digest[:12]}); the design changed under the batch")
    return design


def execute_run(task: RunTask) -> dict:
    """Worker: one run of ``task``, written as one unit into ``task.folder``; returns ``{"name", **summary}``."""
    from coopsim.scenario import apply_overrides
    from experiments.threads import limit_blas_threads
    from sim.loop import run_simulation
    from sim.record.files import write_run_files
    from sim.record.stream import STREAM_DIR

    limit_blas_threads(1)
    scenario = apply_overrides(task.scenario, dict(task.overrides)) if task.overrides else task.scenario
    folder = Path(task.folder)
    # the record streams into the run's folder as it goes (bounded memory; a stopped or killed run keeps its rows in
    # run.partial/); an earlier, incomplete or damaged run there first loses its manifest, so that the folder never
    # looks complete while it holds the new run's stream. The finished folder replaces it whole (stream included).
    (folder / MANIFEST).unlink(missing_ok=True)
    partial = folder / STREAM_DIR  # the folder is the runner's own: whatever stands at the stream's name goes
    if partial.is_symlink() or partial.is_file():
        partial.unlink()
    elif partial.is_dir():
        shutil.rmtree(partial)
    # the task's gain names a design gain or any controller (a built-in's name, file.py:Class): the runner runs both
    result = run_simulation(_load_design(task.design_path, task.design_hash), scenario, controller=task.gain,
                            ic=int(task.ic), duration=float(task.duration), seed=int(task.seed),
                            stream=folder / STREAM_DIR)
    if result.stop_reason == "interrupted":  # a worker ignores Ctrl-C: this came from the controller's own code
        raise CoopsimError(f"{task.name}: the run was interrupted inside its worker ({result.stop_message}, raised by "
                           "the controller); not kept as a result, so the next call runs it again")
    with atomic_directory(folder) as tmp:  # the folder appears whole, manifest included, or not at all
        write_run_files(tmp, result, rrd=task.rrd_path is not None, design_hash=task.design_hash)
        files = {p.name: p.stat().st_size for p in tmp.iterdir() if p.is_file()}
        digests = {name: compute_file_digest(tmp / name) for name in files}
        external, external_digests = {}, {}
        if task.rrd_path is not None and Path(task.rrd_path) != folder / "run.rrd":
            # the recording lives outside the folder: move it first; until the folder is in place, the run is
            # not complete and the next call redoes it (overwriting the recording)
            rrd = Path(task.rrd_path)
            rrd.parent.mkdir(parents=True, exist_ok=True)
            external[str(rrd)] = files.pop("run.rrd")
            external_digests[str(rrd)] = digests.pop("run.rrd")
            os.replace(tmp / "run.rrd", rrd)
        # "files" keeps its form (name -> size) so that older readers still read it; the checksums sit beside it
        manifest = {"complete": True, "name": task.name, "config_hash": task.config_hash(),
                    "design_hash": task.design_hash, "files": files, "sha256": digests,
                    "external_files": external, "external_sha256": external_digests,
                    "overrides": {k: v for k, v in task.overrides}, "gain": task.gain, "ic": int(task.ic),
                    "seed": int(task.seed), "duration": float(task.duration)}
        write_json_atomic(tmp / MANIFEST, _jsonable(manifest))
        written = json.loads((tmp / "summary.json").read_text())  # the row is what the folder says
    return {"name": task.name, **written}


def _jsonable(value):
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return value.item()
    return value


def compute_file_digest(path: Path) -> str:
    """The sha256 of the file at ``path`` (hex), read in blocks of 1 MiB."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _describe_folder(folder: Path) -> str:
    """``runs/<name>``: a run folder as the log names it (its parent's name and its own)."""
    return f"{folder.parent.name}/{folder.name}"


def check_run_folder(task: RunTask) -> tuple[dict | None, str | None]:
    """``(row, None)`` if ``task``'s folder is complete for this task (manifest, hash, every file with its size and
    checksum), else ``(None, problem)``: ``problem`` says what is wrong with a folder that claims to be complete
    ("run.npz does not match its checksum"), or is None when there is nothing to say (no folder yet, not finished,
    another configuration). A manifest without checksums (written before them) is checked by size only. The row's
    summary has today's keys (:func:`sim.summary.read_summary`: a folder written before 2026-12-24 names the
    controller and scenario ``gain`` and ``scene``)."""
    from sim.summary import read_summary

    folder = Path(task.folder)
    try:
        text = (folder / MANIFEST).read_text()
    except OSError:
        return None, None
    try:
        manifest = json.loads(text)
        if manifest.get("complete") is not True or manifest.get("config_hash") != task.config_hash():
            return None, None
        listed = {folder / name: size for name, size in manifest["files"].items()}
        listed.update({Path(p): size for p, size in manifest.get("external_files", {}).items()})
        digests = {folder / name: d for name, d in manifest.get("sha256", {}).items()}
        digests.update({Path(p): d for p, d in manifest.get("external_sha256", {}).items()})
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        return None, f"{MANIFEST} cannot be read ({type(exc).__name__}: {exc})"

    def name(p: Path) -> str:
        return p.name if p.parent == folder else str(p)

    checking = folder
    try:
        for checking, size in listed.items():  # the cheap checks first, then the checksums
            if not checking.is_file():
                return None, f"{name(checking)} is missing"
            if checking.stat().st_size != size:
                return None, f"{name(checking)} has {checking.stat().st_size} bytes, its manifest says {size}"
        for checking, digest in digests.items():
            if compute_file_digest(checking) != digest:
                return None, f"{name(checking)} does not match its checksum"
        checking = folder / "summary.json"
        summary = read_summary(checking)
    except (OSError, ValueError) as exc:
        return None, f"{name(checking)} cannot be read ({type(exc).__name__}: {exc})"
    return {"name": task.name, **summary}, None


def read_complete_run(task: RunTask) -> dict | None:
    """The row of ``task``'s folder if it is complete for this task (:func:`check_run_folder`), else None."""
    return check_run_folder(task)[0]


def read_run_record(folder: str | Path):
    """The :class:`sim.record.RunRecord` of the run folder ``folder`` (its ``run.npz``). A file that cannot be read
    (a damaged zip, e.g. "Bad CRC-32", a truncated array, missing fields) raises :class:`DamagedRunFile` naming it,
    after removing the folder's manifest: the folder is then not complete, and the next call runs it again."""
    import zipfile
    import zlib

    from sim.record.npz import load_run_npz

    path = Path(folder) / "run.npz"
    try:
        return load_run_npz(path)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, KeyError) as exc:
        with contextlib.suppress(OSError):
            (Path(folder) / MANIFEST).unlink(missing_ok=True)
        raise DamagedRunFile(f"{path} cannot be read ({type(exc).__name__}: {exc}): the file is damaged; its run "
                             "is marked incomplete, so the next call runs it again") from exc


def remove_temporary_folders(tasks: Sequence[RunTask]) -> int:
    """Remove every ``.<name>.tmp-*`` folder beside the tasks' folders, and every temporary file an atomic write left
    inside a run's stream (``run.partial/.<file>.*.tmp*``: a worker stopped mid-write), left by a killed call; return
    how many. A stream's whole files stay (a stopped run's rows)."""
    from sim.record.stream import STREAM_DIR

    removed = 0
    for parent in {Path(t.folder).parent for t in tasks}:
        if parent.is_dir():
            for p in parent.glob(f".*{TMP_MARK}*"):
                shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)
                removed += 1
    for task in tasks:
        for p in (Path(task.folder) / STREAM_DIR).glob(".*.tmp*"):
            p.unlink(missing_ok=True)
            removed += 1
    return removed


# --- the parent side ---------------------------------------------------------------------------------------------
class _LocalPool:
    """A process pool that can be stopped at once (Python 3.11's ProcessPoolExecutor has no terminate)."""

    def __init__(self, jobs: int) -> None:
        self.slots = jobs
        self.executor = ProcessPoolExecutor(max_workers=jobs, initializer=_init_pool_worker,
                                            initargs=(os.getpid(),))

    def abort(self) -> None:
        procs = list((getattr(self.executor, "_processes", None) or {}).values())
        self.executor.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            p.terminate()
        deadline = time.monotonic() + 5.0  # one deadline for all, not 5 s each
        for p in procs:
            p.join(timeout=max(0.0, deadline - time.monotonic()))
        for p in procs:
            if p.is_alive():
                p.kill()
                p.join(timeout=1.0)

    def close(self) -> None:
        self.executor.shutdown(wait=True)


SCHEDULER_TIMEOUT = "10s"
"""How long to try to reach a ``--scheduler`` before giving up."""


def _connect_to_scheduler(address: str):
    """A Dask client of the scheduler at ``address``; ConfigError naming the flag if it cannot be reached."""
    from distributed import Client

    try:
        return Client(address, timeout=SCHEDULER_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ConfigError(f"--scheduler {address}: cannot reach a Dask scheduler there ({type(exc).__name__}: "
                          f"{exc}); expected e.g. tcp://127.0.0.1:8786 of a running `dask scheduler`") from exc


def check_scheduler_reachable(choice: ExecutorChoice) -> None:
    """Connect once to ``choice.scheduler`` (if any) and close: the commands call this before any design, so that
    an unreachable cluster is reported at once (ConfigError naming ``--scheduler``), not after minutes of work."""
    if choice.scheduler:
        client = _connect_to_scheduler(choice.scheduler)
        with contextlib.suppress(Exception):
            client.close(timeout=5)


class _DaskPool:
    """A Dask client (on a LocalCluster it started, or an existing scheduler) and its Executor."""

    def __init__(self, choice: ExecutorChoice, log: Callable[[str], None]) -> None:
        from distributed import Client, LocalCluster

        self.cluster = None
        if choice.scheduler:
            self.client = _connect_to_scheduler(choice.scheduler)
        else:
            self.cluster = LocalCluster(n_workers=choice.jobs, threads_per_worker=1, processes=True,
                                        dashboard_address=None, host="127.0.0.1")
            self.client = Client(self.cluster)
        warm = self.client.run(warm_worker)
        self.slots = max(1, sum(self.client.nthreads().values()))
        log(f"Dask: {len(warm)} workers, numba kernels loaded in "
            f"{', '.join(f'{v:.2f}' for v in warm.values())} s")
        self.executor: Executor = self.client.get_executor(pure=False)

    def abort(self) -> None:
        with contextlib.suppress(Exception):
            self.executor.shutdown(wait=False)
        self.close()

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.client.close(timeout=5)
        if self.cluster is not None:
            with contextlib.suppress(Exception):
                self.cluster.close(timeout=5)


@contextlib.contextmanager
def open_pool(choice: ExecutorChoice, log: Callable[[str], None]) -> Iterator[_LocalPool | _DaskPool]:
    """The executor ``choice`` names, closed (or, on an exception, aborted) on exit."""
    pool = _DaskPool(choice, log) if (choice.dask_local or choice.scheduler) else _LocalPool(choice.jobs)
    try:
        yield pool
    except BaseException:
        pool.abort()
        raise
    pool.close()


class Progress:
    """One line on stderr: done/total, skipped, stopped abnormally (a safety check ended the run: a result), failed
    (the run could not run), elapsed, ETA (rewritten in place on a terminal, one line per finished run otherwise)."""

    def __init__(self, total: int, skipped: int, stream=None, abnormal: int = 0) -> None:
        self.total, self.skipped, self.done, self.failed = total, skipped, skipped, 0
        self.abnormal = abnormal
        self.stream = stream or sys.stderr
        self.t0 = time.perf_counter()
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def update(self, name: str = "", note: str = "") -> None:
        elapsed = time.perf_counter() - self.t0
        new = self.done - self.skipped
        left = self.total - self.done
        eta = f"{elapsed / new * left:.0f} s" if new and left else ("0 s" if not left else "–")
        line = (f"[runs] {self.done}/{self.total} done, {self.skipped} skipped, {self.abnormal} stopped abnormally, "
                f"{self.failed} failed, {elapsed:.0f} s elapsed, ETA {eta}" + (f" — {name}: {note}" if name else ""))
        if self.tty:
            print("\r\033[K" + line, end="" if left else "\n", file=self.stream, flush=True)
        else:
            print(line, file=self.stream, flush=True)


class _StickyInterrupt:
    """Ctrl-C that cannot be lost: while active (main thread only), SIGINT raises KeyboardInterrupt as usual and
    is also remembered, and :meth:`check` raises it again. Python swallows an exception raised inside some
    callbacks — seen: a SIGINT landing in logging's after-fork hook while the pool forked a worker ("Exception
    ignored in: _releaseLock"), after which the sweep ran to its end (CI, 2026-12-17)."""

    def __init__(self) -> None:
        self.caught = False
        self._old = None

    def _handle(self, signum, frame) -> None:
        self.caught = True
        raise KeyboardInterrupt

    def __enter__(self) -> _StickyInterrupt:
        if threading.current_thread() is threading.main_thread() and \
                signal.getsignal(signal.SIGINT) is signal.default_int_handler:
            self._old = signal.signal(signal.SIGINT, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
            self._old = None

    def check(self) -> None:
        """Raise KeyboardInterrupt if a SIGINT came while active (whether or not its first raise got through)."""
        if self.caught:
            raise KeyboardInterrupt


def run_batch(tasks: Sequence[RunTask], choice: ExecutorChoice, log: Callable[[str], None] = lambda _m: None,
              describe: Callable[[dict], str] | None = None,
              function: Callable[[RunTask], dict] = execute_run) -> BatchResult:
    """Run every task not already complete on the executor ``choice`` names; see the module docstring.
    ``function``: what a worker calls with each task (:func:`execute_run`; the benchmark wraps it in a timer)."""
    names = [t.name for t in tasks]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ConfigError(f"two runs of one batch would write the same folder: {dup}")
    t0 = time.perf_counter()
    removed = remove_temporary_folders(tasks)
    if removed:
        log(f"removed {removed} temporary folder(s) left by an interrupted call")
    rows: dict[str, dict] = {}
    skipped = []
    todo = []
    for task in tasks:
        row, problem = check_run_folder(task)
        if row is None:
            if problem is not None:
                log(f"{_describe_folder(Path(task.folder))}: {problem}; running it again")
            todo.append(task)
        else:
            rows[task.name] = row
            skipped.append(task.name)
    failed: list[str] = []
    progress = Progress(len(tasks), len(skipped), abnormal=sum(bool(rows[n].get("failed")) for n in skipped))
    if todo:
        choice = cap_workers(choice, len(todo), log)
    log(f"{len(tasks)} runs: {len(skipped)} already complete (skipped), {len(todo)} to run on {choice.describe()}")
    if not todo:
        progress.update()
        return BatchResult(rows, skipped, failed, time.perf_counter() - t0)
    pending: dict = {}
    sticky = _StickyInterrupt()

    def gather_stopped() -> BatchResult:
        """After a stop (Ctrl-C, a full disk): the queued runs cancelled, no temporary folder left, and the runs
        that landed between the stop and the workers' end counted."""
        for future in pending:
            future.cancel()
        remove_temporary_folders(tasks)
        for task in todo:
            if task.name not in rows and (row := read_complete_run(task)) is not None:
                rows[task.name] = row
        if progress.tty:
            print(file=sys.stderr)
        return BatchResult(rows, skipped, failed, time.perf_counter() - t0)

    try:
        with sticky, open_pool(choice, log) as pool:
            queue = iter(todo)
            window = max(MIN_QUEUED, SUBMIT_WINDOW * pool.slots)

            def top_up() -> None:
                for task in itertools.islice(queue, window - len(pending)):
                    pending[pool.executor.submit(function, task)] = task

            top_up()
            while pending:
                sticky.check()
                done, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
                for future in done:
                    task = pending.pop(future)
                    try:
                        rows[task.name] = future.result()
                        if rows[task.name].get("failed"):
                            progress.abnormal += 1
                        note = describe(rows[task.name]) if describe else rows[task.name].get("stop_reason", "")
                    except Exception as exc:  # noqa: BLE001  a failed run is reported, the others go on
                        rows[task.name] = {"name": task.name, "error": f"{type(exc).__name__}: {exc}"}
                        failed.append(task.name)
                        progress.failed += 1
                        note = f"FAILED — {rows[task.name]['error']}"
                        if (full := find_disk_full(exc)) is not None:
                            progress.done += 1
                            progress.update(task.name, note)
                            raise _DiskFullStop(task, full) from exc  # open_pool aborts the workers
                    progress.done += 1
                    progress.update(task.name, note)
                top_up()
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM as coopsim.errors.Terminated
        raise BatchInterrupted(gather_stopped(), exc) from None
    except _DiskFullStop as stop:
        raise BatchDiskFull(gather_stopped(), stop.task.folder, len(tasks), stop.cause) from stop.cause
    return BatchResult(rows, skipped, failed, time.perf_counter() - t0)


class _DiskFullStop(Exception):
    """Inside :func:`run_batch`: a run met a full disk; ends the pool (its ``with``), then becomes BatchDiskFull."""

    def __init__(self, task: RunTask, cause: OSError) -> None:
        super().__init__(task.name)
        self.task, self.cause = task, cause

