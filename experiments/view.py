"""``coopsim view``: one gain of a scenario run live at real time in MuJoCo's passive viewer, the internal force drawn in.

    coopsim view --scenario NAME|FILE.toml --gain G [--ic 0] [--duration S] [--design FILE.npz] [--speed 1] [--replay]

The run is the 1 kHz loop of :func:`sim.loop.run_simulation` (the same code as ``coopsim simulate``), shown as it
runs: :class:`LiveView` is a step hook of the loop that opens ``mujoco.viewer.launch_passive`` on the run's own
model and data, slows the loop (~25x faster than real time) to ``--speed`` × real time, and at 60 frames/s draws the
internal forces f_int,i as red arrows at the grip points (lifted above them so that the object does not hide them)
and the time and the force along each rigid edge in the viewer's text overlay. Closing the window ends the run as
``interrupted``. ``--replay`` computes the run first and then plays its recorded rows (100 Hz), with the simulator's
truth too (magenta).

MuJoCo's viewer is a GLFW window: it needs a display (a desktop, or ``xvfb-run -a coopsim view ...`` with Debian's
``xvfb``). Without one the command says so and exits with status 4; ``coopsim render`` makes a video headless.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

from coopsim.errors import ConfigError
from experiments.arguments import describe

NO_DISPLAY = ("no display for MuJoCo's viewer (a GLFW window; DISPLAY is unset). Run it on a desktop, or under a "
              "virtual X server: `xvfb-run -a coopsim view ...` (Debian: apt-get install xvfb); headless, "
              "`coopsim render RUN_DIR` writes a video instead")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="coopsim view", description=describe(__doc__))
    p.add_argument("--scenario", default="paper_bar", help="a built-in scenario or a scenario .toml (default paper_bar)")
    p.add_argument("--gain", default="relaxed", help="a gain of the design by name (default relaxed)")
    p.add_argument("--ic", type=int, default=0, help="row of the design's x0 (default 0)")
    p.add_argument("--duration", type=float, default=None, help="maximum simulated time [s] (default: the scenario's)")
    p.add_argument("--design", type=Path, default=None, help="design.npz (default: the scenario's cached design)")
    p.add_argument("--speed", type=float, default=1.0, help="playback speed, × real time (default 1)")
    p.add_argument("--replay", action="store_true", help="compute the run first, then play its recorded rows")
    return p


def _run(args, hooks: tuple = ()):
    """The run (the real loop, with ``hooks``) and the MuJoCo model to show it in."""
    from controller.io import load_design
    from coopsim.scenario import load_scenario
    from experiments.design import check_design_matches, find_cached_design_dir, obtain_design
    from sim.loop import load_plant, run_simulation

    scenario = load_scenario(args.scenario)
    plant = load_plant(scenario)
    if args.design is not None:
        design = load_design(args.design)
        check_design_matches(design, scenario, args.design, scenario_arg=args.scenario)
    else:
        design_config = scenario.design_config()
        design, _ = obtain_design(design_config, find_cached_design_dir(design_config),
                                  log=lambda msg: print(msg, file=sys.stderr), extra={"scenario": scenario.name})
    what = "computing" if not hooks else "running"
    print(f"coopsim view: {what} {scenario.name}/{args.gain}/ic{args.ic} ...", file=sys.stderr, flush=True)
    result = run_simulation(design, scenario, gain=args.gain, ic=args.ic, duration=args.duration, hooks=hooks)
    return result, plant.model


class LiveView:
    """A step hook of :func:`sim.loop.run_simulation`: the run shown in MuJoCo's passive viewer while it runs, at
    ``speed`` × real time, ``fps`` frames per second of simulated time (see the module docstring). ``launch``
    defaults to ``mujoco.viewer.launch_passive``; ``clock``/``sleep`` pace it (a test passes stand-ins)."""

    def __init__(self, *, speed: float = 1.0, fps: float = 60.0, launch=None, clock=time.perf_counter,
                 sleep=time.sleep) -> None:
        if not (speed > 0 and fps > 0):
            raise ConfigError(f"--speed must be > 0; received {speed}")
        self.speed, self.fps, self.launch, self.clock, self.sleep = speed, fps, launch, clock, sleep
        self.viewer = None
        self._shown = None
        self.frames = 0
        self.skipped = 0
        self._every = 1
        self._start = 0.0

    def after_step(self, k: int, state) -> None:
        import mujoco

        from experiments.render import ARROW_LIFT, _add_arrow
        from sim.forces import compute_edge_axial_force, compute_internal_forces

        if self.viewer is None:
            if self.launch is None:
                import mujoco.viewer

                self.launch = mujoco.viewer.launch_passive
            self.viewer = self.launch(state.model, state.data, show_left_ui=False, show_right_ui=False)
            self._shown = (state.model, state.data)  # kept alive until the viewer is closed: it reads them
            self._every = max(1, round(1.0 / (self.fps * state.dt)))
            self._start = self.clock()
            with self.viewer.lock():  # a view of the whole team from its front, a little above
                cam = self.viewer.cam
                cam.distance, cam.elevation, cam.azimuth = 3.2, -25.0, 180.0 + np.degrees(
                    float(state.data.qpos[state.plant.platform_qpos[2]]))
        if k % self._every:
            return
        viewer = self.viewer
        if not viewer.is_running():
            raise KeyboardInterrupt  # the window was closed: the loop ends the run as "interrupted"
        t = (k + 1) * state.dt
        wait = t / self.speed - (self.clock() - self._start)
        if wait > 0:
            self.sleep(wait)
        elif wait < -1.0 / self.fps:  # behind real time (a slow display): skip the frame, the run catches up
            self.skipped += 1
            return
        layer = state.layer
        f_int = compute_internal_forces(layer.f_star)
        lift = np.array([0.0, 0.0, ARROW_LIFT])
        edge = np.asarray(layer.edge_out).reshape(-1, 6)
        axial = compute_edge_axial_force(edge[:, :3], edge[:, 3:])
        with viewer.lock():
            viewer.cam.lookat[:] = layer.xi.mean(axis=0)  # the camera follows the team
            viewer.user_scn.ngeom = 0
            for i in range(f_int.shape[0]):
                _add_arrow(mujoco, viewer.user_scn, layer.xi[i] + lift, 0.02 * f_int[i],
                           np.array([0.9, 0.1, 0.1, 1.0], np.float32), 0.012)
        # set_texts takes the viewer's lock itself: called inside ``lock()`` it deadlocks
        edges = "\n".join(f"{a + 1}-{b + 1}: {axial[j]:+.2f} N" for j, (a, b) in enumerate(state.edges))
        viewer.set_texts([(None, mujoco.mjtGridPos.mjGRID_TOPLEFT, f"t = {t:.2f} s", f"x{self.speed:g}"),
                          (None, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT, f"force along the edges (+ stretch)\n{edges}",
                           "arrows: f_int, 2 cm/N (wrist sensors)")])
        viewer.sync()
        self.frames += 1

    def close(self) -> None:
        """Close the viewer (its window and thread) before the run's model and data go."""
        if self.viewer is not None and hasattr(self.viewer, "close"):
            self.viewer.close()
            self.sleep(0.2)  # the viewer's thread finishes its frame on the data before it is freed
        self._shown = None


def play(model, record, *, speed: float = 1.0, launch=None, clock=time.perf_counter, sleep=time.sleep) -> int:
    """Play ``record``'s rows in a passive viewer at ``speed`` × real time; returns the number of rows shown.
    ``launch`` defaults to ``mujoco.viewer.launch_passive`` (a test passes a stand-in)."""
    import mujoco

    from experiments.render import ARROW_LIFT, _add_arrow
    from sim.record.rrd import choose_arrow_scale

    if launch is None:
        import mujoco.viewer

        launch = mujoco.viewer.launch_passive
    data = mujoco.MjData(model)
    peak = max(float(np.nanmax(np.linalg.norm(f, axis=-1))) if np.isfinite(f).any() else 0.0
               for f in (record.f_int, record.f_int_true))
    scale = choose_arrow_scale(peak, length=0.25)
    red, magenta = np.array([0.9, 0.1, 0.1, 1.0], np.float32), np.array([0.8, 0.2, 0.8, 1.0], np.float32)
    lift = np.array([0.0, 0.0, ARROW_LIFT])
    shown = 0
    with launch(model, data, show_left_ui=False, show_right_ui=False) as viewer:
        start = clock()
        for r in range(record.t.size):
            if not viewer.is_running():
                break
            wait = (record.t[r] - record.t[0]) / speed - (clock() - start)
            if wait > 0:
                sleep(wait)
            elif r + 1 < record.t.size and (record.t[r + 1] - record.t[0]) / speed < clock() - start:
                continue  # behind real time: skip the row rather than fall further behind
            with viewer.lock():
                data.qpos[:] = record.q[r]
                mujoco.mj_forward(model, data)
                viewer.user_scn.ngeom = 0
                for forces, rgba, up in ((record.f_int, red, lift), (record.f_int_true, magenta, 2 * lift)):
                    if np.isfinite(forces[r]).all():
                        for i in range(record.xi.shape[1]):
                            _add_arrow(mujoco, viewer.user_scn, record.xi[r, i] + up, scale * forces[r, i], rgba,
                                       0.012)
            # set_texts takes the viewer's lock itself: called inside ``lock()`` it deadlocks
            edges = "\n".join(f"{a + 1}-{b + 1}: {record.f_axial[r, k]:+.2f} N" for k, (a, b) in
                              enumerate(record.edges))
            viewer.set_texts([(None, mujoco.mjtGridPos.mjGRID_TOPLEFT, f"t = {record.t[r]:.2f} s", f"x{speed:g}"),
                              (None, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT, f"force along the edges (+ stretch)\n{edges}",
                               f"arrows: f_int, {100 * scale:g} cm/N\nred sensors, magenta truth")])
            viewer.sync()
            shown += 1
    return shown


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if not os.environ.get("DISPLAY"):
        print(f"coopsim view: {NO_DISPLAY}", file=sys.stderr)
        return 4
    os.environ.setdefault("MUJOCO_GL", "glfw")  # the viewer's own GL; an offscreen backend cannot open a window
    live = None
    wall = time.perf_counter()
    try:
        live = None if args.replay else LiveView(speed=args.speed)
        result, model = _run(args, hooks=() if live is None else (live,))
    except ConfigError as exc:
        print(f"coopsim view: {exc}", file=sys.stderr)
        return 2
    finally:
        if live is not None:
            live.close()
    if live is not None:
        print(f"coopsim view: {result.stop_reason} at t = {result.record.t[-1]:.2f} s; showed {live.frames} frames "
              f"live in {time.perf_counter() - wall:.1f} s ({live.skipped} skipped to keep real time)")
        return 0
    wall = time.perf_counter()
    shown = play(model, result.record, speed=args.speed)
    wall = time.perf_counter() - wall
    print(f"coopsim view: {result.stop_reason} at t = {result.record.t[-1]:.2f} s; showed {shown} of "
          f"{result.record.t.size} rows in {wall:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
