"""``coopsim render``: a recorded run as an MP4 video, with the internal force drawn in.

    coopsim render RUN_DIR [--out FILE.mp4] [--fps 30] [--size 640x480] [--speed X] [--scene NAME|FILE.xml]

Replays ``RUN_DIR/run.npz`` (its MuJoCo qpos rows put into the scene's MjData, ``mj_kinematics``, no physics) — or,
for a run killed before its files were written, its streamed record ``RUN_DIR/run.partial/`` — through
MuJoCo's offscreen renderer and writes the MP4 with the ffmpeg that ``imageio-ffmpeg`` ships. Each frame holds the
3-D view (a camera following the team; the internal forces f_int,i as arrows at the grip points: red from the wrist
sensors, magenta the simulator's truth, at the scale written in the frame, drawn 8 and 16 cm above the grips, the
bodies half transparent so that they do not hide the arrows) above a strip plot of the internal force
along each formation edge over the whole run, with a cursor at the frame's time. Video time runs ``--speed`` times
faster than simulated time (default: 1×, or faster so that the video lasts at most 30 s).

The scene comes from ``--scene``, else from the run's ``summary.json``: its ``scene_file`` (the MJCF path
``sim.record.files.write_run`` stores), else its ``scenario`` (a built-in scenario's name; ``scene`` in a summary
written before 2026-12-24, read by :func:`sim.summary.read_summary`). Without a display the renderer needs
an offscreen OpenGL backend: ``MUJOCO_GL=egl`` (the default chosen here when ``MUJOCO_GL`` is unset and there is no
``DISPLAY``) or ``osmesa``; when none works the command says what to install and exits with status 4. A ``--size``
whose offscreen buffer (the width × the 3-D view's height) is beyond what the OpenGL backend can allocate
(``GL_MAX_RENDERBUFFER_SIZE`` and ``GL_MAX_VIEWPORT_DIMS``, read from a small context first: 16384 on Mesa's
llvmpipe) is bad input, as is an ``--out`` (or ``RUN_DIR``, the default's folder) that cannot be written: status 2,
before anything is rendered. 1: the video could not be written once rendering had started.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
import zipfile
import zlib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coopsim.atomic import atomic_path
from coopsim.errors import ConfigError
from experiments.arguments import check_output_file, describe, describe_os_error

#: the longest video the default speed makes [s]
MAX_DEFAULT_SECONDS = 30.0
#: arrows start this far above the grip points [m]: f_int lies along the bar and would be hidden inside it
ARROW_LIFT = 0.08
STRIP_FRACTION = 0.25  # of the frame height: the force plot under the 3-D view
GL_HELP = ("no OpenGL backend for MuJoCo's offscreen renderer (MUJOCO_GL={gl}): {error}. Headless, use EGL: "
           "`MUJOCO_GL=egl coopsim render ...` with Debian's libegl1 libegl-mesa0 libgl1-mesa-dri (apt-get install "
           "libegl1 libegl-mesa0 libgl1-mesa-dri), or OSMesa: MUJOCO_GL=osmesa with libosmesa6; with a display, "
           "MUJOCO_GL=glfw")


class RenderError(ConfigError):
    """The run folder, its scene or the options cannot be rendered (bad input)."""


class NoGLError(RuntimeError):
    """No OpenGL backend: the message names what to install."""


@dataclass(frozen=True)
class RenderStats:
    """What :func:`render_run` wrote: frames, their rate [1/s], the speed-up, wall time [s] and the file size [B]."""

    path: Path
    frames: int
    fps: float
    speed: float
    wall_time: float
    size_bytes: int


def import_mujoco_for_rendering():
    """``mujoco``, with an offscreen backend chosen when none is: EGL if ``MUJOCO_GL`` is unset and there is no
    display. Raises :class:`NoGLError` (naming what to install) if MuJoCo refuses the backend."""
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY") and "mujoco" not in sys.modules:
        os.environ["MUJOCO_GL"] = "egl"
    try:
        import mujoco
    except (RuntimeError, ImportError, OSError) as exc:
        raise NoGLError(GL_HELP.format(gl=os.environ.get("MUJOCO_GL"), error=exc)) from exc
    return mujoco


def frame_times(t: np.ndarray, fps: float, speed: float) -> np.ndarray:
    """The simulated times [s] of the frames: from the first to the last row, ``speed / fps`` apart."""
    return t[0] + np.arange(0.0, float(t[-1] - t[0]) + 1e-9, speed / fps)


def default_speed(duration: float) -> float:
    """1×, or the smallest 1-2-5 step faster so that the video lasts at most :data:`MAX_DEFAULT_SECONDS`."""
    raw = duration / MAX_DEFAULT_SECONDS
    if raw <= 1.0:
        return 1.0
    decade = 10.0 ** np.floor(np.log10(raw))
    return float(next(m * decade for m in (1.0, 2.0, 5.0, 10.0) if m * decade >= raw * (1 - 1e-12)))


def read_gl_buffer_limit(mujoco) -> tuple[int | None, str]:
    """The largest offscreen buffer side [pixels] the OpenGL backend allows (the least of
    ``GL_MAX_RENDERBUFFER_SIZE`` and ``GL_MAX_VIEWPORT_DIMS``) and the renderer's name, read from a small context
    made for it; (None, reason) when the backend makes no context (``MUJOCO_GL=disable``) or PyOpenGL cannot read
    them. :class:`NoGLError` when the backend fails to make even that small context: then no size works."""
    from mujoco import gl_context

    if getattr(gl_context, "GLContext", None) is None:
        return None, "no GL context class"
    try:
        context = gl_context.GLContext(64, 64)
        context.make_current()
    except Exception as exc:  # noqa: BLE001  EGL/OSMesa/GLFW each raise their own errors
        raise NoGLError(GL_HELP.format(gl=os.environ.get("MUJOCO_GL"), error=exc)) from exc
    try:
        from OpenGL import GL

        renderbuffer = int(GL.glGetIntegerv(GL.GL_MAX_RENDERBUFFER_SIZE))
        viewport = [int(v) for v in np.ravel(GL.glGetIntegerv(GL.GL_MAX_VIEWPORT_DIMS))]
        name = GL.glGetString(GL.GL_RENDERER)
        name = name.decode(errors="replace") if isinstance(name, bytes) else str(name)
        return min([renderbuffer, *viewport]), name
    except Exception as exc:  # noqa: BLE001  PyOpenGL missing or unable to query this backend
        return None, f"the GL limits could not be read ({type(exc).__name__}: {exc})"
    finally:
        context.free()


def check_buffer_size(size: tuple[int, int], buffer: tuple[int, int], limit: int | None, renderer: str) -> None:
    """RenderError when the offscreen ``buffer`` (width, height) [pixels] that ``--size`` needs is beyond the GL
    ``limit`` (None: not known, nothing checked)."""
    if limit is None or max(buffer) <= limit:
        return
    width, height = size
    raise RenderError(f"--size {width}x{height}: size beyond the GL limit ({limit}): the 3-D view needs an offscreen "
                      f"buffer of {buffer[0]}x{buffer[1]} pixels and this OpenGL ({renderer}, "
                      f"MUJOCO_GL={os.environ.get('MUJOCO_GL')}) allows at most {limit} per side; expected a width "
                      f"and a 3-D view height ({1 - STRIP_FRACTION:g} of the height) of at most {limit}, such as "
                      "1920x1080")


def _load_model(mujoco, run_dir: Path, scene: str | None):
    from sim.summary import read_summary

    summary_path = run_dir / "summary.json"
    summary = read_summary(summary_path) if summary_path.is_file() else {}
    choice = scene or summary.get("scene_file") or summary.get("scenario")
    if choice is None:
        raise RenderError(f"{run_dir}: no summary.json naming the scene; give --scene NAME|FILE.xml")
    if str(choice).endswith(".xml"):
        if not Path(choice).is_file():
            raise RenderError(f"scene file {choice} does not exist (give --scene NAME|FILE.xml)")
        return mujoco.MjModel.from_xml_path(str(choice))
    from sim.scene import load_scene

    try:
        return load_scene(str(choice)).model
    except ConfigError as exc:
        raise RenderError(f"{run_dir}: cannot load the scene {choice!r} ({exc}); give --scene NAME|FILE.xml") from exc


def _read_record(load_run_npz, path: Path):
    """The run's record; RenderError if ``path`` is not a readable run.npz (truncated, damaged, not a zip)."""
    try:
        return load_run_npz(path)
    except ConfigError:  # a readable archive that lacks fields: its own message names them
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, KeyError) as exc:
        raise RenderError(f"{path} is not a readable run.npz (a NumPy .npz archive written by `coopsim simulate` "
                          f"or a batch run): {type(exc).__name__}: {exc}; run it again") from exc


def _draw_force_strip(record, width: int, height: int):
    """The force plot under the 3-D view as an RGB array, and the map time [s] → pixel column, pixel rows of the
    axes (top, bottom)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dpi = 100
    fig, ax = plt.subplots(figsize=(width / dpi, height / dpi), dpi=dpi)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (i, j) in enumerate(record.edges):
        c = colors[k % len(colors)]
        ax.plot(record.t, record.f_axial[:, k], color=c, lw=1.0, label=f"{i + 1}–{j + 1} sensors")
        if np.isfinite(record.f_axial_true[:, k]).any():
            ax.plot(record.t, record.f_axial_true[:, k], color=c, lw=0.8, ls="--",
                    label="truth" if k == 0 else None)
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlim(record.t[0], record.t[-1])
    ax.tick_params(labelsize=7, pad=1)
    ax.set_ylabel("N", fontsize=7, labelpad=1)
    ax.set_title("internal force along the edges (+ stretch, − squeeze); dashed: simulator's truth", fontsize=7,
                 pad=2)
    if len(record.edges) <= 3:
        ax.legend(fontsize=6, loc="upper right", ncol=4, frameon=False)
    fig.subplots_adjust(left=0.07, right=0.99, bottom=0.2, top=0.83)
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()
    x0, y0 = ax.transData.transform((record.t[0], 0.0))
    x1, _ = ax.transData.transform((record.t[-1], 0.0))
    bbox = ax.get_window_extent()
    plt.close(fig)
    rows = (int(height - bbox.y1), int(height - bbox.y0))

    def column(t: float) -> int:
        return int(round(x0 + (t - record.t[0]) / max(record.t[-1] - record.t[0], 1e-9) * (x1 - x0)))

    return image, column, rows


def _add_arrow(mujoco, scene, start: np.ndarray, vector: np.ndarray, rgba: np.ndarray, width: float) -> None:
    """An arrow geom from ``start`` along ``vector`` [m] in the renderer's scene (nothing if the scene is full)."""
    if scene.ngeom >= scene.maxgeom or float(np.linalg.norm(vector)) < 1e-4:
        return
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.zeros(9), rgba)
    # MuJoCo 4.0.1 draws an arrow geom half as long as its size[2] (measured: a 0.5 m connector arrow covers the
    # pixels of 0.23 m beside a 0.5 m connector capsule), so the connector is given twice the vector
    mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, width, start, start + 2.0 * vector)
    scene.ngeom += 1


def _make_bodies_translucent(mujoco, scene, alpha: float = 0.45) -> None:
    """Every geom of the scene but the floor half transparent, so that the force arrows show through the arms."""
    plane = int(mujoco.mjtGeom.mjGEOM_PLANE)
    for k in range(scene.ngeom):
        geom = scene.geoms[k]
        if geom.type != plane:
            geom.rgba[3] = min(geom.rgba[3], alpha)


def _read_run(run_dir: Path, out: Path, scene: str | None):
    """The run's record (from run.npz, or the streamed record of a run that never finished: replayed as far as it
    got, saying so) and the scene to replay it in (``scene``, else a partial run's own); ``out`` checked writable
    first. RenderError for a folder holding neither, or fewer than two rows."""
    from sim.record.files import load_streamed_run
    from sim.record.npz import load_run_npz
    from sim.record.stream import STREAM_DIR

    partial = not (run_dir / "run.npz").is_file() and (run_dir / STREAM_DIR).is_dir()
    if not (run_dir / "run.npz").is_file() and not partial:
        raise RenderError(f"{run_dir} holds no run.npz (a folder written by `coopsim simulate` or `coopsim paper`) "
                          f"and no {STREAM_DIR}/ (the record of a run that was stopped before its files were written)")
    check_output_file(out, "--out")  # before any rendering: a read-only folder is said now, naming the file
    if partial:
        loaded = load_streamed_run(run_dir / STREAM_DIR)
        record = loaded.record
        scene = scene or loaded.summary.get("scene_file") or loaded.summary.get("scenario")
        print(f"coopsim render: {run_dir} holds the partial record of a run that did not finish "
              f"({record.t.size} rows, up to t = {record.t[-1] if record.t.size else 0.0:.2f} s)", file=sys.stderr)
    else:
        record = _read_record(load_run_npz, run_dir / "run.npz")
    if record.t.size < 2:
        raise RenderError(f"{run_dir}/{STREAM_DIR if partial else 'run.npz'} has {record.t.size} rows; nothing to "
                          "replay")
    return record, scene


def render_run(run_dir: str | Path, out: str | Path | None = None, *, fps: float = 30.0,
               size: tuple[int, int] = (640, 480), speed: float | None = None, scene: str | None = None
               ) -> RenderStats:
    """Render ``run_dir``'s run to ``out`` (default ``run_dir/run.mp4``), atomically; see the module docstring."""
    mujoco = import_mujoco_for_rendering()
    import imageio_ffmpeg
    from PIL import Image, ImageDraw, ImageFont

    from sim.record.rrd import choose_arrow_scale

    run_dir = Path(run_dir)
    width, height = size
    if width % 2 or height % 2 or width < 64 or height < 64:
        raise RenderError(f"--size must be even and at least 64x64 (H.264 with yuv420p); received {width}x{height}")
    if not fps > 0:
        raise RenderError(f"--fps must be > 0; received {fps}")
    out = Path(out) if out is not None else run_dir / "run.mp4"
    record, scene = _read_run(run_dir, out, scene)
    speed = default_speed(float(record.t[-1] - record.t[0])) if speed is None else float(speed)
    model = _load_model(mujoco, run_dir, scene)
    if model.nq != record.q.shape[1]:
        raise RenderError(f"the scene has nq = {model.nq} but the run's qpos rows have {record.q.shape[1]} entries: "
                          "another scene (give --scene NAME|FILE.xml)")
    strip_h = int(round(height * STRIP_FRACTION)) // 2 * 2
    view_h = height - strip_h
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, view_h)
    buffer = (int(model.vis.global_.offwidth), int(model.vis.global_.offheight))
    limit, gl_name = read_gl_buffer_limit(mujoco)  # a failed backend (NoGLError) is told apart from a too-large size
    check_buffer_size(size, buffer, limit, gl_name)
    try:
        renderer = mujoco.Renderer(model, view_h, width)
    except Exception as exc:  # noqa: BLE001  MuJoCo raises its FatalError or a GL library's own error here
        if limit is None:
            raise NoGLError(GL_HELP.format(gl=os.environ.get("MUJOCO_GL"), error=exc)) from exc
        # the backend made a context just now: this buffer, within the GL limit, could not be allocated
        raise RenderError(f"--size {width}x{height}: the OpenGL backend works ({gl_name}) but could not make the "
                          f"{buffer[0]}x{buffer[1]} offscreen buffer ({type(exc).__name__}: {exc}); a smaller "
                          "--size needs less memory") from exc
    t0_wall = time.perf_counter()
    try:
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0  # ~4x faster (measured: 48 against 11 frames/s)
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        data = mujoco.MjData(model)
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        span = float(np.ptp(record.xi[0], axis=0).max())
        camera.distance, camera.elevation = max(1.5, 3.0 * span), -40.0
        peak = max(float(np.nanmax(np.linalg.norm(f, axis=-1))) if np.isfinite(f).any() else 0.0
                   for f in (record.f_int, record.f_int_true))
        scale = choose_arrow_scale(peak, length=0.25)
        strip, column, (top, bottom) = _draw_force_strip(record, width, strip_h)
        font = ImageFont.load_default(size=max(10, height // 36))
        red, magenta = np.array([0.9, 0.1, 0.1, 1.0], np.float32), np.array([0.8, 0.2, 0.8, 1.0], np.float32)
        lift = np.array([0.0, 0.0, ARROW_LIFT])
        times = frame_times(record.t, fps, speed)
        rows = (np.searchsorted(record.t, times + 1e-9, side="right") - 1).clip(0, record.t.size - 1)
        frame = np.empty((height, width, 3), np.uint8)
        with atomic_path(out) as tmp:
            writer = imageio_ffmpeg.write_frames(str(tmp), (width, height), fps=fps, codec="libx264", quality=7,
                                                 macro_block_size=2, output_params=["-f", "mp4", "-preset", "veryfast"])
            writer.send(None)
            for t_frame, r in zip(times, rows, strict=True):
                data.qpos[:] = record.q[r]
                mujoco.mj_kinematics(model, data)
                mujoco.mj_camlight(model, data)
                camera.lookat[:] = centroid = record.xi[r].mean(axis=0)
                # in front of the team: looking from beyond the grips back towards the platform
                away = centroid[:2] - record.platform[r, :2]
                camera.azimuth = float(np.degrees(np.arctan2(-away[1], -away[0])))
                renderer.update_scene(data, camera)
                _make_bodies_translucent(mujoco, renderer.scene)
                for forces, rgba, up in ((record.f_int, red, lift), (record.f_int_true, magenta, 2 * lift)):
                    if np.isfinite(forces[r]).all():
                        for i in range(record.xi.shape[1]):
                            _add_arrow(mujoco, renderer.scene, record.xi[r, i] + up, scale * forces[r, i], rgba, 0.012)
                frame[:view_h] = renderer.render()
                frame[view_h:] = strip
                c = min(max(column(float(record.t[r])), 0), width - 2)
                frame[view_h + top: view_h + bottom, c: c + 2] = (0, 0, 0)
                image = Image.fromarray(frame)
                text = (f"t = {t_frame:6.1f} s  ({speed:g}x)   f along edge 1: {record.f_axial[r, 0]:+.2f} N\n"
                        f"arrows: f_int,i, {100 * scale:g} cm per N, above each grip (red, {100 * ARROW_LIFT:g} cm: "
                        f"sensors; magenta, {200 * ARROW_LIFT:g} cm: truth)")
                draw = ImageDraw.Draw(image)
                draw.rectangle(draw.multiline_textbbox((8, 6), text, font=font), fill=(255, 255, 255))
                draw.multiline_text((8, 6), text, fill=(10, 10, 10), font=font)
                writer.send(np.ascontiguousarray(np.asarray(image)))
            writer.close()
    finally:
        renderer.close()
    path = out
    return RenderStats(path=path, frames=len(times), fps=fps, speed=speed, wall_time=time.perf_counter() - t0_wall,
                       size_bytes=path.stat().st_size)


def render_paper_videos(out: Path, runs, results: dict, ic: int, scenarios: dict, *, jobs: int = 1, log=print) -> int:
    """``coopsim paper --video``: ``out/<scene>_<gain>_ic<ic>.mp4`` for each gain and scene of a finished experiment
    (its runs of initial condition ``ic`` that did not fail); ``scenarios``: scene label → scenario. Returns the
    number of videos that failed."""
    from models.build import find_scene_file

    chosen = [spec for spec in runs if spec.ic == ic and "error" not in results.get(spec.name, {"error": 1})]
    return render_in_subprocesses([out / "runs" / spec.name for spec in chosen],
                                  [out / f"{spec.name}.mp4" for spec in chosen], jobs=jobs, log=log,
                                  scenes=[str(find_scene_file(scenarios[spec.scene].team)) for spec in chosen])


def render_in_subprocesses(run_dirs: list[Path], outs: list[Path], *, jobs: int = 1, log=print,
                           scenes: list[str | None] | None = None) -> int:
    """Render several runs, each by ``coopsim render`` in a fresh process (an offscreen GL backend can only be chosen
    before MuJoCo is imported, and the caller has imported it); returns the number that failed."""
    env = dict(os.environ)
    if "MUJOCO_GL" not in env and not env.get("DISPLAY"):
        env["MUJOCO_GL"] = "egl"

    def one(job: tuple[Path, Path, str | None]) -> int:
        run_dir, out, scene = job
        command = [sys.executable, "-m", "experiments.render", str(run_dir), "--out", str(out)]
        proc = subprocess.run(command + (["--scene", scene] if scene else []), env=env, capture_output=True,
                              text=True)
        log((proc.stdout or proc.stderr).strip().splitlines()[-1] if (proc.stdout or proc.stderr) else
            f"render {run_dir}: exit {proc.returncode}")
        return int(proc.returncode != 0)

    workers = max(1, min(jobs, len(run_dirs), os.cpu_count() or 1))  # each render is a CPU-bound process
    with ThreadPoolExecutor(max_workers=workers) as pool:
        return sum(pool.map(one, zip(run_dirs, outs, scenes or [None] * len(outs), strict=True)))


def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WIDTHxHEIGHT such as 640x480; received {text!r}") from None
    return w, h


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="coopsim render", description=describe(__doc__))
    p.add_argument("run_dir", type=Path, help="a run folder: run.npz and summary.json")
    p.add_argument("--out", type=Path, default=None, help="the MP4 file (default RUN_DIR/run.mp4)")
    p.add_argument("--fps", type=float, default=30.0, help="frames per second of the video (default 30)")
    p.add_argument("--size", type=_parse_size, default=(640, 480), help="WIDTHxHEIGHT (default 640x480)")
    p.add_argument("--speed", type=float, default=None,
                   help=f"simulated seconds per video second (default 1, or more so that the video lasts at most "
                        f"{MAX_DEFAULT_SECONDS:g} s)")
    p.add_argument("--scene", default=None, help="the scene: a built-in scenario's name or an MJCF file (default: "
                                                 "from the run's summary.json)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        stats = render_run(args.run_dir, args.out, fps=args.fps, size=args.size, speed=args.speed, scene=args.scene)
    except NoGLError as exc:
        print(f"coopsim render: {exc}", file=sys.stderr)
        return 4
    except ConfigError as exc:
        print(f"coopsim render: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # after the checks: the disk filled, or the folder changed while rendering
        print(f"coopsim render: cannot write {args.out or args.run_dir / 'run.mp4'}: {describe_os_error(exc)}",
              file=sys.stderr)
        return 1
    print(f"{stats.path}: {stats.frames} frames at {stats.fps:g} fps ({stats.speed:g}x real time), "
          f"{stats.size_bytes / 1e6:.2f} MB, rendered in {stats.wall_time:.1f} s "
          f"({stats.frames / max(stats.wall_time, 1e-9):.0f} frames/s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
