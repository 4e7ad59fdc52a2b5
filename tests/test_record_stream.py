"""The record streamed to disk as a run goes (sim.record.stream): bit-identical to the in-memory record, bounded
memory (chunks dropped once on disk), a torn file read up to its last whole batch, and a run killed by SIGKILL or
stopped by SIGTERM keeping its rows."""

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

import sim.record.buffers
import sim.stages
from controller.config import preset
from controller.io import save_design
from controller.pipeline import run_design
from coopsim.scenario import load_scenario
from sim.loop import run_simulation
from sim.record.buffers import GrowingArray
from sim.record.files import load_run_folder
from sim.record.stream import StreamWriter, read_stream

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def design():
    with threadpool_limits(1, user_api="blas"):
        return run_design(preset("fast")).to_design()


def _same(a, b) -> bool:
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


@pytest.mark.parametrize("name", ["paper_bar", "three_arm_plate"])
def test_a_streamed_record_is_the_in_memory_record_bit_for_bit(design, name, tmp_path, monkeypatch):
    """Small chunks and flushes (rows every 16, history every 64 steps, a flush every 50 steps) so that a 0.6 s run
    crosses every boundary: the record read back from disk, its poses and its summary equal the in-memory run's."""
    scenario = load_scenario(name)
    if name != "paper_bar":
        with threadpool_limits(1, user_api="blas"):
            design = run_design(scenario.design_config("fast")).to_design()
    monkeypatch.setattr(sim.record.buffers, "ROW_CHUNK", 16)
    monkeypatch.setattr(sim.stages, "HISTORY_CHUNK", 64)
    monkeypatch.setattr(sim.stages, "FLUSH_STEPS", 50)
    memory = run_simulation(design, scenario, gain="lqr", ic=1, duration=0.6, record_every=3)
    streamed = run_simulation(design, scenario, gain="lqr", ic=1, duration=0.6, record_every=3,
                              stream=tmp_path / "run.partial")
    assert len(memory.record.t) == 201
    for f in dataclasses.fields(memory.record):
        assert _same(getattr(memory.record, f.name), getattr(streamed.record, f.name)), f.name
    assert _same(memory.poses.xpos, streamed.poses.xpos) and _same(memory.poses.xquat, streamed.poses.xquat)
    drop = ("wall_time", "real_time_factor", "controller_us_per_step")
    assert {k: v for k, v in memory.summary.items() if k not in drop} == \
        {k: v for k, v in streamed.summary.items() if k not in drop}
    back = read_stream(tmp_path / "run.partial")  # what a reader outside the run sees: the same rows
    assert _same(back.rows["xi"], memory.record.xi) and len(back.bar_spring) == 601
    # the stream says what the run is (a killed run's summary), and a stream.json written before 2026-12-24 (its
    # "scene" and "gain") reads the same
    said = load_run_folder(tmp_path).summary
    assert (said["scenario"], said["controller"]) == (name, "lqr") and not {"gain", "scene"} & set(said)
    meta_path = tmp_path / "run.partial" / "stream.json"
    meta = json.loads(meta_path.read_text())
    old = {{"scenario": "scene", "controller": "gain"}.get(k, k): v for k, v in meta.items()}
    meta_path.write_text(json.dumps(old))
    assert load_run_folder(tmp_path).summary == said


def test_peek_and_release_hand_over_rows_and_drop_the_chunks_on_disk():
    a = GrowingArray((2,), chunk=4)
    for i in range(10):
        a.append([i, -i])
    first = a.peek(6)
    assert first[:, 0].tolist() == [0, 1, 2, 3, 4, 5] and len(a._chunks) == 3  # not released: all still held
    a.release(6)
    assert len(a._chunks) == 2  # the chunk of rows 0-3 is on disk: dropped; 4-7 and the current one kept
    assert a.peek(10)[:, 0].tolist() == [6, 7, 8, 9]
    a.release(10)
    assert len(a._chunks) == 1
    with pytest.raises(ValueError, match="beyond the 12 rows held"):
        a.peek(13)
    with pytest.raises(ValueError, match="read the stream"):
        a.view()


def test_a_torn_table_is_read_up_to_its_last_whole_batch(tmp_path):
    writer = StreamWriter(tmp_path / "s", {"sizes": {"N": 1, "E": 1, "Q": 1, "J": 1}, "nbody": 1,
                                           "shapes": {"xi": [1, 3]}})
    for b in range(3):
        k = np.arange(10 * b, 10 * b + 10, dtype=float)
        writer.append("rows", {"k": k, "xi": np.repeat(k[:, None], 3, axis=1)})
    writer.append("steps", {"edges": np.zeros((40, 6)), "bar_spring": np.zeros(40)})
    path = tmp_path / "s" / "rows.arrows"
    size = path.stat().st_size  # no writer.close(): as a killed process leaves it (no end-of-stream marker)
    with open(path, "r+b") as f:
        f.truncate(size - 40)  # the last batch torn
    back = read_stream(tmp_path / "s")
    assert back.rows["k"].tolist() == list(range(20)) and back.rows["xi"].shape == (20, 1, 3)
    assert np.isnan(back.xpos).all()  # no poses on disk: NaN


def _start_simulate(design_path: Path, out: Path) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen([sys.executable, "-m", "experiments.cli", "simulate", "--design", str(design_path),
                             "--duration", "200", "--no-settle-stop", "--quiet", "--out", str(out)],
                            cwd=out.parent, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for_rows(process: subprocess.Popen, folder: Path, rows: int, timeout: float = 120.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        assert process.poll() is None, process.communicate()
        try:
            if len(read_stream(folder).rows["k"]) >= rows:
                return
        except Exception:  # not there yet
            pass
        time.sleep(0.2)
    process.kill()
    raise AssertionError(f"no {rows} rows streamed into {folder} within {timeout} s")


@pytest.fixture(scope="module")
def design_path(design, tmp_path_factory):
    path = tmp_path_factory.mktemp("design") / "design.npz"
    save_design(path, design)
    return path


def test_sigkill_leaves_the_rows_up_to_the_last_flush_readable(design_path, tmp_path):
    """A run killed outright: its folder holds run.partial/ with every row up to the last flush (≤ 1 s of
    simulated time lost), read by the loader (marked partial) and written to an .rrd by the rerun writer."""
    from sim.record.rrd import write_run_rrd

    out = tmp_path / "killed"
    process = _start_simulate(design_path, out)
    _wait_for_rows(process, out / "run.partial", 300)  # 3 s simulated
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    assert process.returncode == -signal.SIGKILL
    time.sleep(0.1)
    kept = load_run_folder(out)
    assert kept.partial and kept.summary["stop_reason"] == "killed"
    t = kept.record.t
    assert t[-1] >= 2.99 and np.allclose(np.diff(t), 0.01)  # every row from the start (row 299 on), 100 Hz
    assert np.isfinite(kept.record.xi).all() and np.isfinite(kept.record.f_axial).all()
    assert np.isfinite(kept.poses.xpos[:-1]).all()  # (the last row's poses may be after the last flush)
    assert not (out / "summary.json").exists()
    write_run_rrd(tmp_path / "killed.rrd", kept.record, shapes=(), poses=kept.poses, recording_id="killed")
    assert (tmp_path / "killed.rrd").stat().st_size > 0


def test_sigterm_stops_the_run_as_ctrl_c_does_and_exits_143(design_path, tmp_path):
    out = tmp_path / "terminated"
    process = _start_simulate(design_path, out)
    _wait_for_rows(process, out / "run.partial", 100)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 143, err
    assert "interrupted (SIGTERM); the files hold what was recorded up to t = " in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_reason"] == "interrupted" and summary["stop_message"] == "interrupted (SIGTERM)"
    assert summary["sim_time"] >= 1.0 and not (out / "run.partial").exists()


def test_a_full_disk_mid_run_stops_it_as_write_error_keeping_what_is_on_disk(design, tmp_path, monkeypatch):
    """The stream's write fails (ENOSPC) after its first second: the run stops as write_error, naming the folder
    and the OS error, and its record is what reached the disk (the first flush's rows)."""
    import errno

    import sim.record.stream as record_stream

    real, calls = record_stream._Table.append, {"n": 0}

    def append(self, columns):
        if self.path.name == "rows.arrows":
            calls["n"] += 1
            if calls["n"] > 1:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self.path))
        return real(self, columns)

    monkeypatch.setattr(record_stream._Table, "append", append)
    result = run_simulation(design, load_scenario("paper_bar"), gain="lqr", duration=5.0,
                            stream=tmp_path / "run.partial")
    assert result.stop_reason == "write_error" and result.failed
    assert "No space left on device" in result.stop_message and str(tmp_path / "run.partial") in result.stop_message
    # flushes at steps 1000 (rows of steps 0-990: written) and 2000 (failed): the first second is on disk
    np.testing.assert_allclose(result.record.t, np.arange(100) * 0.01, rtol=0, atol=1e-12)
    assert result.summary["stop_reason"] == "write_error"


def test_the_stage_by_stage_step_streams_the_same_record(design, tmp_path):
    """fused_step=False keeps its per-step history itself (not the kernel's counter): streamed, the record is the
    in-memory fast path's, bit for bit."""
    scenario = load_scenario("paper_bar")
    memory = run_simulation(design, scenario, gain="lqr", ic=1, duration=0.3)
    streamed = run_simulation(design, scenario, gain="lqr", ic=1, duration=0.3, fused_step=False,
                              stream=tmp_path / "run.partial")
    assert len(streamed.record.t) == 31
    for f in dataclasses.fields(memory.record):
        assert _same(getattr(memory.record, f.name), getattr(streamed.record, f.name)), f.name
