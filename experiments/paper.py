"""``coopsim paper``: the paper's Section IV experiment, end to end — or the same comparison for any scenario.

    coopsim paper [--scenario NAME|FILE.toml] [--preset paper|fast] [--out DIR] [--jobs N | --dask-local |
                  --scheduler ADDRESS]

1. Designs the relaxed gain and the LQR baseline for the preset (or reuses ``DIR/design/design.npz`` when the
   configuration hash stored in it matches).
2. Runs both gains × both scenes (the scenario without its object, ``free``, and with it, named by the object's kind:
   ``bar`` for the paper) × the five initial conditions in MuJoCo, in parallel processes,
   each until the team has settled at the goal or a maximum duration. The maximum is taken from the linear model:
   1.25 × its predicted time to within 1 cm of the goal (worst initial condition) + 10 s, so that both controllers
   have time to finish (≈135 s for the LQR, ≈270 s for the ``paper`` relaxed design; docs/presets.md).
3. Computes the linear-model prediction of each run on the run's own time grid.
4. Writes, atomically: ``summary.json`` and ``summary.md`` (per gain and scene, mean and worst over the initial
   conditions, the LQR/relaxed ratios and the linear-vs-physics path deviation), figures as PNG
   (``fig4_paths_<scene>.png``, ``fig5_axial_force.png``, ``distance_<scene>.png``), one ``<run>.rrd`` per run
   (replay: ``rerun DIR/<run>.rrd``) and each run's ``runs/<run>/run.npz`` and ``summary.json``.

The runs go through :mod:`experiments.runner` (a local process pool, or Dask): each run's folder is written as one
unit with a manifest, so a second call skips the runs already complete (same configuration hash) and redoes broken
ones; Ctrl-C stops within a few seconds, keeps the finished runs and exits 130 (the next call finishes the rest).
One command at a time writes into ``DIR`` (``DIR/.coopsim.lock``; a second one refuses, naming the holder), and
``--scheduler`` is checked before the design.
``DIR/manifest.json`` says what the summary is made of; outputs of an earlier call that it does not hold are listed
there as ``stale`` (stale figures are removed). Repeated ``--ics``/``--scenes``/``--gains`` values are merged; a bad
``--ics`` or ``--max-duration`` is refused before the design runs.

A run that fails is reported in the summary (its error and what it recorded) and does not stop the others.
Exit status: 0 done — a run stopped abnormally by a safety check is a result (listed in the summary); 1 a run could
not run (it raised, or its worker died), or the disk is full (the batch stops at the first run it cannot write);
2 bad arguments, or a finished run's file that cannot be read back (named; its run is then redone by the next
call); 130 interrupted (Ctrl-C), 143 stopped by SIGTERM (the finished runs kept, as on Ctrl-C).
The options ``--ics``, ``--scenes``, ``--gains`` and ``--max-duration`` shorten the experiment (the tests use them);
the defaults are the paper's experiment (scenario ``paper_bar``; output ``results/paper/<preset>``, or
``results/paper/<scenario>/<preset>`` for another scenario).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from controller.config import PRESETS, DesignConfig
from controller.io import Design, select_gain
from controller.linear import simulate_linear, time_to_goal
from coopsim.atomic import write_json_atomic, write_text_atomic
from coopsim.errors import ConfigError, CoopsimError
from coopsim.scenario import Scenario, load_scenario
from experiments import figures
from experiments.arguments import describe
from experiments.design import obtain_design as _obtain_design
from experiments.output_lock import hold_output_lock
from experiments.runner import (
    BatchDiskFull,
    BatchInterrupted,
    DamagedRunFile,
    RunTask,
    add_executor_arguments,
    check_scheduler_reachable,
    executor_choice_from_args,
    read_run_record,
    run_batch,
)
from experiments.threads import limit_blas_threads
from sim.loop import GAINS

#: metrics of a run's summary.json aggregated over the initial conditions: key -> (label, unit)
METRICS = {
    "max_formation_error": ("max formation error |d − d₀| along the rigid edges", "mm"),
    "max_desired_formation_error": ("max formation error of the desired positions ξ_d", "mm"),
    "peak_axial_force": ("peak |internal force| along the rigid edges", "N"),
    "rms_axial_force": ("RMS internal force along the rigid edges", "N"),
    "peak_axial_force_after_5s": ("peak |internal force| after t = 5 s", "N"),
    "final_goal_error": ("final goal error (worst robot)", "mm"),
    "time_to_goal": ("time to within 1 cm of the goal", "s"),
    "clip_count": ("torque clipping (joint-steps)", ""),
    "linear_deviation": ("max path deviation from the linear model", "mm"),
}
_SCALE = {"mm": 1000.0, "N": 1.0, "s": 1.0, "": 1.0}


@dataclass(frozen=True)
class RunSpec:
    """One MuJoCo run of the experiment: ``scene`` is ``free`` (the scenario without its object) or the object's
    kind (``bar``, ``plate``); ``scenario`` the scenario that scene runs (None: the paper's, by the scene's alias)."""

    scene: str
    gain: str
    ic: int
    duration: float  # [s] upper bound; the run stops earlier once settled
    scenario: Scenario | None = None

    @property
    def name(self) -> str:
        return f"{self.scene}_{self.gain}_ic{self.ic}"


def obtain_design(config: DesignConfig, out: Path, log) -> tuple[Design, dict]:
    """Load ``out/design/design.npz`` if its stored hash matches ``config``; otherwise design and write it."""
    return _obtain_design(config, out / "design", log)


def list_scenes(scenario: Scenario) -> dict[str, Scenario]:
    """Scene label → scenario: ``free`` (without the object) and the object's kind (with it)."""
    scenes = {"free": scenario.without_object()}
    if scenario.team.obj is not None:
        scenes[scenario.team.obj.kind] = scenario
    return scenes


def bound_duration(design: Design, gain: str, ics, max_duration: float | None = None) -> float:
    """A run's duration bound [s] for ``gain``: ``max_duration`` if given, else 1.25 × the linear model's time to
    within 1 cm of the goal (the worst of ``ics``) + 10 s, or 900 s if it never gets there (the module docstring)."""
    if max_duration is not None:
        return float(max_duration)
    K = select_gain(design, gain)
    traj = simulate_linear(design.A, design.B, K, design.x_e, design.x0[list(ics)], duration=900.0, dt=0.1)
    t_goal = time_to_goal(traj, design.x_e, tol=0.01)
    return 900.0 if not np.isfinite(t_goal) else float(np.ceil(1.25 * t_goal + 10.0))


def plan_runs(design: Design, ics, scenes, gains, max_duration: float | None,
              scenarios: dict[str, Scenario] | None = None) -> list[RunSpec]:
    """The runs, with each gain's duration bound from the linear model (:func:`bound_duration`); ``scenarios``:
    scene label → scenario (None: the paper's, by alias)."""
    runs = []
    for gain in gains:
        duration = bound_duration(design, gain, ics, max_duration)
        runs += [RunSpec(scene, gain, ic, duration, (scenarios or {}).get(scene)) for scene in scenes for ic in ics]
    return runs


def build_task(spec: RunSpec, design_path: Path, design_hash: str, out: Path) -> RunTask:
    """The runner's task of ``spec``: written to ``out/runs/<name>/``, its recording to ``out/<name>.rrd``."""
    scenario = spec.scenario or load_scenario(spec.scene)
    return RunTask(name=spec.name, folder=str(out / "runs" / spec.name), scenario=scenario,
                   design_path=str(design_path), design_hash=design_hash, gain=spec.gain, ic=spec.ic,
                   seed=scenario.run.seed, duration=spec.duration, rrd_path=str(out / f"{spec.name}.rrd"))


def _describe_run(row: dict) -> str:
    return (f"{row['stop_reason']} at {row['sim_time']:.1f} s simulated, "
            f"{row['real_time_factor'] or 0:.0f}x real time")


def predict_linear(design: Design, spec: RunSpec, t: np.ndarray) -> np.ndarray:
    """The linear model's grip-point positions ξ (T, N, 3) [m] at the run's times ``t`` (uniform grid)."""
    K = select_gain(design, spec.gain)
    dt = float(t[1] - t[0]) if t.size > 1 else 0.01
    traj = simulate_linear(design.A, design.B, K, design.x_e, design.x0[spec.ic], duration=max(t[-1], dt), dt=dt)
    return traj.positions()[0][: t.size]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="coopsim paper", description=describe(__doc__))
    p.add_argument("--scenario", default="paper_bar",
                   help="the scenario compared with and without its object (default paper_bar: the paper's)")
    p.add_argument("--preset", default="paper", help=f"design preset: {' | '.join(PRESETS)} (default paper)")
    p.add_argument("--structure", default=None,
                   help="also design a decentralised gain with this communication structure (local | formation | "
                        "full) and allow --gains relaxed decentralised lqr")
    p.add_argument("--out", type=Path, help="output directory (default results/paper/<preset>, or "
                                            "results/paper/<scenario>/<preset> for another scenario)")
    p.add_argument("--ics", type=int, nargs="+", help="initial conditions to run (default: all rows of x0)")
    p.add_argument("--scenes", nargs="+", default=None,
                   help="scenes: free and the object's kind (default both: free bar for the paper)")
    p.add_argument("--gains", nargs="+", default=list(GAINS), help=f"gains (default {' '.join(GAINS)})")
    p.add_argument("--max-duration", type=float, help="upper bound of every run [s] (default: from the linear model)")
    add_executor_arguments(p)
    p.add_argument("--video", action="store_true",
                   help="also render one run per gain and scene (the first IC) to <run>.mp4 (see coopsim render)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)

    def log(msg: str) -> None:
        print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)

    try:
        scenario = load_scenario(args.scenario)
        config = scenario.design_config(args.preset)
        if args.structure is not None:
            config = dataclasses.replace(config, structure=args.structure)
        valid_gains = (*GAINS, "decentralised") if config.structure is not None else GAINS
        scenarios = list_scenes(scenario)
        args.scenes = args.scenes or list(scenarios)
        bad = [s for s in args.scenes if s not in scenarios] + [g for g in args.gains if g not in valid_gains]
        if bad:
            raise CoopsimError(f"unknown scene/gain {bad}; scenes: {', '.join(scenarios)}; gains: "
                               f"{', '.join(valid_gains)} (decentralised needs --structure)")
        choice = executor_choice_from_args(args)
        args.ics, args.scenes, args.gains = check_selection(args, len(config.ic_shifts), log)
        check_scheduler_reachable(choice)  # before the design: an unreachable cluster is said at once
    except CoopsimError as exc:
        print(f"coopsim paper: {exc}", file=sys.stderr)
        return 2
    if args.out is not None:
        out = args.out
    elif scenario.name == "paper_bar":
        out = Path("results") / "paper" / args.preset
    else:
        out = Path("results") / "paper" / scenario.name / args.preset
    if out.exists() and not out.is_dir():
        print(f"coopsim paper: --out {str(out)!r} is a file; expected a directory (new or earlier output)",
              file=sys.stderr)
        return 2
    try:
        with hold_output_lock(out, "coopsim paper " + " ".join(sys.argv[2:] if argv is None else argv), log):
            return _run_experiment(args, scenario, config, scenarios, choice, out, log)
    except ConfigError as exc:  # the lock held elsewhere, an unwritable folder (the lock's or the designs')
        print(f"coopsim paper: {exc}", file=sys.stderr)
        return 2


def _run_experiment(args, scenario: Scenario, config: DesignConfig, scenarios: dict[str, Scenario], choice,
                    out: Path, log) -> int:
    """Design, run, summarise and draw (main's body while it holds ``out``'s lock)."""
    t_start = time.perf_counter()
    limit_blas_threads(1)
    design, design_meta = obtain_design(config, out, log)
    ics = args.ics if args.ics is not None else list(range(design.x0.shape[0]))
    bad_ics = [i for i in ics if not 0 <= i < design.x0.shape[0]]
    if bad_ics:
        print(f"coopsim paper: --ics {bad_ics} out of range 0..{design.x0.shape[0] - 1}", file=sys.stderr)
        return 2
    runs = plan_runs(design, ics, args.scenes, args.gains, args.max_duration, scenarios)
    durations = {g: next(r.duration for r in runs if r.gain == g) for g in args.gains}
    log(f"{len(runs)} runs; duration bounds {durations} s (runs stop once settled)")

    design_path = out / "design" / "design.npz"
    tasks = [build_task(spec, design_path, design_meta["config_hash"], out) for spec in runs]
    try:
        batch = run_batch(tasks, choice, log, describe=_describe_run)
    except BatchInterrupted as exc:
        done = [n for n, r in exc.result.rows.items() if "error" not in r]
        write_paper_manifest(out, args, design_meta, runs, exc.result, set(), complete=False)
        log(f"{exc.what}: {len(done)} of {len(runs)} runs are complete and kept in {out / 'runs'}; "
            "run the same command again to finish the rest (no summary written)")
        return exc.exit_status
    except BatchDiskFull as exc:
        print(f"coopsim paper: {exc}", file=sys.stderr)
        return 1
    except CoopsimError as exc:  # e.g. --scheduler unreachable
        print(f"coopsim paper: {exc}", file=sys.stderr)
        return 2
    results = {spec.name: batch.rows[spec.name] for spec in runs}

    try:
        traces = collect_traces(design, runs, out, results)
    except DamagedRunFile as exc:
        print(f"coopsim paper: {exc}", file=sys.stderr)
        return 2
    summary = summarise(runs, results, design_meta, args.preset, time.perf_counter() - t_start)
    summary["scenario"] = scenario.name
    write_json_atomic(out / "summary.json", summary)
    write_text_atomic(out / "summary.md", format_summary_md(summary))
    before = _png_signatures(out)
    try:
        draw_figures(out, traces, ics[0], design)
    except DamagedRunFile as exc:
        print(f"coopsim paper: {exc}", file=sys.stderr)
        return 2
    if args.video:
        from experiments.render import render_paper_videos

        render_paper_videos(out, runs, results, ics[0], scenarios, jobs=args.jobs or 1, log=log)
    drawn = {name for name, sig in _png_signatures(out).items() if before.get(name) != sig}
    manifest = write_paper_manifest(out, args, design_meta, runs, batch, drawn, complete=True)
    failed = [n for n, r in results.items() if "error" in r]
    abnormal = [n for n, r in results.items() if "error" not in r and r.get("failed")]
    log(f"wrote {out / 'summary.md'}, figures and {len(runs) - len(failed)} recordings ({len(batch.skipped)} runs "
        f"reused); {len(abnormal)} stopped abnormally, {len(failed)} failed; {time.perf_counter() - t_start:.0f} s "
        "in all")
    if manifest["stale"]:
        log(f"{len(manifest['stale'])} outputs of an earlier call are not part of this summary (listed as stale "
            f"in {out / 'manifest.json'})")
    return 1 if failed else 0


def check_selection(args, n_ics: int, log) -> tuple[list[int] | None, list[str], list[str]]:
    """``--ics``, ``--scenes``, ``--gains`` without repeats (a repeat is merged, with a note), ``--ics`` inside
    0..n_ics-1 and ``--max-duration`` > 0 — checked before the design runs."""
    merged = []
    for flag, values in (("--ics", args.ics), ("--scenes", args.scenes), ("--gains", args.gains)):
        if values is not None and len(set(values)) != len(values):
            log(f"{flag} {' '.join(map(str, values))}: repeated values merged")
            values = list(dict.fromkeys(values))
        merged.append(values)
    ics = merged[0]
    if ics is not None:
        bad = [i for i in ics if not 0 <= i < n_ics]
        if bad:
            raise CoopsimError(f"--ics {bad} out of range: the scenario has {n_ics} initial conditions, "
                               f"0..{n_ics - 1}")
    if args.max_duration is not None and not (np.isfinite(args.max_duration) and args.max_duration > 0):
        raise CoopsimError(f"--max-duration must be a finite number of seconds > 0; received {args.max_duration}")
    return ics, merged[1], merged[2]


def _png_signatures(out: Path) -> dict[str, tuple[int, int, int]]:
    """Figure name → (inode, size, mtime): an atomic rewrite gives a new inode, so a figure drawn now differs."""
    return {p.name: (p.stat().st_ino, p.stat().st_size, p.stat().st_mtime_ns) for p in out.glob("*.png")}


def write_paper_manifest(out: Path, args, design_meta: dict, runs, batch, drawn: set[str],
                         complete: bool) -> dict:
    """``out/manifest.json``: what this call's summary is made of (runs, recordings, figures, design), and what in
    ``out`` is not (``stale``: outputs of an earlier call). Stale figures are removed (they would show runs this
    summary does not hold); stale run folders and recordings are kept (a later call may reuse them) and listed.
    ``drawn``: the figures this call drew."""
    names = [spec.name for spec in runs]
    produced = {"summary.json", "summary.md", "manifest.json", "design"}
    produced |= {f"{n}.rrd" for n in names}
    produced |= drawn
    stale = []
    for p in sorted(out.iterdir()):
        if p.name in produced or p.name == "runs" or p.name.startswith("."):
            continue
        if complete and p.suffix == ".png":
            p.unlink()
            continue
        stale.append(p.name)
    if (out / "runs").is_dir():
        stale += [f"runs/{p.name}" for p in sorted((out / "runs").iterdir())
                  if p.name not in names and not p.name.startswith(".")]
    if not complete:
        stale += [n for n in ("summary.json", "summary.md") if (out / n).exists()]
    finished = [n for n in names if n in batch.rows and "error" not in batch.rows[n]]
    manifest = {
        "command": "coopsim paper",
        "complete": complete,
        "scenario": args.scenario, "preset": args.preset, "scenes": args.scenes, "gains": args.gains,
        "ics": sorted({spec.ic for spec in runs}), "max_duration": args.max_duration,
        "design": {"path": "design/design.npz", "config_hash": design_meta.get("config_hash")},
        "runs": names, "finished": finished, "skipped": list(batch.skipped), "failed": list(batch.failed),
        "files": (sorted(produced - {"design", "manifest.json"}) if complete else [])
        + [f"runs/{n}" for n in finished],
        "stale": stale,
    }
    write_json_atomic(out / "manifest.json", manifest)
    return manifest


def collect_traces(design: Design, runs, out: Path, results: dict) -> dict[tuple[str, int], dict[str, figures.Trace]]:
    """Read each finished run back, add its linear-model prediction, and note the path deviation in its result.
    A run file that cannot be read raises :class:`experiments.runner.DamagedRunFile` naming it."""
    traces: dict[tuple[str, int], dict[str, figures.Trace]] = {}  # (scene, ic) → gain → trace
    for spec in runs:
        if "error" in results.get(spec.name, {"error": "missing"}):
            continue
        rec = read_run_record(out / "runs" / spec.name)
        xi_lin = predict_linear(design, spec, rec.t)
        results[spec.name]["linear_deviation"] = float(np.max(np.linalg.norm(rec.xi - xi_lin, axis=-1)))
        # what the bar resists: the squeeze is about (K/N) × the error of the *desired* formation (README, claim 4)
        i, j = rec.edges[:, 0], rec.edges[:, 1]
        d_desired = np.linalg.norm(rec.xi_d[:, i] - rec.xi_d[:, j], axis=-1)
        results[spec.name]["max_desired_formation_error"] = float(np.max(np.abs(d_desired - rec.rest_length)))
        key = (spec.scene, spec.ic)
        traces.setdefault(key, {})[spec.gain] = figures.Trace(rec.t, rec.xi, rec.f_axial[:, 0])
        traces[key][f"{spec.gain}_linear"] = figures.Trace(rec.t, xi_lin)
    return traces


def summarise(runs, results: dict, design_meta: dict, preset_name: str, wall_time: float) -> dict:
    """Mean and worst over the initial conditions of each metric, per gain and scene, and the LQR/relaxed ratios."""
    table: dict[str, dict[str, dict]] = {}
    for scene in dict.fromkeys(r.scene for r in runs):
        table[scene] = {}
        for gain in dict.fromkeys(r.gain for r in runs):
            rows = [results[r.name] for r in runs if r.scene == scene and r.gain == gain]
            ok = [row for row in rows if "error" not in row]
            entry: dict = {"runs": len(rows), "failed": [row["name"] for row in rows if "error" in row],
                           "abnormal_stop": [f"{row['name']} ({row['stop_reason']})" for row in ok if row.get("failed")],
                           "not_settled": [row["name"] for row in ok if row.get("time_to_goal") is None]}
            for key in METRICS:
                if scene == "free" and "axial" in key:
                    entry[key] = {"mean": None, "worst": None}
                    continue
                # a goal never reached counts as an infinite time; other missing values (e.g. no data after the
                # transient) are left out; final_goal_error is per robot: take the worst
                values = [row.get(key) for row in ok]
                if key == "time_to_goal":
                    values = [np.inf if v is None else float(v) for v in values]
                values = [float(np.max(v)) for v in values if v is not None]
                entry[key] = {"mean": float(np.mean(values)) if values else None,
                              "worst": float(np.max(values)) if values else None}
            table[scene][gain] = entry
    ratios = {}
    for scene, gains in table.items():
        if "relaxed" in gains and "lqr" in gains:
            ratios[scene] = {}
            for key in ("max_formation_error", "max_desired_formation_error", "peak_axial_force", "rms_axial_force",
                        "peak_axial_force_after_5s"):
                a, b = gains["lqr"][key]["mean"], gains["relaxed"][key]["mean"]
                ratios[scene][key] = None if a is None or b is None or b == 0 else a / b
    return {
        "preset": preset_name,
        "design": {k: design_meta.get(k) for k in ("cost_final", "baseline_cost", "iterations", "stop_reason",
                                                   "slowest_eigenvalue_real", "wall_time_s")},
        "table": table,
        "lqr_over_relaxed": ratios,
        "runs": results,
        "wall_time_s": wall_time,
    }


def _fmt(value, unit: str) -> str:
    if value is None:
        return "–"
    if not np.isfinite(value):
        return "not reached"
    v = value * _SCALE[unit]
    return f"{v:.0f}" if unit == "" else f"{v:.3g}"


def _md_cell(text: str) -> str:
    """A Markdown table cell: ``|`` escaped (a bare one would start a new column), no line breaks."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def format_summary_md(summary: dict) -> str:
    """The summary table in Markdown: one row per metric, columns gain × scene (mean / worst over the ICs); every
    cell escaped so that each row has as many cells as the header."""
    lines = [f"# coopsim paper — preset `{summary['preset']}`", ""]
    d = summary["design"]
    lines += [f"Design: J = {d['cost_final']:.6g} (LQR baseline under the same J: {d['baseline_cost']:.6g}), "
              f"{d['iterations']} BFGS iterations, stop: {d['stop_reason']}.", ""]
    cols = [(scene, gain) for scene, gains in summary["table"].items() for gain in gains]
    lines.append("| metric | " + " | ".join(_md_cell(f"{s} / {g}") for s, g in cols) + " |")
    lines.append("|---|" + "---|" * len(cols))
    for key, (label, unit) in METRICS.items():
        cells = []
        for scene, gain in cols:
            e = summary["table"][scene][gain][key]
            cells.append(f"{_fmt(e['mean'], unit)} / {_fmt(e['worst'], unit)}")
        lines.append(f"| {_md_cell(label)} [{unit or 'count'}] | " + " | ".join(map(_md_cell, cells)) + " |")
    lines += ["", "Cells: mean / worst over the initial conditions. A run stops once every robot is within 1 cm of "
              "its goal and at rest, so a settled run's final goal error is at most 10 mm. With the bar, the grip "
              "points' spacing is held by the bar itself; what the controller does to it shows in the desired "
              "positions' formation error and the internal force.", "", "LQR ÷ relaxed (means):", ""]
    for scene, r in summary["lqr_over_relaxed"].items():
        parts = [f"{k}: {v:.3g}×" for k, v in r.items() if v is not None]
        lines.append(f"- {scene}: " + ", ".join(parts))
    failed = [n for n, r in summary["runs"].items() if "error" in r]
    if failed:
        lines += ["", "Failed runs:", ""] + [f"- {n}: {summary['runs'][n]['error']}" for n in failed]
    abnormal = [a for gains in summary["table"].values() for e in gains.values() for a in e["abnormal_stop"]]
    if abnormal:
        lines += ["", "Runs stopped abnormally (their data up to the stop is included above):", ""]
        lines += [f"- {a}" for a in abnormal]
    lines += ["", f"Wall time: {summary['wall_time_s']:.0f} s.", ""]
    return "\n".join(lines)


def draw_figures(out: Path, traces: dict, ic: int, design: Design) -> None:
    """Fig. 4 (paths, one panel per initial condition), Fig. 5 (force along the first rigid edge: sensors and the
    simulator's truth, initial condition ``ic``) and the distance of the first rigid edge over time (``ic``)."""
    n = int(design.n_robots)
    goal = np.asarray(design.x_e, float).reshape(n, 9)[:, 3:6]
    edges = np.asarray(design.edges, int).reshape(-1, 2)
    i, j = (int(v) for v in edges[0])
    rest = float(np.linalg.norm(design.x0[ic, 9 * i + 3: 9 * i + 6] - design.x0[ic, 9 * j + 3: 9 * j + 6]))
    scenes = list(dict.fromkeys(scene for scene, _ in traces))
    for scene in scenes:
        ics = sorted(k for s, k in traces if s == scene)
        panels = {f"initial condition {k}": {g: tr for g, tr in traces[(scene, k)].items() if g in
                                             figures.STYLES} for k in ics}
        figures.plot_top_view(out / f"fig4_paths_{scene}.png", panels, goal, edges,
                              f"Top view of the grip points, scene '{scene}'")
        tr = traces.get((scene, ic))
        if tr:
            held = "" if scene == "free" else f"\n(physics: the {scene} holds d at d₀; the linear model has no object)"
            figures.plot_distance(out / f"distance_{scene}.png", tr, rest,
                                  f"Distance of the rigid edge {i + 1}–{j + 1}, scene '{scene}', initial condition "
                                  f"{ic}{held}", edge=(i, j))
    for scene in [s for s in scenes if s != "free" and (s, ic) in traces]:
        tr = traces[(scene, ic)]
        keep = {}
        for gain in (g for g in tr if not g.endswith("_linear")):
            run = out / "runs" / RunSpec(scene, gain, ic, 0.0).name
            truth = read_run_record(run).f_axial_true[:, 0] if (run / "run.npz").is_file() else None
            keep[gain] = figures.Trace(tr[gain].t, tr[gain].xi, tr[gain].f_axial, truth)
        name = "fig5_axial_force.png" if scene == "bar" else f"fig5_axial_force_{scene}.png"
        what = "the bar" if scene == "bar" else f"the {scene}'s edge {i + 1}–{j + 1}"
        figures.plot_axial_force(out / name, keep, f"Internal force along {what}, initial condition {ic}",
                                 edge_label=what)


if __name__ == "__main__":
    sys.exit(main())
