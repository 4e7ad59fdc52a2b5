"""``coopsim render``: a short recorded run becomes an MP4 with the expected frame count that decodes and moves; a
machine without a GL backend gets a message naming what to install; a size beyond the GL limit and an output that
cannot be written are bad input (exit 2)."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from controller.config import preset
from controller.io import save_design
from controller.pipeline import run_design
from experiments import render, simulate


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("render")
    with threadpool_limits(1):  # one BLAS thread: ~10x faster on 2 shared cores than oversubscribed
        save_design(root / "design.npz", run_design(preset("fast")).to_design())
    out = root / "run"
    assert simulate.main(["--design", str(root / "design.npz"), "--gain", "lqr", "--scene", "bar", "--duration",
                          "1.0", "--out", str(out), "--quiet"]) == 0
    return out


def _decode(path):
    import imageio_ffmpeg

    frames = imageio_ffmpeg.read_frames(str(path))
    meta = frames.__next__()
    w, h = meta["size"]
    return meta, [np.frombuffer(f, np.uint8).reshape(h, w, 3) for f in frames]


def test_render_writes_an_mp4_that_decodes_and_moves(run_dir, tmp_path):
    assert json.loads((run_dir / "summary.json").read_text())["scene_file"].endswith("scene_paper_bar.xml")
    out = tmp_path / "clip.mp4"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run([sys.executable, "-m", "experiments.render", str(run_dir), "--out", str(out), "--fps", "20",
                           "--size", "320x240"], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    meta, frames = _decode(out)
    assert meta["size"] == (320, 240)
    assert len(frames) == len(render.frame_times(np.arange(101) * 0.01, 20.0, 1.0)) == 21  # 1 s at 20 fps, both ends
    stack = np.stack(frames).astype(float)
    assert stack.std(axis=0).max() > 20  # not a constant image: the cursor, the clock and the arms move
    assert np.abs(stack[-1] - stack[0]).mean() > 0.5
    assert stack.mean() > 40  # not a black frame


def test_without_a_gl_backend_the_message_names_what_to_install(run_dir, tmp_path):
    env = {**os.environ, "MUJOCO_GL": "no-such-backend"}
    proc = subprocess.run([sys.executable, "-m", "experiments.render", str(run_dir), "--out", str(tmp_path / "x.mp4")],
                          env=env, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 4
    assert "MUJOCO_GL=egl" in proc.stderr and "libegl1" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "x.mp4").exists()


def test_bad_input_is_refused(tmp_path, capsys):
    assert render.main([str(tmp_path)]) == 2
    assert "holds no run.npz" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        render.main([str(tmp_path), "--size", "big"])


@pytest.mark.parametrize("damage", ["truncated", "flipped", "text"])
def test_an_unreadable_run_npz_exits_2_saying_so(run_dir, tmp_path, capsys, damage):
    """Issue 22: a truncated run.npz ended in a zipfile.BadZipFile traceback (exit 1)."""
    data = (run_dir / "run.npz").read_bytes()
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "summary.json").write_bytes((run_dir / "summary.json").read_bytes())
    if damage == "truncated":
        data = data[: len(data) // 3]
    elif damage == "flipped":  # the archive's directory intact, one array's compressed bytes changed
        middle = len(data) // 2
        data = data[:middle] + bytes(b ^ 0xFF for b in data[middle: middle + 64]) + data[middle + 64:]
    else:
        data = b"not an archive\n"
    (broken / "run.npz").write_bytes(data)
    assert render.main([str(broken), "--out", str(tmp_path / "x.mp4")]) == 2
    err = capsys.readouterr().err
    assert "is not a readable run.npz" in err and "Traceback" not in err
    assert not (tmp_path / "x.mp4").exists()


def test_a_read_only_output_exits_2_naming_the_file(run_dir, tmp_path):
    """Issue 26: a read-only --out (or run folder, where the default run.mp4 goes) ended in an OSError traceback from
    atomic_path (exit 1), after the renderer was made."""
    from read_only import run_read_only

    ro = tmp_path / "ro"
    ro.mkdir()
    proc = run_read_only(ro, "experiments.render", [str(run_dir), "--out", str(ro / "clip.mp4")],
                         env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert f"--out {ro / 'clip.mp4'}: cannot write into {ro} (" in proc.stderr and "Traceback" not in proc.stderr
    assert list(ro.iterdir()) == []
    for name in ("run.npz", "summary.json"):  # a read-only run folder: the default output is refused the same way
        (ro / name).write_bytes((run_dir / name).read_bytes())
    proc = run_read_only(ro, "experiments.render", [str(ro)], timeout=120,
                         env={**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")})
    assert proc.returncode == 2 and f"--out {ro / 'run.mp4'}: cannot write into {ro} (" in proc.stderr, proc.stderr
    assert sorted(p.name for p in ro.iterdir()) == ["run.npz", "summary.json"]


def test_a_size_beyond_the_gl_limit_exits_2_and_is_not_called_a_missing_backend(run_dir, tmp_path):
    """Issue 26: --size 100000x100000 exited 4 with "no OpenGL backend ... apt-get install libegl1" on a machine whose
    EGL works. The limit is read from the backend (16384 on Mesa's llvmpipe) before the buffer is made."""
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run([sys.executable, "-m", "experiments.render", str(run_dir), "--out", str(tmp_path / "x.mp4"),
                           "--size", "100000x100000"], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "--size 100000x100000: size beyond the GL limit (" in proc.stderr
    assert "100000x75000" in proc.stderr  # the buffer: the width × the 3-D view's height
    assert "libegl1" not in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "x.mp4").exists()


def test_the_buffer_check_names_the_limit_and_passes_what_fits():
    render.check_buffer_size((640, 480), (640, 360), 16384, "llvmpipe")
    render.check_buffer_size((100000, 100000), (100000, 75000), None, "unknown")  # no limit known: left to GL
    with pytest.raises(render.RenderError, match=r"--size 20000x480: size beyond the GL limit \(16384\)"):
        render.check_buffer_size((20000, 480), (20000, 360), 16384, "llvmpipe")


def test_the_partial_record_of_a_killed_run_is_rendered(run_dir, tmp_path):
    """A folder that holds only run.partial/ (a run killed before its files were written) is replayed from its
    streamed record, the scene taken from the stream's own description, and says it is partial."""
    from controller.io import load_design
    from coopsim.scenario import load_scenario
    from sim.loop import run_simulation

    killed = tmp_path / "killed"
    run_simulation(load_design(run_dir.parent / "design.npz"), load_scenario("paper_bar"), gain="lqr", duration=0.5,
                   stream=killed / "run.partial")  # the stream as a killed run leaves it: no run.npz, no summary
    assert sorted(p.name for p in killed.iterdir()) == ["run.partial"]
    out = tmp_path / "partial.mp4"
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    proc = subprocess.run([sys.executable, "-m", "experiments.render", str(killed), "--out", str(out), "--fps", "20",
                           "--size", "320x240"], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "holds the partial record of a run that did not finish (51 rows, up to t = 0.50 s)" in proc.stderr
    _, frames = _decode(out)
    assert len(frames) == 11 and np.stack(frames).astype(float).std(axis=0).max() > 20


@pytest.mark.parametrize("key", ["scenario", "scene"])
def test_the_scene_comes_from_the_summarys_scenario_in_old_summaries_too(tmp_path, key):
    """Without ``scene_file`` and ``--scene``, the scene is the summary's scenario by name: ``scenario``, or
    ``scene`` in a summary written before 2026-12-24."""
    import mujoco

    from sim.scene import load_scene

    (tmp_path / "summary.json").write_text(json.dumps({key: "paper_free"}))
    model = render._load_model(mujoco, tmp_path, None)
    assert model.nbody == load_scene("paper_free").model.nbody != load_scene("paper_bar").model.nbody
