"""coopsim sweep: parameter grids and Monte Carlo samples over scenarios, on the batch runner.

    coopsim sweep SWEEP.toml [--out DIR] [--jobs N | --dask-local | --scheduler ADDRESS] [--rrd] [--max-runs N]

A sweep file names a base scenario (or several), fixed overrides, and axes — grid values or random samples of any
scenario field by its dotted path (``coopsim sweep --fields`` lists them) — crossed with gains × initial conditions
× seeds::

    scenario = "paper_free"        # a built-in, a scenario .toml (relative to this file), or a list of them
    preset = "fast"                # design preset (default: the scenario's)
    gains = ["relaxed", "lqr"]     # or controllers = [...]: design gains, built-in controllers ("lqr_force",
                                   # "rigid", ...) or "file.py:Class" — the same axis under either name
    ics = [0]                      # initial conditions (default [0])
    seeds = [0]                    # run seeds (default: the scenario's run.seed)
    duration = 20.0                # each run's bound [s] (runs stop once settled)
    record_rrd = false             # rerun recordings (off by default: a run's .rrd is ~10 MB a minute)

    [overrides]                    # fixed, for every run
    "run.platform_gain" = 8.0

    [[axes]]                       # a grid axis
    path = "design.q_bar"
    values = [10.0, 100.0, 1000.0, 10000.0, 100000.0]

    [[axes]]                       # a random axis: uniform (low, high) | normal (mean, std) | log-uniform (low, high)
    path = "object.mass"
    distribution = "uniform"
    low = 1.5
    high = 2.5

    [random]                       # random axes are drawn jointly, `samples` points, from one seeded Generator
    samples = 50
    seed = 1

Runs = scenarios × grid points × samples × gains × ICs × seeds. That number is said first, before anything is
planned; a plan of more than ``--max-runs`` (default :data:`DEFAULT_MAX_RUNS`) runs is refused (exit 2) unless
``--max-runs`` is raised to it — a run takes seconds to minutes, so such a plan is days of work on a few cores.
Planning (each point's scenario validated, its design found) logs its progress every few seconds. The design is
cached per design-relevant hash (``hash_config`` of the scenario's DesignConfig, in ``results/designs/<hash>``): a
sweep over the object's mass designs once, a q̄ sweep once per value; designs are made in this process before the
runs are submitted. One command at a time writes into DIR (``DIR/.coopsim.lock``, :mod:`experiments.output_lock`):
a second one refuses, naming the process that holds it. ``--scheduler`` is checked before any design.

Writes into DIR (default ``results/sweeps/<file stem>``): ``results.parquet`` (one row per run: its parameters,
every scalar summary metric, status, wall time), ``summary.md`` (per scenario, controller and axis value: mean,
5/50/95th percentiles, success rate; failed runs listed), figures (``axis_<path>.png``: each metric against each
axis; ``distributions.png`` for random samples), ``sweep.json`` (the plan) and ``runs/<run>/`` (run.npz,
summary.json, manifest.json). A second call skips the complete runs (a run whose files do not match their manifest's checksums
is run again). Exit status: 0 done — runs stopped abnormally by a safety check are results (``status = "abnormal"``,
counted apart on the progress line), as in ``coopsim bench``; 1 a run could not run (it raised, or its worker
died), or the disk is full (the sweep stops at the first run or report it cannot write: "disk full while writing
<path>: stopped after N of M runs; the N runs kept are complete"); 2 bad sweep file or arguments; 130 interrupted
(finished runs kept), 143 stopped by SIGTERM (the same).
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import math
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from controller.registry import LINEAR_GAINS, load_controller
from coopsim.atomic import write_json_atomic, write_text_atomic
from coopsim.checks import freeze, read_table, read_toml_file
from coopsim.errors import ConfigError, CoopsimError
from coopsim.resources import describe_builtins, find_sweep_file
from coopsim.scenario import Scenario, apply_overrides, list_scenario_fields, load_scenario
from experiments.arguments import describe, name_controller_folders, positive_int
from experiments.output_lock import hold_output_lock
from experiments.runner import (
    BatchDiskFull,
    BatchInterrupted,
    RunTask,
    add_executor_arguments,
    check_scheduler_reachable,
    count_kept_runs,
    describe_disk_full,
    describe_interrupted_batch,
    executor_choice_from_args,
    find_disk_full,
    run_batch,
)

DISTRIBUTIONS = {"uniform": ("low", "high"), "normal": ("mean", "std"), "log-uniform": ("low", "high")}
_TOP_KEYS = ("name", "scenario", "preset", "gains", "controllers", "ics", "seeds", "duration", "record_rrd", "overrides", "axes",
             "random", "description")
_AXIS_KEYS = ("path", "values", "distribution", "low", "high", "mean", "std")
DEFAULT_MAX_RUNS = 10_000
"""The largest plan run without a ``--max-runs`` that allows it (10⁴ runs of ~10 s are ~14 h on 2 cores)."""
PLAN_PROGRESS_SECONDS = 5.0
"""How often planning says how far it is [s]."""
RUN_ONLY_FIELDS = ("run.", "imperfections.", "impedance.", "object.mass", "object.radius", "name", "description")
"""Scenario fields (prefixes) that ``Scenario.design_config`` does not read: points that differ only in these share
one design problem, so planning builds it once (``tests/test_batch_faults.py`` checks that each leaves the design's
hash unchanged)."""


@dataclass(frozen=True)
class Axis:
    """One swept field: ``path`` (dotted), and either grid ``values`` or a random ``distribution`` with its
    ``params`` (uniform: low, high; normal: mean, std; log-uniform: low, high)."""

    path: str
    values: tuple | None = None
    distribution: str | None = None
    params: tuple[float, ...] = ()

    @property
    def is_random(self) -> bool:
        return self.distribution is not None

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        a, b = self.params
        if self.distribution == "uniform":
            return rng.uniform(a, b, n)
        if self.distribution == "normal":
            return rng.normal(a, b, n)
        return np.exp(rng.uniform(math.log(a), math.log(b), n))

    @property
    def log_scale(self) -> bool:
        """Plot on a log axis: log-uniform, or positive grid values spanning at least two decades."""
        if self.distribution == "log-uniform":
            return True
        nums = [v for v in (self.values or ()) if isinstance(v, int | float) and not isinstance(v, bool)]
        return bool(nums) and len(nums) == len(self.values) and min(nums) > 0 and max(nums) / min(nums) >= 100


@dataclass(frozen=True)
class SweepSpec:
    """A sweep file's content, validated (see the module docstring)."""

    name: str
    scenarios: tuple[Scenario, ...]
    preset: str | None
    gains: tuple[str, ...]
    ics: tuple[int, ...]
    seeds: tuple[int, ...] | None
    duration: float | None
    record_rrd: bool
    overrides: tuple[tuple[str, Any], ...]
    axes: tuple[Axis, ...]
    samples: int
    sample_seed: int
    description: str = ""


def _fail(where: str, expected: str, received) -> ConfigError:
    return ConfigError(f"{where}: expected {expected}; received {received!r}")


def _check_path(path, where: str) -> str:
    valid = list_scenario_fields()
    if not isinstance(path, str) or path not in valid:
        raise ConfigError(f"{where}: unknown scenario field {path!r}; valid fields: {', '.join(valid)}")
    return path



def _parse_axis(raw, k: int) -> Axis:
    where = f"axes[{k}]"
    raw = read_table(raw, _AXIS_KEYS, where, expected="a table with path and values, or path and distribution")
    path = _check_path(raw.get("path"), f"{where}.path")
    where = f"axes[{k}] ({path})"
    has_values, has_dist = "values" in raw, "distribution" in raw
    if has_values and has_dist:
        raise ConfigError(f"{where}: an axis has either grid values or a distribution, not both; received values "
                          f"{raw['values']!r} and distribution {raw['distribution']!r}")
    if has_values:
        values = raw["values"]
        if not isinstance(values, list) or not values:
            raise _fail(f"{where}.values", "a non-empty list", values)
        read_table(raw, ("path", "values"), where, note="for grid values (low, high, mean and std belong to a "
                                                        "distribution)")
        return Axis(path, values=tuple(freeze(v) for v in values))
    if not has_dist:
        raise ConfigError(f"{where}: expected grid `values` or a `distribution` ({', '.join(DISTRIBUTIONS)})")
    dist = raw["distribution"]
    if dist not in DISTRIBUTIONS:
        raise ConfigError(f"{where}.distribution: unknown distribution {dist!r}; options: "
                          f"{', '.join(DISTRIBUTIONS)}")
    names = DISTRIBUTIONS[dist]
    extra = sorted(set(raw) - {"path", "distribution", *names})
    if extra or any(n not in raw for n in names):
        raise ConfigError(f"{where}: a {dist} distribution takes {' and '.join(names)}; received "
                          f"{', '.join(sorted(set(raw) - {'path', 'distribution'})) or 'none'}")
    params = []
    for n in names:
        v = raw[n]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise _fail(f"{where}.{n}", "a finite number", v)
        params.append(float(v))
    a, b = params
    if (dist != "normal" and not a < b) or (dist == "normal" and b <= 0) or (dist == "log-uniform" and a <= 0):
        raise ConfigError(f"{where}: expected {'std > 0' if dist == 'normal' else '0 < low < high' if dist == 'log-uniform' else 'low < high'}; "
                          f"received {dict(zip(names, params, strict=True))}")
    return Axis(path, distribution=dist, params=tuple(params))


def _int_list(values, where: str) -> tuple[int, ...]:
    if not isinstance(values, list) or not values or any(
            isinstance(v, bool) or not isinstance(v, int) or v < 0 for v in values):
        raise _fail(where, "a non-empty list of integers >= 0", values)
    if len(set(values)) != len(values):
        raise _fail(where, "no repeated values", values)
    return tuple(values)


def read_sweep(path: str | Path) -> SweepSpec:
    """A sweep file (an existing path, or a shipped sweep's name: ``qbar``, ``robustness.toml``), validated;
    ConfigError naming the key that is wrong, or listing the shipped sweeps."""
    path = find_sweep_file(path)
    raw = read_toml_file(path, "sweep file")  # the one TOML reader (scenarios and configs use it too)
    try:
        return build_sweep(raw, path.stem, base_dir=path.parent)
    except ConfigError as exc:
        raise ConfigError(f"sweep file {str(path)!r}: {exc}") from exc


def build_sweep(raw: dict, default_name: str = "sweep", base_dir: Path = Path(".")) -> SweepSpec:
    """A :class:`SweepSpec` from a TOML-shaped mapping (see the module docstring)."""
    raw = read_table(raw, _TOP_KEYS, "")  # read_sweep names the file
    names = raw.get("scenario", "paper_bar")
    names = [names] if isinstance(names, str) else names
    if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
        raise _fail("scenario", "a scenario name or .toml path, or a list of them", raw.get("scenario"))
    scenarios = tuple(load_scenario(n if not n.endswith(".toml") else base_dir / n) for n in names)
    if len({s.name for s in scenarios}) != len(scenarios):
        raise _fail("scenario", "scenarios with distinct names", names)
    if "gains" in raw and "controllers" in raw:
        raise _fail("controllers", "either gains or controllers (the same axis), not both", raw["controllers"])
    key = "controllers" if "controllers" in raw else "gains"
    gains = raw.get(key, ["relaxed", "lqr"])
    if not isinstance(gains, list) or not gains or not all(isinstance(g, str) for g in gains) \
            or len(set(gains)) != len(gains):
        raise _fail(key, "a non-empty list of distinct controller names (design gains, built-in controllers or "
                    "'file.py:Class')", gains)
    for g in gains:  # a design gain is checked against the design when it is made; others must load now
        if g not in LINEAR_GAINS:
            try:
                load_controller(g)
            except ConfigError as exc:
                raise ConfigError(f"sweep {key}: {exc}") from exc
    overrides = raw.get("overrides", {})
    if not isinstance(overrides, dict):
        raise _fail("overrides", "a table of dotted paths", overrides)
    for key in overrides:
        _check_path(key, f"overrides.{key}")
    axes_raw = raw.get("axes", [])
    if not isinstance(axes_raw, list):
        raise _fail("axes", "an array of tables ([[axes]])", axes_raw)
    axes = tuple(_parse_axis(a, k) for k, a in enumerate(axes_raw))
    paths = [a.path for a in axes] + list(overrides)
    if len(set(paths)) != len(paths):
        raise _fail("axes", "each field swept or overridden once", paths)
    random = read_table(raw.get("random", {}), ("samples", "seed"), "random", expected="a table with samples and seed")
    samples, sample_seed = random.get("samples", 0), random.get("seed", 0)
    for name, v in (("random.samples", samples), ("random.seed", sample_seed)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise _fail(name, "an integer >= 0", v)
    if any(a.is_random for a in axes) and samples < 1:
        raise ConfigError("random.samples: random axes need samples >= 1 (in a [random] table); received "
                          f"{samples}")
    if samples and not any(a.is_random for a in axes):
        raise ConfigError(f"random.samples = {samples} but no axis has a distribution")
    duration = raw.get("duration")
    if duration is not None and (isinstance(duration, bool) or not isinstance(duration, int | float)
                                 or not math.isfinite(duration) or duration <= 0):
        raise _fail("duration", "a finite number of seconds > 0", duration)
    record = raw.get("record_rrd", False)
    if not isinstance(record, bool):
        raise _fail("record_rrd", "true or false", record)
    preset_name = raw.get("preset")
    if preset_name is not None and not isinstance(preset_name, str):
        raise _fail("preset", "a preset name", preset_name)
    return SweepSpec(
        name=str(raw.get("name", default_name)), scenarios=scenarios, preset=preset_name, gains=tuple(gains),
        ics=_int_list(raw.get("ics", [0]), "ics"),
        seeds=_int_list(raw["seeds"], "seeds") if "seeds" in raw else None,
        duration=None if duration is None else float(duration), record_rrd=record,
        overrides=tuple((k, freeze(v)) for k, v in overrides.items()), axes=axes, samples=samples,
        sample_seed=sample_seed, description=str(raw.get("description", "")))


def iterate_points(spec: SweepSpec) -> Iterator[dict[str, Any]]:
    """The sweep's points, one at a time: each a mapping dotted path → value (grid product × random samples, in
    file order). The random samples are drawn at once (``samples`` × random axes numbers); the grid is not
    expanded."""
    grid = [a for a in spec.axes if not a.is_random]
    randoms = [a for a in spec.axes if a.is_random]
    rng = np.random.default_rng(spec.sample_seed)
    draws = [a.draw(rng, spec.samples) for a in randoms]
    samples = [{a.path: float(d[i]) for a, d in zip(randoms, draws, strict=True)} for i in range(spec.samples)] \
        if randoms else [{}]
    for combo in itertools.product(*(a.values for a in grid)):
        base = {a.path: v for a, v in zip(grid, combo, strict=True)}
        for sample in samples:
            yield {**base, **sample}


def plan_points(spec: SweepSpec) -> list[dict[str, Any]]:
    """:func:`iterate_points` as a list."""
    return list(iterate_points(spec))


@dataclass(frozen=True)
class PlanSize:
    """How many runs a sweep plans, and of what: ``runs`` = scenarios × points × gains × ics × seeds, points = grid
    points × samples."""

    scenarios: int
    points: int
    gains: int
    ics: int
    seeds: int

    @property
    def runs(self) -> int:
        return self.scenarios * self.points * self.gains * self.ics * self.seeds

    def describe(self) -> str:
        return (f"{self.runs:,} runs = {self.scenarios} scenario(s) × {self.points:,} point(s) × {self.gains} "
                f"gain(s) × {self.ics} IC(s) × {self.seeds} seed(s)")


def count_runs(spec: SweepSpec) -> PlanSize:
    """The plan's size from the sweep file alone, without planning (instant for any size)."""
    points = math.prod(len(a.values) for a in spec.axes if not a.is_random)
    if any(a.is_random for a in spec.axes):
        points *= spec.samples
    return PlanSize(len(spec.scenarios), points, len(spec.gains), len(spec.ics), len(spec.seeds or (0,)))


def check_plan_size(size: PlanSize, max_runs: int) -> None:
    """ConfigError if the plan has more than ``max_runs`` runs, saying how to allow it."""
    if size.runs > max_runs:
        raise ConfigError(f"the plan has {size.describe()}, more than --max-runs {max_runs:,}; give --max-runs "
                          f"{size.runs} to run it, or sweep fewer values")


def _design_key(overrides: dict[str, Any]) -> tuple:
    """The overrides that may change the design problem (every one but :data:`RUN_ONLY_FIELDS`)."""
    return tuple((k, repr(v)) for k, v in overrides.items() if not k.startswith(RUN_ONLY_FIELDS))


@dataclass(frozen=True)
class PlannedRun:
    """A task and what the results table says of it: its point's index and values, its scenario, and the rigid
    edges (robot pairs, 0-based) in the order of the run's ``*_per_edge`` values."""

    task: RunTask
    point: int
    values: dict[str, Any]
    scenario: str
    edges: tuple[tuple[int, int], ...] = ()


def plan_runs(spec: SweepSpec, out: Path, design_cache: Path, log=lambda _m: None) -> list[PlannedRun]:
    """Every run of the sweep, with the designs obtained (cached per design-relevant hash) before it returns;
    progress in ``log`` every :data:`PLAN_PROGRESS_SECONDS`."""
    from controller.config import hash_config
    from experiments.design import find_cached_design_dir, obtain_design

    designs: dict[str, tuple[str, Any]] = {}
    digests: dict[tuple, str] = {}  # (scenario, design-relevant overrides) -> design hash
    planned = []
    fixed = dict(spec.overrides)
    size = count_runs(spec)
    folders = name_controller_folders(list(spec.gains))  # a file controller's path is no part of a folder name
    t0 = last = time.perf_counter()
    for s_index, base in enumerate(spec.scenarios):
        for p_index, point in enumerate(iterate_points(spec)):
            if time.perf_counter() - last > PLAN_PROGRESS_SECONDS:
                last = time.perf_counter()
                log(f"planning: {s_index * size.points + p_index:,} of {size.scenarios * size.points:,} points, "
                    f"{len(planned):,} runs, {len(designs)} design(s), {last - t0:.0f} s")
            overrides = {**fixed, **point}
            try:
                scenario = apply_overrides(base, overrides) if overrides else base
            except (ConfigError, TypeError) as exc:
                raise ConfigError(f"point {p_index} ({_describe_point(point)}): {exc}") from exc
            key = (s_index, _design_key(overrides))
            digest = digests.get(key)
            if digest is None:
                config = scenario.design_config(spec.preset)
                digest = digests[key] = hash_config(config)
                if digest not in designs:
                    directory = find_cached_design_dir(config, design_cache)
                    design, _ = obtain_design(config, directory, log)
                    designs[digest] = (str(directory / "design.npz"), design)
            design_path, design = designs[digest]
            bad = [g for g in spec.gains if g in LINEAR_GAINS and g not in design.gains]
            if bad:
                raise ConfigError(f"gains: {bad} not in the design; it has {', '.join(design.gains)}")
            n_ics = design.x0.shape[0]
            if any(i >= n_ics for i in spec.ics):
                raise ConfigError(f"ics: {list(spec.ics)} out of range; {scenario.name} has {n_ics} initial "
                                  f"conditions, 0..{n_ics - 1}")
            duration = spec.duration if spec.duration is not None else scenario.run.duration
            edges = tuple((int(i), int(j)) for i, j in np.asarray(design.edges, int).reshape(-1, 2))
            point_tag = hashlib.sha256(repr(sorted(point.items())).encode()).hexdigest()[:6]
            prefix = f"{base.name}_" if len(spec.scenarios) > 1 else ""
            for gain, ic, seed in itertools.product(spec.gains, spec.ics, spec.seeds or (scenario.run.seed,)):
                name = f"{prefix}p{p_index:04d}-{point_tag}_{folders[gain]}_ic{ic}_s{seed}"
                task = RunTask(name=name, folder=str(out / "runs" / name), scenario=base, design_path=design_path,
                               design_hash=digest, gain=gain, ic=ic, seed=seed, duration=duration,
                               overrides=tuple(overrides.items()),
                               rrd_path=str(out / "runs" / name / "run.rrd") if spec.record_rrd else None)
                planned.append(PlannedRun(task, p_index, point, base.name, edges))
        log(f"{base.name}: {len(designs)} design(s) so far for {size.points:,} point(s)")
    log(f"planned {len(planned):,} runs in {time.perf_counter() - t0:.1f} s")
    return planned


def _describe_point(point: dict) -> str:
    return ", ".join(f"{k} = {v!r}" for k, v in point.items()) or "the base scenario"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="coopsim sweep", description=describe(__doc__))
    p.add_argument("sweep", type=Path, nargs="?",
                   help="the sweep file (.toml), or a shipped sweep's name (qbar, robustness; `coopsim scenarios` "
                        "shows where they are)")
    p.add_argument("--out", type=Path, help="output directory (default results/sweeps/<file stem>)")
    p.add_argument("--design-cache", type=Path, default=None,
                   help="the design cache (default results/designs, shared with coopsim design/simulate)")
    p.add_argument("--rrd", action="store_true", help="write a rerun recording per run (overrides record_rrd)")
    p.add_argument("--fields", action="store_true", help="list the scenario fields an axis can sweep, and exit")
    p.add_argument("--max-runs", type=positive_int, default=DEFAULT_MAX_RUNS,
                   help=f"refuse a plan of more runs than this (default {DEFAULT_MAX_RUNS:,})")
    add_executor_arguments(p)
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.fields:
        print("\n".join(list_scenario_fields()))
        return 0

    def log(msg: str) -> None:
        print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    try:
        if args.sweep is None:
            raise ConfigError("expected a sweep file (SWEEP.toml) or a shipped sweep's name; received none; "
                              f"shipped sweeps: {describe_builtins('sweep')}")
        spec = read_sweep(args.sweep)
        if args.rrd:
            spec = SweepSpec(**{**spec.__dict__, "record_rrd": True})
        size = count_runs(spec)
        log(f"{spec.name}: {size.describe()}")
        check_plan_size(size, args.max_runs)
        choice = executor_choice_from_args(args)
        out = args.out or Path("results") / "sweeps" / args.sweep.stem
        if out.exists() and not out.is_dir():
            raise ConfigError(f"--out {str(out)!r} is a file; expected a directory")
        check_scheduler_reachable(choice)
        with hold_output_lock(out, "coopsim sweep " + " ".join(sys.argv[2:] if argv is None else argv), log):
            return _plan_and_run(args, spec, choice, out, log, t0)
    except CoopsimError as exc:
        print(f"coopsim sweep: {exc}", file=sys.stderr)
        return 2


def _plan_and_run(args, spec: SweepSpec, choice, out: Path, log, t0: float) -> int:
    """Plan (designs included), run, and write the outputs; main's body while it holds ``out``'s lock."""
    from experiments.design import DESIGN_CACHE
    from experiments.sweep_report import (
        collect_rows,
        draw_sweep_figures,
        format_sweep_md,
        write_results_parquet,
    )
    from experiments.threads import limit_blas_threads

    limit_blas_threads(1)
    planned = plan_runs(spec, out, args.design_cache or DESIGN_CACHE, log)  # a ConfigError: main exits 2
    writing: Path | None = out / "sweep.json"
    kept = 0
    try:
        write_json_atomic(writing, {
            "name": spec.name, "file": str(find_sweep_file(args.sweep)), "scenarios": [s.name for s in spec.scenarios],
            "gains": list(spec.gains), "ics": list(spec.ics), "axes": [a.__dict__ for a in spec.axes],
            "samples": spec.samples, "sample_seed": spec.sample_seed, "runs": len(planned)})
        writing = None  # the runs: each writes its own folder (a full disk there is BatchDiskFull)
        try:
            batch = run_batch([p.task for p in planned], choice, log)
        except BatchInterrupted as exc:
            log(describe_interrupted_batch(exc, len(planned), out / "runs"))
            return exc.exit_status
        except BatchDiskFull as exc:
            print(f"coopsim sweep: {exc}", file=sys.stderr)
            return 1
        kept = count_kept_runs(batch.rows)
        rows = collect_rows(planned, batch.rows)
        writing = out / "results.parquet"
        write_results_parquet(writing, rows)
        writing = out / "summary.md"
        write_text_atomic(writing, format_sweep_md(spec, rows, time.perf_counter() - t0, len(batch.skipped)))
        writing = None  # the figures: the error names the file (sweep_report._save)
        figures = draw_sweep_figures(out, spec, rows)
    except OSError as exc:
        full = find_disk_full(exc)
        where = writing or exc.filename or out
        if full is not None:
            print(f"coopsim sweep: {describe_disk_full(where, kept, len(planned), full)}", file=sys.stderr)
        else:
            print(f"coopsim sweep: cannot write {where}: {type(exc).__name__}: {exc}; {kept} of {len(planned)} "
                  "runs are complete and kept", file=sys.stderr)
        return 1
    failed = [r for r in rows if r["status"] == "failed"]
    abnormal = [r for r in rows if r["status"] == "abnormal"]
    log(f"wrote {out / 'results.parquet'}, {out / 'summary.md'} and {len(figures)} figures: {len(rows)} runs "
        f"({len(batch.skipped)} reused), {len(abnormal)} stopped abnormally, {len(failed)} failed; "
        f"{time.perf_counter() - t0:.0f} s in all")
    if failed:
        log(f"{len(failed)} run(s) could not run (listed in summary.md): exit status 1")
    return 1 if failed else 0


def read_results(path: str | Path) -> list[dict]:
    """``results.parquet`` (a sweep's or a bench's) back as a list of rows (dicts), with today's column names: a
    table written before 2026-12-24 names the controller column ``gain``, read as ``controller``
    (:func:`sim.summary.normalise_summary`; a bench table's own ``scene`` column, free | the object's kind, stays)."""
    import pyarrow.parquet as pq

    from sim.summary import normalise_summary

    return [normalise_summary(row) for row in pq.read_table(path).to_pylist()]


if __name__ == "__main__":
    sys.exit(main())

__all__ = ["Axis", "PlanSize", "SweepSpec", "build_sweep", "check_plan_size", "count_runs", "iterate_points", "main",
           "plan_points", "plan_runs", "read_results", "read_sweep"]
