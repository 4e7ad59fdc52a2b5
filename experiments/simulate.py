"""``coopsim simulate``: run one gain of a design in one MuJoCo scene → ``run.npz``, ``run.rrd``, ``summary.json``.

    coopsim simulate --design results/design/fast/design.npz --gain relaxed --scene bar --ic 0 --duration 60

Exit status: 0 when the run ended normally (its duration, or settled at the goal); 2 on bad input (unknown gain or
scene, a design file with missing keys or wrong shapes or for another number of robots, ``--ic`` out of range);
3 when the run stopped abnormally (NaN/Inf, a MuJoCo warning, a joint limit, the tracking bound): the files are still
written, with what was recorded up to the stop, and ``summary.json`` says why (``stop_reason``). The keys of
``summary.json`` are documented in :mod:`sim.summary`.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from coopsim.errors import ConfigError
from experiments.threads import limit_blas_threads
from sim.loop import GAINS, SCENES, SimConfig, run_simulation, write_run

DEFAULT_DESIGN = Path("results/design/fast/design.npz")


def _parser() -> argparse.ArgumentParser:
    defaults = SimConfig()
    p = argparse.ArgumentParser(prog="coopsim simulate", description=__doc__.split("\n\n")[0])
    p.add_argument("--design", type=Path, default=DEFAULT_DESIGN, help=f"design.npz (default {DEFAULT_DESIGN})")
    p.add_argument("--gain", default=defaults.gain, help=f"{' | '.join(GAINS)} (default {defaults.gain})")
    p.add_argument("--scene", default=defaults.scene, help=f"{' | '.join(SCENES)} (default {defaults.scene})")
    p.add_argument("--ic", type=int, default=defaults.ic, help="row of the design's x0 (default 0)")
    p.add_argument("--duration", type=float, default=defaults.duration,
                   help=f"maximum simulated time [s] (default {defaults.duration:g})")
    p.add_argument("--no-settle-stop", action="store_true", help="run the whole duration even after settling")
    p.add_argument("--ramp", type=float, default=defaults.ramp_time,
                   help="blend u in over this time [s] (default 0: off, as in the paper's experiment)")
    p.add_argument("--record-every", type=int, default=defaults.record_every,
                   help=f"record every n-th 1 ms step (default {defaults.record_every})")
    p.add_argument("--max-tracking-error", type=float, default=defaults.max_tracking_error,
                   help=f"stop when a grip point is this far from its desired position [m] "
                        f"(default {defaults.max_tracking_error:g})")
    p.add_argument("--contacts", action="store_true",
                   help="turn MuJoCo's collision detection on (off by default: no normal run touches the floor)")
    p.add_argument("--out", type=Path, default=None,
                   help="output directory (default results/simulate/<scene>-<gain>-ic<ic>)")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    return p


class _Progress:
    """A one-line progress display on stderr (rewritten in place on a terminal, a few lines otherwise)."""

    def __init__(self, label: str, duration: float) -> None:
        self.label, self.duration, self.t0, self.last = label, duration, time.perf_counter(), -1.0
        self.tty = sys.stderr.isatty()

    def __call__(self, fraction: float) -> None:
        if not self.tty and fraction - self.last < 0.25 and fraction < 1.0:
            return
        self.last = fraction
        wall = time.perf_counter() - self.t0
        rtf = fraction * self.duration / wall if wall > 0 else 0.0
        end = "\r" if self.tty else "\n"
        print(f"{self.label}: {100 * fraction:5.1f} %  t = {fraction * self.duration:6.1f} s  ({rtf:4.1f}x real time)",
              end=end, file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    limit_blas_threads(1)
    try:
        from controller.io import load_design

        config = SimConfig(scene=args.scene, gain=args.gain, ic=args.ic, duration=args.duration,
                           record_every=args.record_every, stop_when_settled=not args.no_settle_stop,
                           ramp_time=args.ramp, contacts=args.contacts,
                           max_tracking_error=args.max_tracking_error)
        if not args.design.exists():
            raise ConfigError(f"design file {args.design} does not exist (make one with `coopsim design`)")
        design = load_design(args.design)
        label = f"{config.scene}/{config.gain}/ic{config.ic}"
        progress = None if args.quiet else _Progress(label, config.duration)
        result = run_simulation(design, config, progress=progress)
    except ConfigError as exc:
        print(f"\ncoopsim simulate: {exc}", file=sys.stderr)
        return 2
    if progress is not None and progress.tty:
        print(file=sys.stderr)
    out = args.out or Path("results/simulate") / f"{config.scene}-{config.gain}-ic{config.ic}"
    write_run(out, result)
    s = result.summary
    print(f"{label}: {result.stop_reason} after {s['sim_time']:.2f} s simulated in {s['wall_time']:.1f} s "
          f"({s['real_time_factor']:.1f}x real time); peak |axial force| {s['peak_axial_force']:.2f} N, "
          f"RMS {s['rms_axial_force']:.2f} N; max formation error {1000 * s['max_formation_error']:.1f} mm; "
          f"final goal error {max(s['final_goal_error'] or [float('nan')]) * 100:.1f} cm -> {out}")
    if result.failed:
        print(f"coopsim simulate: the run stopped abnormally ({result.stop_reason}); the files hold what was recorded "
              f"up to t = {s['sim_time']:.3f} s", file=sys.stderr)
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(main())
