"""``coopsim simulate``: run one gain of a design in one scenario's MuJoCo scene → ``run.npz``, ``run.rrd``,
``summary.json``.

    coopsim simulate --scenario panda_bar --gain relaxed [--ic 0] [--duration 60] [--seed 0] [--out DIR]
    coopsim simulate --design results/design/fast/design.npz --scene bar --gain lqr

``--scenario`` is a built-in scenario (``coopsim scenarios`` lists them) or a scenario TOML file; ``--scene bar|free``
is the paper scenarios' old name. Without ``--design`` the scenario's design is taken from the design cache
``results/designs/<hash>/`` (the one ``coopsim design --scenario`` writes), or designed there first. Exit status: 0
when the run ended normally (its duration, or settled at the goal); 2 on bad input (unknown gain or scenario, a
design file with missing keys or wrong shapes or for another number of robots, ``--ic`` out of range); 3 when the run
stopped abnormally (NaN/Inf, a MuJoCo warning, a joint limit, the tracking bound): the files are still written, with
what was recorded up to the stop, and ``summary.json`` says why (``stop_reason``). The keys of ``summary.json`` are
documented in :mod:`sim.summary`.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from coopsim.errors import ConfigError
from experiments.threads import limit_blas_threads
from sim.loop import GAINS, SimConfig, load_plant, run_simulation, write_run
from sim.scenario import ALIASES, SCENARIOS, load_scenario


def _parser() -> argparse.ArgumentParser:
    defaults = SimConfig()
    p = argparse.ArgumentParser(prog="coopsim simulate", description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default=None,
                   help=f"a built-in scenario ({' | '.join(SCENARIOS)}) or a scenario .toml file (default paper_bar)")
    p.add_argument("--scene", default=None, choices=list(ALIASES),
                   help="the paper scenarios' old names: bar = paper_bar, free = paper_free")
    p.add_argument("--design", type=Path, default=None,
                   help="design.npz (default: the scenario's design from the cache results/designs/, designed "
                        "there if missing)")
    p.add_argument("--preset", default=None, help="design preset when designing (default: the scenario's)")
    p.add_argument("--structure", default=None,
                   help="when designing: also the decentralised gain with this structure (local | formation | full)")
    p.add_argument("--gain", default=defaults.gain,
                   help=f"a gain of the design by name: {' | '.join(GAINS)} (default {defaults.gain})")
    p.add_argument("--ic", type=int, default=defaults.ic, help="row of the design's x0 (default 0)")
    p.add_argument("--duration", type=float, default=None,
                   help="maximum simulated time [s] (default: the scenario's run.duration, 60 for the built-ins)")
    p.add_argument("--seed", type=int, default=None,
                   help="seed of the run's random generator (default: the scenario's run.seed)")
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
                   help="output directory (default results/simulate/<scenario>-<gain>-ic<ic>)")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.add_argument("--spawn", action="store_true", help="also stream the recording to a rerun viewer started for it")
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
        from experiments.design import find_cached_design_dir, obtain_design

        if args.scenario is not None and args.scene is not None:
            raise ConfigError(f"--scenario {args.scenario} and --scene {args.scene}: give one of them")
        scenario = load_scenario(args.scenario or args.scene or "paper_bar")
        overrides = {"gain": args.gain, "ic": args.ic, "record_every": args.record_every,
                     "stop_when_settled": not args.no_settle_stop, "ramp_time": args.ramp,
                     "contacts": args.contacts, "max_tracking_error": args.max_tracking_error}
        if args.duration is not None:
            overrides["duration"] = args.duration
        if args.seed is not None:
            overrides["seed"] = args.seed
        config = scenario.sim_config(**overrides)
        plant = load_plant(scenario.team)  # the scene first: a grip point out of reach fails before any design
        if args.design is not None:
            if not args.design.exists():
                raise ConfigError(f"--design {args.design} does not exist (make one with `coopsim design`)")
            design = load_design(args.design)
        else:
            design_config = scenario.design_config(args.preset)
            if args.structure is not None:
                design_config = dataclasses.replace(design_config, structure=args.structure)
            design, _ = obtain_design(design_config, find_cached_design_dir(design_config),
                                      log=lambda msg: print(msg, file=sys.stderr), extra={"scenario": scenario.name})
        label = f"{scenario.name}/{config.gain}/ic{config.ic}"
        progress = None if args.quiet else _Progress(label, config.duration)
        result = run_simulation(design, config, progress=progress, plant=plant)
    except ConfigError as exc:
        print(f"\ncoopsim simulate: {exc}", file=sys.stderr)
        return 2
    if progress is not None and progress.tty:
        print(file=sys.stderr)
    out = args.out or Path("results/simulate") / f"{scenario.name}-{config.gain}-ic{config.ic}"
    write_run(out, result, design_hash=design.config_hash or None, spawn=args.spawn)
    s = result.summary
    force = (f"peak |axial force| {s['peak_axial_force']:.2f} N, RMS {s['rms_axial_force']:.2f} N"
             if s["has_object"] else "no object")
    print(f"{label}: {result.stop_reason} after {s['sim_time']:.2f} s simulated in {s['wall_time']:.1f} s "
          f"({s['real_time_factor']:.1f}x real time); {force}; max formation error "
          f"{1000 * s['max_formation_error']:.1f} mm; final goal error "
          f"{max(s['final_goal_error'] or [float('nan')]) * 100:.1f} cm -> {out}")
    if result.failed:
        print(f"coopsim simulate: the run stopped abnormally ({result.stop_reason}); the files hold what was recorded "
              f"up to t = {s['sim_time']:.3f} s", file=sys.stderr)
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(main())
