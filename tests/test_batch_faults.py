"""The batch commands under a hostile user (issue 22): ``--jobs`` far above the runs and cores, a parent killed by
SIGKILL, a 10⁶-run grid, an unreachable ``--scheduler``, two commands on one ``--out``, and the per-edge columns
of ``results.parquet``. Process cases use small numbers: a 2-run plan, 2 workers."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest

from controller.config import hash_config
from coopsim.scenario import apply_overrides, load_scenario
from experiments import paper, runner, sweep
from experiments.sweep_report import collect_rows, write_results_parquet

ROOT = Path(__file__).resolve().parents[1]
TWO_RUNS = ('scenario = "paper_free"\npreset = "fast"\ngains = ["relaxed", "lqr"]\nduration = {duration}\n')
"""Two runs; with 60 s the LQR one lasts the full bound (a few seconds of wall time), the relaxed one settles."""


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    """A design cache holding paper_free's fast design (made by a 2-run sweep of 0.1 s)."""
    base = tmp_path_factory.mktemp("faults")
    (base / "warm.toml").write_text(TWO_RUNS.format(duration=0.1))
    assert sweep.main([str(base / "warm.toml"), "--out", str(base / "warm"), "--design-cache",
                       str(base / "designs"), "--jobs", "1"]) == 0
    return base / "designs"


def _sweep_command(toml: Path, out: Path, cache: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "experiments.cli", "sweep", str(toml), "--out", str(out), "--design-cache",
            str(cache), *extra]


def _kill_all(pids) -> None:
    for pid in pids:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def _forked_workers(pid: int) -> dict[int, str]:
    """The children of ``pid`` that are forked workers (they keep the parent's command line; a short-lived probe
    such as glfw's version check is not one), pid → command."""
    found = {}
    try:
        children = psutil.Process(pid).children()
    except psutil.Error:
        return found
    for child in children:
        try:
            command = child.cmdline()
        except psutil.Error:
            continue
        if "experiments.cli" in command:
            found[child.pid] = " ".join(command[:4])
    return found


def _wait_for_a_finished_run(proc: subprocess.Popen, out: Path, seen: dict[int, str], poll: float) -> None:
    """Until a first run folder under ``out/runs`` is complete (its manifest written), noting every forked worker of
    ``proc`` seen meanwhile in ``seen``; fails if ``proc`` ends or 180 s pass first."""
    deadline = time.monotonic() + 180
    while not list(out.glob("runs/*/manifest.json")):
        assert proc.poll() is None and time.monotonic() < deadline, "no run finished"
        seen.update(_forked_workers(proc.pid))
        time.sleep(poll)


def _lock_held(path: Path) -> bool:
    """Whether some process holds the flock of ``path`` (tried without blocking, and released at once)."""
    import fcntl

    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)  # (closing drops the flock taken here)
    return False


def _holders(path: Path) -> list:
    """(pid, parent, command) of every process with ``path`` open."""
    out = []
    for p in psutil.process_iter(["pid", "ppid", "cmdline"]):
        try:
            if any(f.path == str(path) for f in p.open_files()):
                out.append((p.info["pid"], p.info["ppid"], " ".join(p.info["cmdline"] or [])[:120]))
        except psutil.Error:
            pass
    return out


def _alive(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


# --- --jobs far above the runs and the cores ---------------------------------------------------------------------
def test_cap_workers_says_what_it_capped_at():
    said: list[str] = []
    cores = runner.count_usable_cores()
    capped = runner.cap_workers(runner.ExecutorChoice(jobs=1000), 2, said.append)
    assert capped.jobs == min(2, cores)
    assert len(said) == 1 and said[0].startswith(f"--jobs 1000: capped at {min(2, cores)} worker(s)")
    assert runner.cap_workers(runner.ExecutorChoice(jobs=1), 5, said.append).jobs == 1 and len(said) == 1
    remote = runner.ExecutorChoice(jobs=1000, scheduler="tcp://127.0.0.1:8786")
    assert runner.cap_workers(remote, 2, said.append) == remote  # a cluster's workers are its own


def test_jobs_far_above_the_plan_starts_two_workers_and_ctrl_c_stops_them(tmp_path, cache):
    """Before: ``--jobs 12`` forked 12 workers for 2 runs (``--jobs 1000`` on 2 cores: hundreds, 14 GB, no stop)."""
    toml = tmp_path / "two.toml"
    toml.write_text(TWO_RUNS.format(duration=60.0))
    out = tmp_path / "out"
    proc = subprocess.Popen(_sweep_command(toml, out, cache, "--jobs", "12"), stderr=subprocess.PIPE, text=True,
                            cwd=ROOT)
    seen: dict[int, str] = {}
    try:
        _wait_for_a_finished_run(proc, out, seen, poll=0.05)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        err = proc.communicate(timeout=30)[1]
        elapsed = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
        _kill_all(p for p in seen if _alive(p))
    assert len(seen) <= min(2, len(os.sched_getaffinity(0))), f"{len(seen)} worker processes for 2 runs: {seen}"
    assert "--jobs 12: capped at" in err
    assert proc.returncode == 130 and elapsed < 5.0, (proc.returncode, elapsed, err[-2000:])
    assert not [p for p in seen if _alive(p)], "a worker outlived Ctrl-C"


# --- a parent killed by SIGKILL -------------------------------------------------------------------------------------
def test_pool_workers_end_when_their_parent_is_killed_and_the_next_call_takes_over_the_lock(tmp_path, cache,
                                                                                             capsys):
    """Before: both workers were orphaned, alive 48 s later at ~275 MB each."""
    toml = tmp_path / "two.toml"
    toml.write_text(TWO_RUNS.format(duration=60.0))
    out = tmp_path / "out"
    proc = subprocess.Popen(_sweep_command(toml, out, cache, "--jobs", "2"), stderr=subprocess.DEVNULL, cwd=ROOT)
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 120
        while len(workers) < 2:
            assert proc.poll() is None and time.monotonic() < deadline, "the pool did not start"
            workers = list(_forked_workers(proc.pid))
            time.sleep(0.05)
        time.sleep(1.0)  # the workers are now loading the kernels or running
        locked = (out / ".coopsim.lock").is_file()
        proc.kill()
        proc.wait(timeout=10)
        t0 = time.monotonic()
        while any(_alive(p) for p in workers) and time.monotonic() - t0 < 5.0:
            time.sleep(0.05)
        left = [p for p in workers if _alive(p)]
    finally:
        if proc.poll() is None:
            proc.kill()
        _kill_all(p for p in workers if _alive(p))
    assert not left, f"workers {left} outlived their parent by 5 s"
    assert locked
    # the kernel drops a dead process's flock when its last descriptor closes: wait for that (seen taking longer
    # than the workers' exit under load); name any process that still holds the lock file if it does not come
    lock, t0 = out / ".coopsim.lock", time.monotonic()
    while _lock_held(lock) and time.monotonic() - t0 < 10.0:
        time.sleep(0.1)
    assert not _lock_held(lock), f"the killed call's lock is still held 10 s later, by {_holders(lock)}"
    # the killed call's lock is stale: the next call takes it over and finishes
    assert sweep.main([str(toml), "--out", str(out), "--design-cache", str(cache), "--jobs", "2"]) == 0
    err = capsys.readouterr().err
    assert f"took over the lock left by pid {proc.pid}" in err
    assert not (out / ".coopsim.lock").exists()


# --- a 10^6-run grid ------------------------------------------------------------------------------------------------
def _grid(n_gain: int, n_seed: int) -> str:
    gains = ", ".join(f"{6.0 + 1e-6 * k:.6f}" for k in range(n_gain))
    return (f'scenario = "paper_free"\npreset = "fast"\ngains = ["lqr"]\nduration = 1.0\n'
            f'[[axes]]\npath = "run.platform_gain"\nvalues = [{gains}]\n'
            f'[[axes]]\npath = "run.seed"\nvalues = [{", ".join(str(k) for k in range(n_seed))}]\n')


def test_a_million_run_grid_is_refused_at_once_naming_its_size(tmp_path, cache):
    """Before: one line, then silence; killed after 120 s with nothing written."""
    toml = tmp_path / "million.toml"
    toml.write_text(_grid(1000, 1000))
    t0 = time.monotonic()
    done = subprocess.run(_sweep_command(toml, tmp_path / "out", cache), capture_output=True, text=True, timeout=60,
                          cwd=ROOT)
    assert done.returncode == 2, done.stderr[-2000:]
    assert time.monotonic() - t0 < 30
    assert "1,000,000 runs = 1 scenario(s) × 1,000,000 point(s) × 1 gain(s) × 1 IC(s) × 1 seed(s)" in done.stderr
    assert "more than --max-runs 10,000" in done.stderr and "give --max-runs 1000000" in done.stderr
    assert not (tmp_path / "out").exists()


def test_the_plan_size_comes_first_and_max_runs_raises_the_limit(tmp_path, cache, capsys):
    toml = tmp_path / "six.toml"
    toml.write_text(_grid(3, 2))
    args = [str(toml), "--out", str(tmp_path / "out"), "--design-cache", str(cache), "--jobs", "1"]
    assert sweep.main([*args, "--max-runs", "5"]) == 2
    err = capsys.readouterr().err
    assert "6 runs = 1 scenario(s) × 6 point(s)" in err.splitlines()[0]
    assert "more than --max-runs 5; give --max-runs 6" in err
    spec = sweep.read_sweep(toml)
    assert sweep.count_runs(spec).runs == len(sweep.plan_runs(spec, tmp_path / "plan", cache)) == 6


def test_run_only_fields_leave_the_design_problem_unchanged():
    """The planner builds one design problem per set of design-relevant overrides (``sweep.RUN_ONLY_FIELDS`` are
    left out): each of those fields must leave the design's hash as it is, and a design field must not."""
    base = load_scenario("three_arm_plate")
    digest = hash_config(base.design_config())
    changes = {"run.platform_gain": 5.0, "run.seed": 9, "run.duration": 7.0, "imperfections.sensor.noise_force": 0.4,
               "imperfections.sensor.delay_steps": 2, "impedance.rot_stiffness": 123.0, "object.mass": 7.5,
               "object.radius": 0.03, "description": "another"}
    assert all(k.startswith(sweep.RUN_ONLY_FIELDS) for k in changes)
    for path, value in changes.items():
        assert hash_config(apply_overrides(base, {path: value}).design_config()) == digest, path
    assert hash_config(apply_overrides(base, {"design.q_bar": 10.0}).design_config()) != digest


# --- --scheduler unreachable ----------------------------------------------------------------------------------------
def test_an_unreachable_scheduler_is_found_before_any_design(tmp_path, cache, capsys, monkeypatch):
    """Before: found only after the designs were made."""
    monkeypatch.setattr(runner, "SCHEDULER_TIMEOUT", "2s", raising=False)
    toml = tmp_path / "new_design.toml"
    toml.write_text(TWO_RUNS.format(duration=0.5) + '[overrides]\n"design.q_bar" = 123.0\n')  # not in the cache
    fresh = tmp_path / "designs"
    assert sweep.main([str(toml), "--out", str(tmp_path / "s"), "--design-cache", str(fresh), "--scheduler",
                       "tcp://127.0.0.1:9"]) == 2
    assert "--scheduler tcp://127.0.0.1:9: cannot reach a Dask scheduler there" in capsys.readouterr().err
    assert not fresh.exists() and not (tmp_path / "s").exists()
    out = tmp_path / "p"
    assert paper.main(["--preset", "fast", "--scenes", "free", "--gains", "lqr", "--max-duration", "1", "--out",
                       str(out), "--scheduler", "tcp://127.0.0.1:9"]) == 2
    assert "cannot reach a Dask scheduler" in capsys.readouterr().err
    assert not out.exists(), "paper designed before finding the scheduler unreachable"


# --- two commands on one --out ----------------------------------------------------------------------------------------
def test_a_second_sweep_on_the_same_out_refuses_naming_the_first(tmp_path, cache, capsys):
    """Before: both did all the work, no lock, no warning."""
    toml = tmp_path / "five.toml"  # five LQR runs of 200 s on one process: ~30 s of work, stopped by Ctrl-C
    toml.write_text('scenario = "paper_free"\npreset = "fast"\ngains = ["lqr"]\nics = [0, 1, 2, 3, 4]\n'
                    'duration = 200.0\n')
    out = tmp_path / "out"
    log = tmp_path / "first.log"
    with log.open("w") as stream:
        first = subprocess.Popen(_sweep_command(toml, out, cache, "--jobs", "1"), stderr=stream, cwd=ROOT)
    try:
        deadline = time.monotonic() + 60
        while not (out / ".coopsim.lock").is_file():
            assert first.poll() is None and time.monotonic() < deadline, "the first sweep took no lock"
            time.sleep(0.02)
        assert sweep.main([str(toml), "--out", str(out), "--design-cache", str(cache), "--jobs", "1"]) == 2
        err = capsys.readouterr().err
        assert f"another coopsim command writes into this folder: pid {first.pid} on {socket.gethostname()}" in err
        assert "coopsim sweep" in err and "give another --out" in err
        assert paper.main(["--preset", "fast", "--scenes", "free", "--gains", "lqr", "--max-duration", "1",
                           "--out", str(out), "--jobs", "1"]) == 2
        assert f"pid {first.pid}" in capsys.readouterr().err
    finally:
        first.send_signal(signal.SIGINT)
        try:
            first.wait(timeout=30)
        except subprocess.TimeoutExpired:
            first.kill()
            first.wait()
    # 130, or killed by SIGINT (-2; a shell shows 130 too) when the signal came during an import, inside the
    # builtin exec of a string (seen: dataclasses' generated __init__): CPython 3.11 then re-raises SIGINT at exit
    # although the command caught the KeyboardInterrupt and said "interrupted"
    assert first.returncode in (130, -signal.SIGINT), log.read_text()[-3000:]
    assert "interrupted" in log.read_text()
    assert not (out / ".coopsim.lock").exists(), "the first sweep left its lock behind after Ctrl-C"


def test_ctrl_c_while_the_lock_is_taken_leaves_no_lock_and_is_raised_inside_the_block(tmp_path, monkeypatch):
    """Before: a SIGINT between the lock file's creation and the block (seen in CI under load) left the lock behind,
    and a second command could read the holder before it was written ("pid ?")."""
    from experiments import output_lock

    real_fsync = output_lock.os.fsync
    calls = []

    def fsync_then_ctrl_c(fd):
        real_fsync(fd)
        if not calls:
            calls.append(fd)
            os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C as the holder is being written

    monkeypatch.setattr(output_lock.os, "fsync", fsync_then_ctrl_c)
    out = tmp_path / "out"
    entered = []
    with pytest.raises(KeyboardInterrupt):
        with output_lock.hold_output_lock(out, "test"):
            entered.append(True)
    assert calls and not entered  # the interrupt came during the taking and was raised before the block ran
    assert not out.exists()  # neither the lock file, nor its private twin, nor the folder this call made
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with output_lock.hold_output_lock(out, "again") as path:  # and the folder is free again
        holder = json.loads(path.read_text())
        assert holder["pid"] == os.getpid() and holder["command"] == "again"
        assert [p.name for p in out.iterdir()] == [output_lock.LOCK_NAME]


def test_a_stale_lock_of_a_dead_pid_is_taken_over_with_a_message(tmp_path, cache, capsys):
    from experiments.output_lock import LOCK_NAME, OutputLocked, hold_output_lock

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).write_text(json.dumps({"pid": dead.pid, "host": socket.gethostname(),
                                             "command": "coopsim sweep old.toml", "started": time.time() - 60}))
    said: list[str] = []
    with hold_output_lock(out, "test", said.append) as path:
        assert json.loads(path.read_text())["pid"] == os.getpid()
        with pytest.raises(OutputLocked, match=rf"pid {os.getpid()} on .* \(test, since"):
            with hold_output_lock(out, "again"):
                pass
    assert len(said) == 1 and said[0].startswith(f"--out {out}: took over the lock left by pid {dead.pid} on "
                                                 f"{socket.gethostname()} (coopsim sweep old.toml, since ")
    assert said[0].endswith("which no longer runs")
    assert not (out / LOCK_NAME).exists()


# --- results.parquet ----------------------------------------------------------------------------------------------
def test_per_edge_forces_are_columns_of_results_parquet(tmp_path):
    """Before: the ``*_per_edge`` columns were null in every row (lists were dropped); pandas was not installed."""
    import pandas as pd

    from experiments.runner import RunTask

    scenario = load_scenario("three_arm_plate")
    task = RunTask(name="plate", folder=str(tmp_path / "a"), scenario=scenario, design_path=str(tmp_path / "d.npz"),
                   design_hash="0" * 64, gain="relaxed", ic=0, seed=0, duration=1.0)
    free = dataclasses.replace(task, name="free", folder=str(tmp_path / "b"))
    planned = [sweep.PlannedRun(task, 0, {}, "three_arm_plate", ((0, 1), (0, 2), (1, 2))),
               sweep.PlannedRun(free, 1, {}, "three_arm_plate", ((0, 1), (0, 2), (1, 2)))]
    summary = {"stop_reason": "duration", "failed": False, "peak_axial_force": 2.8, "rms_axial_force": 0.18,
               "peak_axial_force_per_edge": [0.96, 1.67, 2.84], "rms_axial_force_per_edge": [0.17, 0.18, 0.19]}
    none = {**summary, "peak_axial_force_per_edge": None, "rms_axial_force_per_edge": None}
    rows = collect_rows(planned, {"plate": {"name": "plate", **summary}, "free": {"name": "free", **none}})
    write_results_parquet(tmp_path / "results.parquet", rows)
    frame = pd.read_parquet(tmp_path / "results.parquet")
    assert frame.loc[0, "peak_axial_force_edge_1_2"] == 0.96
    assert frame.loc[0, ["peak_axial_force_edge_1_3", "peak_axial_force_edge_2_3"]].tolist() == [1.67, 2.84]
    assert frame.loc[0, "rms_axial_force_edge_2_3"] == 0.19
    assert frame.loc[1, ["peak_axial_force_edge_1_2", "rms_axial_force_edge_2_3"]].isna().all()
    assert not [c for c in frame.columns if c.endswith("_per_edge")]
    with pytest.raises(ValueError, match="has 3 values but the design has 1 rigid edges"):
        collect_rows([sweep.PlannedRun(task, 0, {}, "x", ((0, 1),))], {"plate": {"name": "plate", **summary}})


def test_a_ctrl_c_that_python_swallows_is_raised_again_by_the_batch_loop():
    """Before: a SIGINT landing in a callback whose exceptions Python ignores (logging's after-fork hook while the
    pool forked a worker: "Exception ignored in: _releaseLock") was lost, and the sweep ran to its end (CI)."""
    from experiments.runner import _StickyInterrupt

    with _StickyInterrupt() as sticky:
        sticky.check()  # nothing came: no raise
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.01)
        except KeyboardInterrupt:
            pass  # what the ignored callback does with it
        with pytest.raises(KeyboardInterrupt):
            sticky.check()
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


# --- issue 26: a full disk, abnormal stops ------------------------------------------------------------------------
FOUR_RUNS = ('scenario = "paper_free"\npreset = "fast"\ngains = ["relaxed", "lqr"]\nics = [0, 1]\n'
             'duration = 0.2\n')


def test_a_full_disk_stops_the_sweep_at_the_first_run_it_cannot_write(tmp_path, cache, capsys, monkeypatch):
    """Before: every run was computed, then failed to write, one after the other; a matplotlib warning leaked; the
    message said nothing of the disk."""
    import errno
    import re
    import warnings

    from sim.record import files as run_files

    real = run_files.write_run_files
    calls = tmp_path / "calls"

    def write_or_disk_full(out, result, **kw):  # the disk is full from the 2nd run on (a pool worker forks this)
        with calls.open("a") as f:
            f.write("x")
        if calls.stat().st_size >= 2:
            raise OSError(errno.ENOSPC, "No space left on device", str(Path(out) / "run.npz"))
        real(out, result, **kw)

    monkeypatch.setattr(run_files, "write_run_files", write_or_disk_full)
    toml = tmp_path / "four.toml"
    toml.write_text(FOUR_RUNS)
    out = tmp_path / "out"
    args = [str(toml), "--out", str(out), "--design-cache", str(cache), "--jobs", "1"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert sweep.main(args) == 1
    err = capsys.readouterr().err
    second = sorted(p.task.name for p in sweep.plan_runs(sweep.read_sweep(toml), out, cache))
    second = [n for n in second if "_relaxed_ic1_" in n][0]  # the plan's 2nd run: relaxed, IC 1
    assert re.search(rf"disk full while writing {re.escape(str(out / 'runs' / second))} \(No space left on device\): "
                     r"stopped after 1 of 4 runs; the 1 runs kept are complete", err), err[-3000:]
    assert err.count("FAILED") == 1, "runs went on after the disk was full"
    assert len(list(out.glob("runs/*/manifest.json"))) == 1
    assert not list(out.rglob("*.tmp*")) and not [p for p in (out / "runs").iterdir() if p.name.startswith(".")]
    assert not (out / "results.parquet").exists()
    # matplotlib's warnings name the caller's file (e.g. "No artists with labels found to put in legend")
    leaked = [w for w in caught if "matplotlib" in str(w.filename) or "experiments" in str(w.filename)
              or "legend" in str(w.message)]
    assert not leaked, [str(w.message) for w in leaked]
    # the report, when the disk fills up after the runs: named, the runs kept
    monkeypatch.setattr(run_files, "write_run_files", real)
    from experiments import sweep_report

    def disk_full(path, rows):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(sweep_report, "write_results_parquet", disk_full)
    assert sweep.main(args) == 1
    err = capsys.readouterr().err
    assert "4 runs: 1 already complete (skipped), 3 to run" in err
    assert (f"disk full while writing {out / 'results.parquet'} (No space left on device): stopped after 4 of 4 "
            "runs; the 4 runs kept are complete") in err
    monkeypatch.undo()
    assert sweep.main(args) == 0
    assert "4 runs: 4 already complete (skipped), 0 to run" in capsys.readouterr().err


def test_abnormal_stops_are_results_exit_0_and_are_counted_apart_from_failures(tmp_path, cache, capsys):
    """Before: ``coopsim sweep sweeps/robustness.toml`` exited 1 on its documented outcome (runs stopped by a safety
    check) while its progress said "0 failed" throughout; ``coopsim bench`` exits 0 on the same."""
    toml = tmp_path / "abnormal.toml"
    # a tracking bound of 1 µm stops the run at once (abnormal); 1 m never does
    toml.write_text('scenario = "paper_free"\npreset = "fast"\ngains = ["lqr"]\nduration = 0.3\n'
                    '[[axes]]\npath = "run.max_tracking_error"\nvalues = [1e-6, 1.0]\n')
    out = tmp_path / "out"
    args = [str(toml), "--out", str(out), "--design-cache", str(cache), "--jobs", "1"]
    assert sweep.main(args) == 0
    err = capsys.readouterr().err
    assert "[runs] 2/2 done, 0 skipped, 1 stopped abnormally, 0 failed" in err, err[-2000:]
    assert "1 stopped abnormally, 0 failed;" in err  # the closing line too
    rows = sweep.read_results(out / "results.parquet")
    assert sorted(r["status"] for r in rows) == ["abnormal", "ok"]
    assert sweep.main(args) == 0  # resumed: the abnormal run is a complete result, skipped and counted
    assert "[runs] 2/2 done, 2 skipped, 1 stopped abnormally, 0 failed" in capsys.readouterr().err


def test_the_progress_line_counts_abnormal_stops_apart_from_failures():
    import io

    stream = io.StringIO()
    progress = runner.Progress(5, 1, stream=stream, abnormal=1)
    progress.done, progress.abnormal, progress.failed = 4, 3, 0
    progress.update("r", "joint_limit")
    assert stream.getvalue().startswith("[runs] 4/5 done, 1 skipped, 3 stopped abnormally, 0 failed, ")


def test_sigterm_to_the_whole_process_group_stops_a_sweep_as_ctrl_c_does_with_exit_143(tmp_path, cache):
    """``kill -TERM -<pgid>`` (SLURM's scancel, a supervisor): before, the sweep exited 130 as if Ctrl-C, and a pool
    worker, which inherits the command's SIGTERM-as-interrupt, could end its run as ``interrupted`` and write it as
    a complete folder that the next call would skip."""
    toml = tmp_path / "five.toml"
    toml.write_text('scenario = "paper_free"\npreset = "fast"\ngains = ["lqr"]\nics = [0, 1, 2, 3, 4]\n'
                    'duration = 30.0\n')
    out = tmp_path / "out"
    command = _sweep_command(toml, out, cache, "--jobs", "1")
    proc = subprocess.Popen(command, stderr=subprocess.PIPE, text=True, cwd=ROOT, start_new_session=True)
    seen: dict[int, str] = {}
    try:
        _wait_for_a_finished_run(proc, out, seen, poll=0.02)
        os.killpg(proc.pid, signal.SIGTERM)
        err = proc.communicate(timeout=30)[1]
    finally:
        if proc.poll() is None:
            proc.kill()
        _kill_all(p for p in seen if _alive(p))
    assert proc.returncode == 143, err[-3000:]
    assert "interrupted (SIGTERM)" in err
    assert not list(out.rglob("*.tmp*")) and not [p for p in (out / "runs").iterdir() if p.name.startswith(".")]
    finished = [p.parent for p in out.glob("runs/*/manifest.json")]
    assert 1 <= len(finished) < 5
    stops = [json.loads((p / "summary.json").read_text())["stop_reason"] for p in finished]
    assert "interrupted" not in stops, stops
    done = subprocess.run(command, stderr=subprocess.PIPE, text=True, timeout=300, cwd=ROOT)
    assert done.returncode == 0, done.stderr[-3000:]
    assert f"5 runs: {len(finished)} already complete (skipped), {5 - len(finished)} to run" in done.stderr
