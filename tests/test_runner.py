"""The batch runner: a run's folder is one unit (complete only with its manifest, hash, file sizes and checksums),
broken, bit-flipped or foreign folders are redone (and a damaged file read anyway is named), temporary folders are cleaned, the executor choice is checked, and the numba kernels'
warm-up compiles exactly what a run uses (so a worker compiles once, not per run)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from controller.config import preset
from coopsim.errors import ConfigError, CoopsimError
from coopsim.scenario import load_scenario
from experiments import runner
from experiments.design import obtain_design


@pytest.fixture(scope="module")
def design(tmp_path_factory):
    directory = tmp_path_factory.mktemp("design")
    d, meta = obtain_design(preset("fast"), directory)
    return directory / "design.npz", meta["config_hash"]


def _task(folder: Path, design, **kw) -> runner.RunTask:
    path, digest = design
    values = {"name": folder.name, "folder": str(folder), "scenario": load_scenario("paper_free"),
              "design_path": str(path), "design_hash": digest, "gain": "lqr", "ic": 0, "seed": 0, "duration": 0.5}
    return runner.RunTask(**{**values, **kw})


def test_a_run_writes_one_complete_folder_and_is_recognised(tmp_path, design):
    task = _task(tmp_path / "runs" / "a", design)
    assert runner.read_complete_run(task) is None
    row = runner.execute_run(task)
    assert row["name"] == "a" and row["stop_reason"] == "duration"
    assert row["controller"] == "lqr" and row["scenario"] == "paper_free" and not {"gain", "scene"} & set(row)
    folder = Path(task.folder)
    assert sorted(p.name for p in folder.iterdir()) == ["manifest.json", "run.npz", "summary.json"]
    manifest = json.loads((folder / "manifest.json").read_text())
    assert manifest["complete"] and manifest["config_hash"] == task.config_hash()
    assert runner.read_complete_run(task) == row
    assert not [p for p in folder.parent.iterdir() if p.name.startswith(".")], "a temporary folder was left"
    # another seed, gain or overrides is another configuration: the folder is not reused
    other = _task(folder, design, overrides=(("run.platform_gain", 6.0),))
    assert other.config_hash() != task.config_hash() and runner.read_complete_run(other) is None
    # redoing a run swaps the new folder in whole
    runner.execute_run(other)
    assert runner.read_complete_run(other) is not None and runner.read_complete_run(task) is None


def test_a_complete_folder_written_before_the_rename_is_reused_with_todays_keys(tmp_path, design):
    """A folder whose summary.json names the controller ``gain`` and the scenario ``scene`` (before 2026-12-24) is
    still complete, and its row reads with ``controller`` and ``scenario``, the same values."""
    task = _task(tmp_path / "runs" / "old", design)
    row = runner.execute_run(task)
    folder = Path(task.folder)
    summary = json.loads((folder / "summary.json").read_text())
    old = {{"scenario": "scene", "controller": "gain"}.get(k, k): v for k, v in summary.items()}
    (folder / "summary.json").write_text(json.dumps(old))
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["files"]["summary.json"] = (folder / "summary.json").stat().st_size
    manifest["sha256"]["summary.json"] = runner.compute_file_digest(folder / "summary.json")
    (folder / "manifest.json").write_text(json.dumps(manifest))
    assert runner.read_complete_run(task) == row


def test_broken_folders_are_not_complete(tmp_path, design):
    task = _task(tmp_path / "b", design)
    runner.execute_run(task)
    npz = Path(task.folder) / "run.npz"
    data = npz.read_bytes()
    npz.write_bytes(data[:-10])
    assert runner.read_complete_run(task) is None
    npz.write_bytes(data)
    assert runner.read_complete_run(task) is not None
    (Path(task.folder) / "manifest.json").write_text("{not json")
    assert runner.read_complete_run(task) is None


def _flip_a_bit(path: Path) -> None:
    """One bit flipped in the middle of ``path``: the same size, another content (a bad disk, a bad copy)."""
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x04
    path.write_bytes(bytes(data))


def test_a_bit_flipped_file_is_not_complete_and_its_run_is_redone_saying_so(tmp_path, design):
    """Issue 26: before, the manifest checked sizes only, so a same-size damaged run.npz counted as complete."""
    task = _task(tmp_path / "runs" / "g", design)
    runner.execute_run(task)
    folder = Path(task.folder)
    manifest = json.loads((folder / "manifest.json").read_text())
    assert set(manifest["sha256"]) == set(manifest["files"]) == {"run.npz", "summary.json"}
    npz = folder / "run.npz"
    size = npz.stat().st_size
    _flip_a_bit(npz)
    assert npz.stat().st_size == size and runner.read_complete_run(task) is None
    said: list[str] = []
    result = runner.run_batch([task], runner.ExecutorChoice(jobs=1), said.append)
    assert result.skipped == [] and not result.failed
    assert said.count("runs/g: run.npz does not match its checksum; running it again") == 1, said
    assert runner.read_run_record(folder).t.size > 0  # the run was written again, whole
    assert runner.run_batch([task], runner.ExecutorChoice(jobs=1)).skipped == ["g"]


def test_a_manifest_without_checksums_is_checked_by_size_and_a_damaged_file_read_anyway_is_named(tmp_path, design):
    """A manifest written before the checksums is read as then (sizes only); a damaged run.npz it lets through is
    named when read (before: ``zipfile.BadZipFile: Bad CRC-32`` naming no file, on every call), and its folder is
    marked incomplete so that the next batch redoes it."""
    task = _task(tmp_path / "runs" / "h", design)
    row = runner.execute_run(task)
    folder = Path(task.folder)
    manifest = json.loads((folder / "manifest.json").read_text())
    old = {k: v for k, v in manifest.items() if k not in ("sha256", "external_sha256")}
    (folder / "manifest.json").write_text(json.dumps(old))
    assert runner.read_complete_run(task) == row  # an old folder stays complete
    npz = folder / "run.npz"
    _flip_a_bit(npz)
    assert runner.read_complete_run(task) == row  # sizes only: the damage is not seen here ...
    with pytest.raises(runner.DamagedRunFile, match=rf"{re.escape(str(npz))} cannot be read \(BadZipFile: "):
        runner.read_run_record(folder)  # ... but it is named when the file is read
    assert runner.read_complete_run(task) is None  # and the folder is no longer complete
    result = runner.run_batch([task], runner.ExecutorChoice(jobs=1))
    assert result.skipped == [] and runner.read_run_record(folder).t.size > 0


def test_an_external_recording_is_part_of_the_run(tmp_path, design):
    task = _task(tmp_path / "runs" / "c", design, rrd_path=str(tmp_path / "c.rrd"))
    runner.execute_run(task)
    assert (tmp_path / "c.rrd").stat().st_size > 1000 and not (tmp_path / "runs" / "c" / "run.rrd").exists()
    assert runner.read_complete_run(task) is not None
    _flip_a_bit(tmp_path / "c.rrd")
    assert runner.check_run_folder(task) == (None, f"{tmp_path / 'c.rrd'} does not match its checksum")
    (tmp_path / "c.rrd").unlink()
    assert runner.read_complete_run(task) is None


def test_temporary_folders_of_a_killed_call_are_removed(tmp_path, design):
    task = _task(tmp_path / "runs" / "d", design)
    stale = tmp_path / "runs" / f".d{runner.TMP_MARK}dead"
    stale.mkdir(parents=True)
    (stale / "run.npz").write_bytes(b"partial")
    result = runner.run_batch([task], runner.ExecutorChoice(jobs=1))
    assert not stale.exists() and result.rows["d"]["stop_reason"] == "duration" and not result.failed
    again = runner.run_batch([task], runner.ExecutorChoice(jobs=1))
    assert again.skipped == ["d"] and again.rows["d"] == result.rows["d"]


def test_a_failing_run_is_reported_and_writes_nothing(tmp_path, design):
    bad = _task(tmp_path / "e", design, gain="nope")
    result = runner.run_batch([bad], runner.ExecutorChoice(jobs=1))
    assert result.failed == ["e"] and "nope" in result.rows["e"]["error"]
    assert not (tmp_path / "e").exists()


def test_executor_choice_and_duplicate_names_are_checked(tmp_path, design):
    with pytest.raises(ConfigError, match="--jobs must be an integer >= 1; received 0"):
        runner.ExecutorChoice(jobs=0)
    with pytest.raises(ConfigError, match="exclude each other"):
        runner.ExecutorChoice(dask_local=True, scheduler="tcp://127.0.0.1:8786")
    task = _task(tmp_path / "f", design)
    with pytest.raises(ConfigError, match="write the same folder"):
        runner.run_batch([task, task], runner.ExecutorChoice(jobs=1))


def test_the_warm_up_compiles_what_a_run_uses(tmp_path, design):
    """In a fresh process with an empty numba cache, warm_worker compiles both kernels once; a run afterwards adds
    no signature (so nothing is compiled per run)."""
    path, _ = design
    code = textwrap.dedent(f"""
        from experiments.runner import warm_worker
        warm_worker()
        from sim.impedance import kernels
        from controller.io import load_design
        from sim.loop import run_simulation
        from coopsim.scenario import load_scenario
        run_simulation(load_design({str(path)!r}), load_scenario("paper_bar"), gain="lqr", duration=0.05)
        print(len(kernels.linear_middle.signatures), len(kernels.torque_tail.signatures))
    """)
    env = {**__import__("os").environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["1", "1"]


def test_a_run_the_controller_interrupts_is_not_kept_and_junk_at_the_stream_is_replaced(tmp_path, design):
    """A worker ignores Ctrl-C, so a KeyboardInterrupt inside a run is the controller's own: the run is not written
    as a complete result (the next call runs it again). Whatever stands at the run folder's run.partial (a file
    here) is the runner's to replace."""
    ctl = tmp_path / "ctl.py"
    ctl.write_text("import numpy as np\nclass Stop:\n    def __init__(self, params=None):\n"
                   "        self.name, self.rate_hz = 'stop', None\n    def reset(self, team):\n        pass\n"
                   "    def compute_input(self, obs):\n        raise KeyboardInterrupt\n")
    folder = tmp_path / "runs" / "k"
    folder.mkdir(parents=True)
    (folder / "run.partial").write_text("junk")
    task = _task(folder, design, gain=f"{ctl}:Stop")
    with pytest.raises(CoopsimError, match="interrupted inside its worker"):
        runner.execute_run(task)
    assert runner.read_complete_run(task) is None and (folder / "run.partial").is_dir()
