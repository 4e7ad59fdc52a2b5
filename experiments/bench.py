"""coopsim bench: every built-in scenario × every built-in controller, ideal and under imperfections, as one table.

    coopsim bench [--quick] [--out DIR] [--scenarios NAME ...] [--controllers NAME ...] [--ics I ...]
                  [--samples N] [--max-duration S] [--preset NAME] [--design-cache DIR] [--dry-run]
                  [--jobs N | --dask-local | --scheduler ADDRESS]

One plan of runs on the batch runner (:mod:`experiments.runner`: a process pool or Dask), made of two blocks:

- **ideal**: each scenario (default every built-in of ``coopsim.scenario.SCENARIOS`` that carries an object;
  ``paper_free`` is ``paper_bar``'s free scene) with its object and without it (``Scenario.without_object``: the
  same design), × each controller (default every built-in of ``controller.registry.BUILT_IN``), × the initial
  conditions (default all five). A design gain the scenario's design lacks (``decentralised``: only designs made
  with a structure have it) is skipped and said so in the log and in ``leaderboard.md``.
- **mc**: a Monte Carlo under the imperfections of ``sweeps/robustness.toml`` (``--mc FILE`` another sweep file):
  its fixed overrides and its random axes, drawn from its seeded generator (``[random] seed``), ``--samples`` points
  (default the file's, 100) × each controller, on the file's scenario (``paper_bar``) and its initial conditions.
- **net**: separate bases over the network — the grid of ``sweeps/challenge.toml`` (``--network FILE``; ``none``:
  no such block) on its scenarios (``two_base_bar``, ``four_base_box``), its axes (the bases' calibration error,
  the network's delay and loss) one at a time through the reference point (:func:`list_axis_points`), × each
  controller, with the file's fixed overrides and bound.

Durations: the paper's rule (``experiments.paper.plan_runs``): a linear gain's run is bounded by 1.25 × the linear
model's time to within 1 cm of the goal (worst of the initial conditions run) + 10 s; every other controller gets
the longest of the scenario's linear bounds (the LQR's, ≈ 180 s on paper_bar). Runs stop once settled at the goal,
so the bound costs only the runs that never settle. ``--max-duration S`` bounds every run by S instead.

``--quick`` (measured within 10 minutes on 2 cores, docs/bench.md): the scenarios paper_bar and three_arm_plate,
initial condition 0, 8 Monte Carlo samples per controller, the net block on two_base_bar with each axis's last value
only, and a fixed 30 s bound (the LQR-driven controllers then
do not reach the goal: their time to the goal reads "> 30 s"); into ``results/bench/quick``. Any flag given beside
it replaces that part of the quick size.

Writes into DIR (default ``results/bench``): ``results.parquet`` (one row per run: the sweep's columns,
``experiments.sweep_report``, plus ``block`` ideal | mc, ``bench_scenario`` and ``scene`` free | the object's
kind), ``leaderboard.md`` (per scenario × controller, see docs/bench.md), ``leaderboard.png`` (RMS internal
force with the object against the formation error without it, per controller, log axes), ``bench.json`` (the plan)
and ``runs/<run>/`` (``<block>_<scenario>_<scene>_<controller>[_p<point>]_ic<i>_s<seed>``, the controller's
name made a folder name by ``experiments.arguments.name_controller_folders``: ``examples/my_controller.py:CentroidPD``
→ ``my_controller-CentroidPD``; the table keeps the full name). As ``coopsim sweep``: designs are cached per hash
(``--design-cache``, default the design cache of ``experiments.design``), one command at a time writes into DIR
(``DIR/.coopsim.lock``; a DIR that cannot be written is refused, exit 2), a second call skips the complete runs,
Ctrl-C keeps the finished runs and exits 130. Exit status: 0 done (runs that stopped abnormally are results, counted
in the table), 1 a run raised, 2 bad arguments (an unknown scenario or controller is named), 130 interrupted.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from controller.config import hash_config
from controller.registry import BUILT_IN, LINEAR_GAINS, load_controller
from coopsim.atomic import write_json_atomic, write_text_atomic
from coopsim.errors import ConfigError, CoopsimError
from coopsim.resources import find_sweep_file
from coopsim.scenario import SCENARIOS, Scenario, apply_overrides, load_scenario
from experiments.arguments import (
    describe,
    name_controller_folders,
    non_negative_int,
    positive_float,
    positive_int,
)
from experiments.output_lock import hold_output_lock
from experiments.runner import (
    BatchDiskFull,
    BatchInterrupted,
    RunTask,
    add_executor_arguments,
    check_scheduler_reachable,
    describe_interrupted_batch,
    executor_choice_from_args,
    run_batch,
)
from experiments.sweep import PlannedRun, SweepSpec, iterate_points, read_sweep

GOVERNED = "+governor"
"""A linear gain's name with this suffix (``relaxed+governor``): the gain under the governor (controller.governor),
told the base's true velocity limit of each Monte Carlo sample (:data:`GOVERNED_IDEAL_LIMITS` elsewhere) and
:data:`GOVERNED_ACCELERATION` (:func:`tell_limits`; so is a controller whose registry entry ``reads_limits``, the
``mpc``); bounded like the non-linear controllers (the longest of the linear bounds)."""
GOVERNED_IDEAL_LIMITS = (0.8, 0.8, 1.0)
"""The base velocity [m/s, m/s, rad/s] a controller that reads limits is told in the ideal block (a realistic base:
docs/limits.md)."""
GOVERNED_ACCELERATION = (1.0, 1.0, 2.0)
"""The base acceleration [m/s², m/s², rad/s²] a controller that reads limits is told (the Monte Carlo does not limit
it)."""


def split_governed(name: str) -> tuple[str, bool]:
    """(the controller's own name, whether it runs under the governor) of a bench controller name."""
    return (name[: -len(GOVERNED)], True) if name.endswith(GOVERNED) else (name, False)


def tell_limits(values: dict) -> dict:
    """The overrides that tell a run's controller the base's limits: the velocity limit in ``values``
    (``imperfections.platform.max_velocity``: a Monte Carlo sample's true one) or :data:`GOVERNED_IDEAL_LIMITS`, and
    :data:`GOVERNED_ACCELERATION` (for a governed gain, and for a controller whose registry entry ``reads_limits``)."""
    v = values.get("imperfections.platform.max_velocity", GOVERNED_IDEAL_LIMITS)
    v = list(np.broadcast_to(np.asarray(v, float), 3))
    return {"limits.base_velocity": v, "limits.base_acceleration": list(GOVERNED_ACCELERATION)}


def govern_overrides(values: dict) -> dict:
    """The overrides that put a run's linear gain under the governor, told the limits (:func:`tell_limits`)."""
    return {"limits.governor": True, **tell_limits(values)}


MC_FILE = "robustness"  # a sweep shipped with coopsim (coopsim.resources.find_sweep_file): no source tree needed
"""The Monte Carlo's imperfections (overrides, random axes, seed, scenario, initial conditions)."""
NETWORK_FILE = "challenge"
"""The separate-bases block's grid (sweeps/challenge.toml: its scenarios, fixed overrides and grid axes)."""


def list_axis_points(spec: SweepSpec, ends_only: bool = False) -> list[dict]:
    """The points of a grid sweep along its axes: the reference (every axis at its first value) first, then each
    axis's other values (``ends_only``: its last) with the others at their first — the lines through the reference
    that ``python -m experiments.tolerance`` reads, not the whole product."""
    grid = [a for a in spec.axes if not a.is_random]
    if len(grid) != len(spec.axes):
        raise ConfigError(f"--network {spec.name}: expected grid axes only (values = [...]); its random axes "
                          f"{[a.path for a in spec.axes if a.is_random]} belong in --mc")
    reference = {a.path: a.values[0] for a in grid}
    points = [dict(reference)]
    for a in grid:
        for v in (a.values[-1:] if ends_only else a.values[1:]):
            points.append({**reference, a.path: v})
    return points
QUICK = {"scenarios": ["paper_bar", "three_arm_plate"], "ics": [0], "samples": 8, "max_duration": 30.0}
"""What ``--quick`` runs (each entry replaced by its flag when given); its separate-bases block: the network file's
first scenario and each axis's last value beside the reference."""
"""What ``--quick`` runs (each entry replaced by its flag when given)."""
FREE_SCENES = {"paper_free": "paper_bar"}
"""Built-ins that are another built-in's scene without its object (run there, not as scenarios of their own)."""


def list_default_scenarios() -> list[str]:
    """Every built-in scenario but those that are another's free scene."""
    return [name for name in SCENARIOS if name not in FREE_SCENES]


@dataclass(frozen=True)
class BenchPlan:
    """The planned runs and what the leaderboard says of them: ``runs`` (each with ``block``, ``base`` and
    ``scene`` in :attr:`labels`), the controllers skipped per scenario and why."""

    runs: tuple[PlannedRun, ...]
    labels: tuple[tuple[str, str, str], ...]
    """Per run: (block ideal | mc, the bench scenario, the scene: free | the object's kind)."""
    skipped: tuple[str, ...]
    controllers: tuple[str, ...]
    scenarios: tuple[str, ...]
    mc_scenario: str | None
    samples: int
    controller_labels: tuple[str, ...] = ()
    """Per run: the bench's name of its controller (``relaxed+governor`` where the task runs ``relaxed``)."""
    network_scenarios: tuple[str, ...] = ()
    """The separate-bases block's scenarios (``block`` net), in the network file's order."""


class _Designs:
    """The design of each design problem, obtained once (from the cache, or designed) and held by its hash."""

    def __init__(self, preset: str | None, cache: Path, log) -> None:
        self.preset, self.cache, self.log = preset, cache, log
        self.found: dict[str, tuple[str, object]] = {}

    def obtain(self, scenario: Scenario, preset: str | None = None) -> tuple[str, str, object]:
        """(design.npz path, configuration hash, Design) of ``scenario``'s design problem."""
        from experiments.design import find_cached_design_dir, obtain_design

        config = scenario.design_config(preset or self.preset)
        digest = hash_config(config)
        if digest not in self.found:
            directory = find_cached_design_dir(config, self.cache)
            design, _ = obtain_design(config, directory, self.log)
            self.found[digest] = (str(directory / "design.npz"), design)
        path, design = self.found[digest]
        return path, digest, design


def bound_durations(design, controllers, ics, max_duration: float | None) -> dict[str, float]:
    """Each controller's run bound [s]: ``max_duration``, else the paper's rule for the linear gains and the longest
    of those for the others (see the module docstring)."""
    from experiments.paper import plan_runs as plan_paper_runs

    if max_duration is not None:
        return dict.fromkeys(controllers, float(max_duration))
    linear = [g for g in LINEAR_GAINS if g in design.gains]
    bounds = {spec.gain: spec.duration for spec in plan_paper_runs(design, ics, ["bench"], linear, None)}
    longest = max(bounds.values())
    return {c: bounds.get(c, longest) for c in controllers}


def _edges(design) -> tuple[tuple[int, int], ...]:
    return tuple((int(i), int(j)) for i, j in np.asarray(design.edges, int).reshape(-1, 2))


def _usable(controllers, design, where: str, skipped: list[str], log) -> list[str]:
    """The controllers that can run on ``design``: a design gain it lacks is skipped (and said)."""
    missing = [c for c in controllers if split_governed(c)[0] in LINEAR_GAINS and split_governed(c)[0]
               not in design.gains]
    for c in missing:
        note = (f"{where}: {c} skipped — the design has no {c} gain (gains: {', '.join(design.gains)}; "
                "decentralised is designed only with a structure)")
        skipped.append(note)
        log(note)
    return [c for c in controllers if c not in missing]


def plan_bench(scenarios: list[Scenario], controllers: list[str], ics: list[int] | None, mc: SweepSpec | None,
               out: Path, designs: _Designs, max_duration: float | None, log, *, network: SweepSpec | None = None,
               network_ends: bool = False) -> BenchPlan:
    """Every run of the bench (see the module docstring), designs obtained before it returns; ``ics`` None: every
    initial condition of each scenario's design; ``network``: the separate-bases block's grid file (None: no such
    block), its points :func:`list_axis_points` (``network_ends``: the quick size's)."""
    runs: list[PlannedRun] = []
    labels: list[tuple[str, str, str]] = []
    controller_labels: list[str] = []
    skipped: list[str] = []
    folders = name_controller_folders(controllers)  # a file target's name holds a path: not a folder name

    def add(block: str, base: str, scene: str, scenario: Scenario, design_path: str, digest: str, edges, gain: str,
            ic: int, seed: int, duration: float, point: int = 0, values: dict | None = None,
            fixed: dict | None = None) -> None:
        """One run; ``values``: the Monte Carlo point's draws (the table's axis columns), ``fixed`` its file's
        fixed overrides (both applied to the scenario)."""
        tag = f"_p{point:04d}" if block in ("mc", "net") else ""
        name = f"{block}_{base}_{scene}_{folders[gain]}{tag}_ic{ic}_s{seed}"
        merged = {**(fixed or {}), **(values or {})}
        own, governed = split_governed(gain)
        if governed:
            merged.update(govern_overrides(merged))
        elif own in BUILT_IN and BUILT_IN[own].reads_limits:
            merged.update(tell_limits(merged))
        overrides = tuple(merged.items())
        task = RunTask(name=name, folder=str(out / "runs" / name), scenario=scenario, design_path=design_path,
                       design_hash=digest, gain=own, ic=ic, seed=seed, duration=duration, overrides=overrides)
        runs.append(PlannedRun(task, point, dict(values or {}), scenario.name, edges))
        labels.append((block, base, scene))
        controller_labels.append(gain)

    from experiments.paper import list_scenes

    for scenario in scenarios:
        design_path, digest, design = designs.obtain(scenario)
        n_ics = design.x0.shape[0]
        if ics is not None and any(i >= n_ics for i in ics):
            raise ConfigError(f"--ics: {ics} out of range; {scenario.name} has {n_ics} initial conditions, "
                              f"0..{n_ics - 1}")
        scenario_ics = list(range(n_ics)) if ics is None else ics
        usable = _usable(controllers, design, scenario.name, skipped, log)
        bounds = bound_durations(design, usable, scenario_ics, max_duration)
        for scene, scene_scenario in list_scenes(scenario).items():
            for gain in usable:
                for ic in scenario_ics:
                    add("ideal", scenario.name, scene, scene_scenario, design_path, digest, _edges(design), gain,
                        ic, scene_scenario.run.seed, bounds[gain])
    mc_name = None
    samples = 0
    if mc is not None and mc.samples:
        base = mc.scenarios[0]
        mc_name, samples = base.name, mc.samples
        scene = base.team.obj.kind if base.team.obj is not None else "free"
        fixed = dict(mc.overrides)
        for k, point in enumerate(iterate_points(mc)):
            values = {**fixed, **point}
            scenario = apply_overrides(base, values)
            design_path, digest, design = designs.obtain(scenario, mc.preset)
            if k == 0:
                usable = _usable(controllers, design, f"{base.name} (Monte Carlo)", skipped, log)
                bounds = bound_durations(design, usable, list(mc.ics), max_duration)
            for gain in usable:
                for ic in mc.ics:
                    for seed in mc.seeds or (base.run.seed,):
                        add("mc", base.name, scene, base, design_path, digest, _edges(design), gain, ic, seed,
                            bounds[gain], k, point, fixed)
    net_names: list[str] = []
    if network is not None:
        fixed = dict(network.overrides)
        points = list_axis_points(network, network_ends)
        for base in network.scenarios[:1] if network_ends else network.scenarios:
            net_names.append(base.name)
            scene = base.team.obj.kind if base.team.obj is not None else "free"
            for k, point in enumerate(points):
                scenario = apply_overrides(base, {**fixed, **point})
                design_path, digest, design = designs.obtain(scenario, network.preset)
                if k == 0:
                    usable = _usable(controllers, design, f"{base.name} (network)", skipped, log)
                    bounds = bound_durations(design, usable, list(network.ics),
                                             max_duration if max_duration is not None else network.duration)
                for gain in usable:
                    for ic in network.ics:
                        for seed in network.seeds or (base.run.seed,):
                            add("net", base.name, scene, base, design_path, digest, _edges(design), gain, ic, seed,
                                bounds[gain], k, point, fixed)
    return BenchPlan(tuple(runs), tuple(labels), tuple(skipped), tuple(controllers),
                     tuple(s.name for s in scenarios), mc_name, samples, tuple(controller_labels), tuple(net_names))


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="coopsim bench", description=describe(__doc__),
                                epilog="Sizes, columns and how to read the leaderboard: docs/bench.md.")
    p.add_argument("--quick", action="store_true",
                   help="the quick size: paper_bar and three_arm_plate, IC 0, 8 Monte Carlo samples, 30 s bound "
                        "(< 10 min on 2 cores); into results/bench/quick")
    p.add_argument("--out", type=Path, help="output directory (default results/bench, results/bench/quick)")
    p.add_argument("--scenarios", nargs="+", metavar="NAME",
                   help="scenarios (built-in names or .toml files; default every built-in with an object)")
    p.add_argument("--controllers", nargs="+", metavar="NAME",
                   help=f"controllers (built-in names or file.py:Class; default {' '.join(BUILT_IN)})")
    p.add_argument("--ics", type=non_negative_int, nargs="+", metavar="I",
                   help="initial conditions of the ideal runs (default all five)")
    p.add_argument("--samples", type=non_negative_int,
                   help="Monte Carlo samples per controller (default the --mc file's; 0: no Monte Carlo)")
    p.add_argument("--mc", default=MC_FILE,
                   help="the sweep file whose imperfections the Monte Carlo draws, a path or a shipped sweep's name "
                        "(default robustness: sweeps/robustness.toml)")
    p.add_argument("--network", default=NETWORK_FILE,
                   help="the separate-bases block's grid sweep file, a path or a shipped sweep's name (default "
                        "challenge: sweeps/challenge.toml, its axes one at a time through the reference); none: "
                        "no such block")
    p.add_argument("--max-duration", type=positive_float, metavar="S",
                   help="bound every run by S seconds (default: the paper's rule, see above)")
    p.add_argument("--preset", default=None, help="design preset (default each scenario's own)")
    p.add_argument("--design-cache", type=Path, default=None,
                   help="the design cache (default $COOPSIM_DESIGN_CACHE, else results/designs, else the user's "
                        "cache folder where that is not writable; shared with coopsim design/simulate/sweep)")
    p.add_argument("--dry-run", action="store_true",
                   help="plan (designs included), say the runs and their total bound, and exit")
    p.add_argument("--max-runs", type=positive_int, default=10_000,
                   help="refuse a plan of more runs than this (default 10,000)")
    add_executor_arguments(p)
    return p


def _resolve(args) -> None:
    """Fill the sizes ``--quick`` or the defaults give, where no flag did."""
    defaults = QUICK if args.quick else {"scenarios": list_default_scenarios(), "ics": None, "samples": None,
                                         "max_duration": None}
    for key, value in defaults.items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    if args.controllers is None:
        args.controllers = list(BUILT_IN)
    if args.out is None:
        args.out = Path("results") / "bench" / ("quick" if args.quick else "")


def _check_names(args) -> tuple[list[Scenario], SweepSpec | None]:
    """The scenarios and the Monte Carlo spec; ConfigError naming an unknown scenario or controller."""
    for name in args.controllers:
        own, governed = split_governed(name)
        if governed and own not in LINEAR_GAINS:
            raise ConfigError(f"--controllers {name}: only a design's linear gain runs under the governor "
                              f"({', '.join(g + GOVERNED for g in LINEAR_GAINS)})")
        if own not in LINEAR_GAINS:
            load_controller(own)  # raises naming it and listing the built-ins
    if len(set(args.controllers)) != len(args.controllers):
        raise ConfigError(f"--controllers: expected distinct names; received {args.controllers}")
    scenarios = []
    for name in dict.fromkeys(args.scenarios):
        scenario = load_scenario(FREE_SCENES.get(name, name))  # raises naming it and listing the built-ins
        scenarios.append(scenario)
    mc = None
    if args.samples != 0:
        mc = read_sweep(args.mc)
        samples = mc.samples if args.samples is None else args.samples
        if samples and not any(a.is_random for a in mc.axes):
            raise ConfigError(f"--mc {args.mc}: the file has no random axis to draw samples of")
        mc = dataclasses.replace(mc, samples=samples)
    network = None if args.network == "none" else read_sweep(args.network)
    if network is not None:
        list_axis_points(network)  # grid axes only: refused here, naming the file, before any design
    return scenarios, mc, network


def _log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    _resolve(args)
    t0 = time.perf_counter()
    try:
        scenarios, mc, network = _check_names(args)
        if args.out.exists() and not args.out.is_dir():
            raise ConfigError(f"--out {str(args.out)!r} is a file; expected a directory")
        choice = executor_choice_from_args(args)
        check_scheduler_reachable(choice)
        command = "coopsim bench " + " ".join(sys.argv[2:] if argv is None else argv)
        with hold_output_lock(args.out, command, _log):
            return _plan_and_run(args, scenarios, mc, network, choice, t0)
    except CoopsimError as exc:
        print(f"coopsim bench: {exc}", file=sys.stderr)
        return 2


def _plan_and_run(args, scenarios, mc, network, choice, t0: float) -> int:
    from experiments.bench_report import draw_leaderboard_figure, format_leaderboard_md
    from experiments.design import design_cache_dir
    from experiments.sweep_report import collect_rows, write_results_parquet
    from experiments.threads import limit_blas_threads

    limit_blas_threads(1)
    out = args.out
    designs = _Designs(args.preset, args.design_cache or design_cache_dir(), _log)
    plan = plan_bench(scenarios, list(args.controllers), args.ics, mc, out, designs, args.max_duration, _log,
                      network=network, network_ends=args.quick)
    total = sum(p.task.duration for p in plan.runs)
    n_mc = sum(label[0] == "mc" for label in plan.labels)
    n_net = sum(label[0] == "net" for label in plan.labels)
    _log(f"{len(plan.runs):,} runs ({len(plan.runs) - n_mc - n_net} ideal, {n_mc} Monte Carlo, {n_net} on separate "
         f"bases over the network), at most {total:,.0f} s simulated in all")
    if len(plan.runs) > args.max_runs:
        raise ConfigError(f"the plan has {len(plan.runs):,} runs, more than --max-runs {args.max_runs:,}")
    if args.dry_run:
        return 0
    write_json_atomic(out / "bench.json", {
        "scenarios": list(plan.scenarios), "controllers": list(plan.controllers), "ics": args.ics or "all",
        "mc_file": str(find_sweep_file(args.mc)), "mc_scenario": plan.mc_scenario, "samples": plan.samples,
        "network_file": None if network is None else str(find_sweep_file(args.network)),
        "network_scenarios": list(plan.network_scenarios),
        "max_duration": args.max_duration, "skipped": list(plan.skipped), "runs": len(plan.runs)})
    try:
        batch = run_batch([p.task for p in plan.runs], choice, _log)
    except BatchInterrupted as exc:
        _log(describe_interrupted_batch(exc, len(plan.runs), out / "runs"))
        return exc.exit_status
    except BatchDiskFull as exc:
        print(f"coopsim bench: {exc}", file=sys.stderr)
        return 1
    rows = collect_rows(plan.runs, batch.rows)
    for row, (block, base, scene), label in zip(rows, plan.labels, plan.controller_labels, strict=True):
        row.update(block=block, bench_scenario=base, scene=scene, controller=label)
    write_results_parquet(out / "results.parquet", rows)
    wall = time.perf_counter() - t0
    write_text_atomic(out / "leaderboard.md", format_leaderboard_md(plan, rows, wall, len(batch.skipped),
                                                                     " ".join(sys.argv[1:])))
    draw_leaderboard_figure(out / "leaderboard.png", rows)
    failed = [r for r in rows if r["status"] == "failed"]
    _log(f"wrote {out / 'results.parquet'}, {out / 'leaderboard.md'} and {out / 'leaderboard.png'}: {len(rows)} "
         f"runs ({len(batch.skipped)} reused), {len(failed)} raised; {wall:.0f} s in all")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

__all__ = ["BenchPlan", "bound_durations", "list_default_scenarios", "main", "plan_bench"]
