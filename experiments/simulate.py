"""``coopsim simulate``: run one team controller in one scenario's MuJoCo scene → ``run.npz``, ``run.rrd``,
``summary.json``.

    coopsim simulate --scenario panda_bar --gain relaxed [--ic 0] [--duration 60] [--seed 0] [--out DIR]
    coopsim simulate --design results/design/fast/design.npz --scene bar --gain lqr
    coopsim simulate --scenario paper_bar --controller lqr_force         # a built-in controller
    coopsim simulate --controller examples/my_controller.py:CentroidPD   # your own (or module:Class)

``--gain`` runs a gain of the design by name; ``--controller`` a built-in controller, ``path/file.py:Class`` or
``module:Class`` (its parameters from the scenario's ``[controller]`` table when it names the same controller);
neither: the scenario's ``[controller]``, else the relaxed gain.

``--scenario`` is a built-in scenario (``coopsim scenarios`` lists them) or a scenario TOML file; ``--scene bar|free``
is the paper scenarios' old name. Without ``--design`` the scenario's design is taken from the design cache
``results/designs/<hash>/`` (``coopsim design`` and ``coopsim paper`` put theirs there too), or designed there first.

Exit status: 0 when the run ended normally (its duration, or settled at the goal); 2 on bad input (unknown gain or
scenario, a design file with missing keys or wrong shapes or for another number of robots, ``--ic`` out of range, an
output folder that cannot be written), checked before the run starts; 3 when the run stopped abnormally (NaN/Inf, a
MuJoCo warning, a joint limit, the tracking bound): the files are still written, with what was recorded up to the
stop, and ``summary.json`` says why (``stop_reason``, ``stop_message``, also printed); 130 when interrupted (Ctrl-C),
143 on SIGTERM: the run stops and its files are written with what was recorded, ``stop_reason`` ``interrupted``; 1
when the files could not be written. The keys of ``summary.json`` are documented in :mod:`sim.summary`; its
``provenance`` (the design's path and hashes, the scenario, the seed, the command, package versions, the git commit)
in :mod:`experiments.provenance`.

The output folder: the run's record streams into ``DIR/run.partial/`` as it runs (:mod:`sim.record.stream`; memory
stays bounded whatever ``--duration`` is); at the end ``run.npz``, ``run.rrd`` and ``summary.json`` are written, each
atomically, ``summary.json`` last, and the stream removed. Other files in ``DIR`` are never touched; a previous run's
own files are removed when the new run starts. One command at a time writes into ``DIR`` (its lock,
:mod:`experiments.output_lock`, as ``sweep`` and ``paper``): a second one is refused with exit 2. A run killed outright (SIGKILL, out of memory) leaves
``run.partial/``: ``sim.record.files.load_run_folder(DIR)`` and ``coopsim render DIR`` read it (marked partial).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import sys
import time
from pathlib import Path

from controller.registry import BUILT_IN
from coopsim.errors import (
    SIGTERM_MESSAGE,
    ConfigError,
    Terminated,
    describe_interrupt,
    interrupt_exit_status,
    raise_on_sigterm,
)
from coopsim.scenario import ALIASES, SCENARIOS, RunSettings, load_scenario, locate_scenario_file
from experiments.arguments import (
    check_output_dir,
    describe,
    describe_os_error,
    naming_flag,
    non_negative_float,
    non_negative_int,
    positive_float,
    positive_int,
)
from experiments.output_lock import hold_output_lock
from experiments.provenance import build_provenance
from experiments.threads import limit_blas_threads
from sim.loop import GAINS, choose_controller, estimate_record_bytes, load_plant, run_simulation
from sim.record.files import clear_run_files, write_run_in_place
from sim.record.stream import STREAM_DIR

#: a run setting (RunSettings' field) → the flag that sets it (its messages name the field; the user typed the flag)
_FLAGS = {"seed": "--seed", "duration": "--duration", "ramp_time": "--ramp", "record_every": "--record-every",
          "max_tracking_error": "--max-tracking-error"}
INTERRUPTED = "interrupted"
"""The stop reason of a run stopped by Ctrl-C (sim.loop returns its record so far)."""


def _parser() -> argparse.ArgumentParser:
    defaults = RunSettings()
    p = argparse.ArgumentParser(prog="coopsim simulate", description=describe(__doc__))
    p.add_argument("--scenario", default=None,
                   help=f"a built-in scenario ({' | '.join(SCENARIOS)}) or a scenario file: a path, or a shipped "
                        "one's name (heavy_bar, ...; `coopsim scenarios` lists them; default paper_bar)")
    p.add_argument("--scene", default=None, choices=list(ALIASES),
                   help="the paper scenarios' old names: bar = paper_bar, free = paper_free")
    p.add_argument("--design", type=Path, default=None,
                   help="design.npz (default: the scenario's design from the cache results/designs/, designed "
                        "there if missing)")
    p.add_argument("--preset", default=None, help="design preset when designing (default: the scenario's)")
    p.add_argument("--structure", default=None,
                   help="when designing: also the decentralised gain with this structure (local | formation | full)")
    p.add_argument("--gain", default=None,
                   help=f"a gain of the design by name: {' | '.join(GAINS)} (default: the scenario's controller, else "
                        "relaxed)")
    p.add_argument("--controller", default=None,
                   help=f"a team controller: a built-in ({' | '.join(BUILT_IN)}), path/to/file.py:Class or "
                        "module:Class (parameters from the scenario's [controller] table)")
    p.add_argument("--ic", type=non_negative_int, default=0, help="row of the design's x0 (default 0)")
    p.add_argument("--duration", type=positive_float, default=None,
                   help="maximum simulated time [s] (default: the scenario's run.duration, 60 for the built-ins)")
    p.add_argument("--seed", type=non_negative_int, default=None,
                   help="seed of the run's random generator (default: the scenario's run.seed)")
    p.add_argument("--no-settle-stop", action="store_true", help="run the whole duration even after settling")
    p.add_argument("--governor", action="store_true",
                   help="run the design gain under the governor within the scenario's [limits] (limits.governor)")
    p.add_argument("--ramp", type=non_negative_float, default=None,
                   help="blend u in over this time [s] (default 0: off, as in the paper's experiment)")
    p.add_argument("--record-every", type=positive_int, default=None,
                   help=f"record every n-th 1 ms step (default: the scenario's run.record_every, "
                        f"{defaults.record_every} for the built-ins)")
    p.add_argument("--max-tracking-error", type=positive_float, default=None,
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
    """A one-line progress display on stderr: rewritten in place on a terminal; otherwise a line every quarter of the
    run, at least every :data:`QUIET_SECONDS` of wall time (a long run still shows it goes), and once at the end."""

    QUIET_SECONDS = 30.0

    def __init__(self, label: str, duration: float) -> None:
        self.label, self.duration, self.t0, self.last, self.last_wall = label, duration, None, -1.0, 0.0
        self.tty = sys.stderr.isatty()

    def __call__(self, fraction: float) -> None:
        if self.t0 is None:  # the loop's first call: its real-time factor is the summary's (the loop's own time)
            self.t0 = time.perf_counter()
        wall = time.perf_counter() - self.t0
        if fraction == self.last or not self.tty and fraction - self.last < 0.25 and fraction < 1.0 and \
                wall - self.last_wall < self.QUIET_SECONDS:
            return
        self.last, self.last_wall = fraction, wall
        rtf = fraction * self.duration / wall if wall > 0 else 0.0
        end = "\r" if self.tty else "\n"
        print(f"{self.label}: {100 * fraction:5.1f} %  t = {fraction * self.duration:6.1f} s  ({rtf:4.1f}x real time)",
              end=end, file=sys.stderr, flush=True)


def _build_run_settings(args, scenario) -> RunSettings:
    """The run's settings: the scenario's with the flags given; a ConfigError names the flag, not the field."""
    overrides = {"record_every": args.record_every, "stop_when_settled": False if args.no_settle_stop else None,
                 "ramp_time": args.ramp, "contacts": True if args.contacts else None,
                 "max_tracking_error": args.max_tracking_error, "duration": args.duration, "seed": args.seed}
    try:
        return scenario.run.replace(**overrides)
    except ConfigError as exc:
        message = str(exc)
        for name, flag in _FLAGS.items():
            for field_name in (f"run.{name} [steps] ", f"run.{name} "):
                if message.startswith(field_name) and overrides.get(name) is not None:
                    raise ConfigError(f"{flag} {message[len(field_name):]}") from exc
        raise


def _label_of(choice) -> str:
    """A short name of the chosen controller for labels and folder names (a file target's class name)."""
    name = choice if isinstance(choice, str) else getattr(choice, "target", getattr(choice, "name", "controller"))
    return name.rpartition(":")[2] if ":" in name else name


ASSEMBLY_FACTOR = 2.5
"""Memory to assemble a run's files at its end ÷ its streamed record's size (measured: docs/record.md)."""


def _available_memory() -> int | None:
    """MemAvailable of /proc/meminfo [bytes] (None where there is none)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def warn_if_short(out: Path, need: int) -> None:
    """Say up front what a run that lasts its whole duration would need beyond what the machine has now: ``need``
    bytes of disk for its streamed record in ``out`` (a run that settles early takes only what it did), and about
    :data:`ASSEMBLY_FACTOR` times that in memory to write its files at the end. Nothing is refused: a full disk stops
    the run as ``write_error`` keeping what was written, and a record too large to assemble stays in the stream."""
    import shutil

    probe = out
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    try:
        free = shutil.disk_usage(probe).free
    except OSError:
        free = None
    gib = need / (1 << 30)
    if free is not None and need > free:
        print(f"coopsim simulate: a run that lasts its whole --duration would write about {gib:.1f} GiB into "
              f"{out}, more than the {free / (1 << 30):.1f} GiB free there; it stops with stop_reason write_error "
              "when the disk is full, keeping what was written (a coarser --record-every or a shorter --duration "
              "needs less)", file=sys.stderr)
    available = _available_memory()
    if available is not None and ASSEMBLY_FACTOR * need > available:
        print(f"coopsim simulate: a run that lasts its whole --duration would need about "
              f"{ASSEMBLY_FACTOR * gib:.1f} GiB of memory to write its files at the end, more than the "
              f"{available / (1 << 30):.1f} GiB available now; its record streams to {out / STREAM_DIR} as it goes "
              "and stays readable there if the end cannot be written", file=sys.stderr)


def write_run_with_provenance(out: Path, result, provenance: dict, *, design_hash: str | None = None,
                              spawn: bool = False) -> None:
    """Write the run's files into ``out`` (:func:`sim.record.files.write_run_in_place`: only its own files, other files
    in the folder untouched) with its provenance in ``summary.json`` (key ``provenance``) and in ``run.npz`` (its
    ``metadata``, read back by ``sim.record.load_run_metadata``)."""
    result = dataclasses.replace(result, summary={**result.summary, "provenance": provenance})
    write_run_in_place(out, result, design_hash=design_hash, metadata=provenance, spawn=spawn)


def _obtain_design(args, scenario):
    """The design (``--design``, or the scenario's from the cache, designed there if missing) and its file."""
    from controller.io import load_design
    from experiments.design import check_design_matches, find_cached_design_dir, obtain_design

    if args.design is not None:
        with naming_flag(f"--design {args.design}"):
            if not args.design.exists():
                raise ConfigError("does not exist (make one with `coopsim design`)")
            design = load_design(args.design)
        path = args.design / "design.npz" if args.design.is_dir() else args.design
        check_design_matches(design, scenario, path, scenario_arg=args.scenario or args.scene)
        return design, path
    with naming_flag(f"--preset {args.preset}"):
        design_config = scenario.design_config(args.preset)
    if args.structure is not None:
        with naming_flag(f"--structure {args.structure}"):
            design_config = dataclasses.replace(design_config, structure=args.structure)
    directory = find_cached_design_dir(design_config)
    design, _ = obtain_design(design_config, directory, log=lambda msg: print(msg, file=sys.stderr),
                              extra={"scenario": scenario.name})
    return design, directory / "design.npz"


def main(argv: list[str] | None = None) -> int:
    with contextlib.ExitStack() as held:  # the output folder's lock, from the clearing of an earlier run to the end
        return _main(argv, held)


def _main(argv: list[str] | None, held: contextlib.ExitStack) -> int:
    args = _parser().parse_args(argv)
    command = ["coopsim", "simulate", *(sys.argv[1:] if argv is None else argv)]
    limit_blas_threads(1)
    progress = out = None
    try:
        from controller.io import select_gain

        if args.scenario is not None and args.scene is not None:
            raise ConfigError(f"--scenario {args.scenario} and --scene {args.scene}: give one of them")
        flag = f"--scenario {args.scenario}" if args.scenario is not None else f"--scene {args.scene}"
        with naming_flag(flag):
            scenario = load_scenario(args.scenario or args.scene or "paper_bar")
        if args.governor:
            from coopsim.scenario import apply_overrides

            with naming_flag("--governor (the scenario's [limits] table)"):
                scenario = apply_overrides(scenario, {"limits.governor": True})
        settings = _build_run_settings(args, scenario)
        with naming_flag("--controller" if args.controller is not None else "--gain"):
            choice = choose_controller(scenario, controller=args.controller, gain=args.gain)
        gain, ic = _label_of(choice), args.ic
        out = args.out or Path("results/simulate") / f"{scenario.name}-{gain}-ic{ic}"
        check_output_dir(out, "--out" if args.out is not None else "the output directory")
        plant = load_plant(scenario.team)  # the scene first: a grip point out of reach fails before any design
        design, design_path = _obtain_design(args, scenario)
        if isinstance(choice, str):
            with naming_flag(f"--gain {gain}"):
                select_gain(design, gain)
        if ic >= design.x0.shape[0]:
            raise ConfigError(f"--ic {ic}: initial condition {ic} out of range; the design has "
                              f"{design.x0.shape[0]} (0..{design.x0.shape[0] - 1})")
        label = f"{scenario.name}/{gain}/ic{ic}"
        progress = None if args.quiet else _Progress(label, settings.duration)
        out_flag = "--out" if args.out is not None else "the output directory"
        # one command at a time in the folder (two runs streaming into one run.partial/ would mix), then a
        # previous run's own files go: the folder never mixes two runs
        held.enter_context(hold_output_lock(Path(out), " ".join(command), lambda m: print(m, file=sys.stderr),
                                            flag=out_flag))
        with naming_flag(f"{out_flag} {out}"):
            clear_run_files(out)
        warn_if_short(out, estimate_record_bytes(plant, len(scenario.rigid_edges), settings))
        with naming_flag(f"--controller {args.controller}" if args.controller is not None else "the controller"):
            result = run_simulation(design, dataclasses.replace(scenario, run=settings), controller=choice, ic=ic,
                                    progress=progress, plant=plant, stream=out / STREAM_DIR)
    except ConfigError as exc:
        print(f"\ncoopsim simulate: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:  # before the run, or a loop that does not return its record on Ctrl-C
        print(f"\ncoopsim simulate: {describe_interrupt(exc)} before a record was returned; nothing written"
              f"{'' if out is None else f' to {out}'}", file=sys.stderr)
        return interrupt_exit_status(exc)
    if progress is not None and progress.tty:
        print(file=sys.stderr)
    provenance = build_provenance(design_path=design_path, design_hash=design.config_hash, scenario=scenario.name,
                                  scenario_file=locate_scenario_file(args.scenario or args.scene or "paper_bar"),
                                  seed=settings.seed, argv=command)
    try:
        write_run_with_provenance(out, result, provenance, design_hash=design.config_hash or None, spawn=args.spawn)
    except OSError as exc:
        print(f"coopsim simulate: cannot write the run into {out}: {describe_os_error(exc)}; its record so far "
              f"stays readable in {out / STREAM_DIR}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        print(f"\ncoopsim simulate: {describe_interrupt(exc)} while writing {out}; its record stays readable in "
              f"{out / STREAM_DIR}", file=sys.stderr)
        return interrupt_exit_status(exc)
    s = result.summary
    def fmt(value, scale: float = 1.0, digits: int = 2) -> str:  # a figure, or "n/a" for a run without one
        return "n/a" if value is None else f"{scale * value:.{digits}f}"

    force = (f"peak |axial force| {fmt(s['peak_axial_force'])} N, RMS {fmt(s['rms_axial_force'])} N"
             if s["has_object"] else "no object")
    goal_error = max(s["final_goal_error"]) if s["final_goal_error"] else None
    print(f"{label}: {result.stop_reason} after {s['sim_time']:.2f} s simulated in {s['wall_time']:.1f} s "
          f"({fmt(s['real_time_factor'], digits=1)}x real time); {force}; max formation error "
          f"{fmt(s['max_formation_error'], 1000, 1)} mm; final goal error {fmt(goal_error, 100, 1)} cm -> {out}")
    if result.stop_reason == INTERRUPTED:
        print(f"coopsim simulate: {result.stop_message or 'interrupted'}; the files hold what was recorded up to t = "
              f"{s['sim_time']:.3f} s", file=sys.stderr)
        return Terminated.EXIT_STATUS if result.stop_message == SIGTERM_MESSAGE else 130
    if result.failed:
        why = f": {result.stop_message}" if result.stop_message else ""
        print(f"coopsim simulate: the run stopped abnormally ({result.stop_reason}){why}; the files hold what was "
              f"recorded up to t = {s['sim_time']:.3f} s", file=sys.stderr)
        return 3
    return 0


if __name__ == "__main__":
    raise_on_sigterm()
    sys.exit(main())
