"""``coopsim hypotheses``: the paper's two open hypotheses, put to the simulation.

    coopsim hypotheses [--preset paper|fast] [--out DIR] [--jobs N] [--only a|b|bases|hw]

(a) "With the bar the LQR team did not reach the goal — we assume that this is due to the rigid link which causes
    high effort in a rotation of the object." Which imperfection, at a magnitude plausible for KUKA LWR 4+ arms on an
    omnidirectional base, makes the LQR team fail to reach the goal with the bar while the relaxed team reaches it?
    Each candidate of :data:`CANDIDATES` alone, then all together, both gains, the paper's bar scene, initial
    condition 0, until settled or the bound.
(b) "The real relaxed path departed from the simulated one ... a light chattering due to a non-perfect following of
    the platform." A lagging, limited base (:data:`BASES`) under the relaxed gain, and arms that are not told the
    base's acceleration: the grip points' path deviation from the ideal-base run and the chattering — the RMS of the
    path's content above 1 Hz (the path less its 1 Hz low-pass), and the platform's velocity ripple.
(bases) Whether the designs stay within a realistic base's limits: the platform's peak velocity and acceleration
    of the ideal runs, against :data:`REALISTIC_BASE`.
(hw) The hardware's suspects (issue 21: load-dependent hinge friction, a safety monitor, a slipping grasp, an
    odometry error), at the plausible magnitudes of :data:`CANDIDATES` (run in part a) and beyond them
    (:data:`BEYOND`: where would each begin to explain?), both gains, with the bar; and the relaxed and LQR teams
    without it (Fig. 4's experiment) under the suspects that apply there. Each run against the ideal run of its gain
    and scene: does it reach the goal (the true grip points, not the believed ones), the path's largest departure
    from the ideal run's, the chattering (RMS of the path above 1 Hz), the formation's largest violation.

Writes ``DIR/hypotheses.json``, ``DIR/hypotheses.md`` (tables), ``DIR/hypothesis_a.png`` (internal force and goal
error over time per candidate), ``DIR/hypothesis_b.png`` (deviation and chattering against the lag; the paths).
Default ``DIR``: ``results/hypotheses/<preset>``. Exit status: 0 done (a run stopped by a safety check is a result);
1 a run raised, or the disk is full; 2 bad arguments, or a finished run's file that cannot be read back (named; the
next call runs it again); 130 interrupted, 143 stopped by SIGTERM (the finished runs kept).
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from coopsim.atomic import write_json_atomic, write_text_atomic
from coopsim.errors import ConfigError, CoopsimError
from experiments.arguments import describe
from experiments.design import find_cached_design_dir, obtain_design
from experiments.output_lock import OutputLocked, hold_output_lock
from experiments.paper import bound_duration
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

#: candidate imperfections for (a), with the reason for each magnitude (docs/hypotheses.md)
CANDIDATES: dict[str, dict] = {
    "ideal": {},
    "F/T noise + bias": {"sensor": {"noise_force": 0.3, "noise_torque": 0.02, "bias_force": [0.5, -0.3, 0.5],
                                    "filter_time_constant": 0.002}},
    "4 ms loop delay": {"sensor": {"delay_steps": 2}, "actuation": {"delay_steps": 2}},
    "joint + grip friction": {"friction": {"arm_coulomb": 2.0, "grip_coulomb": 0.5, "arm_viscous": 0.2}},
    "limited lagging base": {"platform": {"max_velocity": [0.5, 0.5, 0.5], "max_acceleration": [0.5, 0.5, 0.5],
                                          "lag": 0.1}},
    "payload +0.5 kg, links ±10 %": {"model": {"payload_mass_error": 0.5, "link_mass_error": 0.1}},
    # the hardware's suspects (issue 21); the magnitudes' reasons are in docs/hypotheses_hardware.md
    "hinge friction μ r |F|": {"load_friction": {"coefficient": 0.15, "radius": 0.01}},
    "safety monitor": {"safety": {"max_wrist_force": 30.0, "max_torque_ratio": 1.0, "over_time": 0.1}},
    "slipping grasp": {"grasp": {"friction_coefficient": 0.3, "grip_force": 50.0}},
    "odometry": {"odometry": {"drift_per_metre": 0.02, "drift_per_radian": 0.02, "yaw_drift_per_metre": 0.01,
                              "random_walk_per_metre": 0.005, "random_walk_per_radian": 0.01,
                              "noise_position": 2e-4, "noise_yaw": 2e-4}},
}
HARDWARE = ("hinge friction μ r |F|", "safety monitor", "slipping grasp", "odometry")
"""The hardware's suspects among :data:`CANDIDATES`."""
#: the suspects beyond their plausible magnitudes, for part hw: where does each begin to explain?
BEYOND: dict[str, dict] = {
    "hinge friction ×10 (μ r = 15 mm)": {"load_friction": {"coefficient": 0.5, "radius": 0.03}},
    "safety monitor at 15 N": {"safety": {"max_wrist_force": 15.0, "over_time": 0.1}},
    "grasp capacity 5 N": {"grasp": {"friction_coefficient": 0.1, "grip_force": 50.0}},
    "pose noise 2 mm, 2 mrad": {"odometry": {"noise_position": 0.002, "noise_yaw": 0.002}},
    "odometry drift ×5": {"odometry": {"drift_per_metre": 0.1, "drift_per_radian": 0.1, "yaw_drift_per_metre": 0.05,
                                       "random_walk_per_metre": 0.02}},
}
#: the suspects that apply without the bar (Fig. 4's experiment: no object, so no hinge and no grasp)
FREE = ("safety monitor", "odometry")
#: lagging, limited bases for (b): (name, lag [s], max velocity [m/s, rad/s], max acceleration [m/s², rad/s²])
BASES = (("ideal", 0.0, None, None), ("lag 50 ms", 0.05, None, None), ("lag 100 ms", 0.1, None, None),
         ("lag 200 ms", 0.2, None, None), ("lag 400 ms", 0.4, None, None),
         ("lag 100 ms, 0.3 m/s, 0.3 m/s²", 0.1, [0.3, 0.3, 0.3], [0.3, 0.3, 0.3]),
         ("lag 200 ms, 0.1 m/s, 0.2 m/s²", 0.2, [0.1, 0.1, 0.2], [0.2, 0.2, 0.2]),
         ("base acceleration unknown to the arms", 0.0, None, None),
         ("unknown, lag 100 ms, 0.3 m/s, 0.3 m/s²", 0.1, [0.3, 0.3, 0.3], [0.3, 0.3, 0.3]))
REALISTIC_BASE = {"max_velocity": 0.8, "max_acceleration": 1.0}
"""A research omnidirectional base carrying two arms: ~0.8 m/s and ~1 m/s² (e.g. KUKA omniRob-class platforms list
about 1 m/s; at the arms' payload the usable acceleration is below 1 m/s² so as not to tip or slip)."""


def read_row(task, row: dict) -> dict:
    """One finished run's result row for the tables and figures: its summary ``row`` (the runner's) and series read
    back from its ``run.npz`` (the true grip points, forces, platform)."""
    r = read_run_record(task.folder)  # a damaged file: DamagedRunFile naming it
    label, gain, scene = task.label, task.gain, task.scenario.name
    xi = r.xi_true  # the true grip points (the record's xi is where the controller believes them)
    goal_error = np.linalg.norm(xi - np.asarray(row["goal"], float), axis=-1).max(axis=1)
    outside = np.flatnonzero(goal_error > task.scenario.run.settle_tol)
    true_time = None if outside.size and outside[-1] + 1 >= len(r.t) else \
        float(r.t[outside[-1] + 1]) if outside.size else float(r.t[0])
    return {"label": label, "gain": gain, "scene": scene, "stop_reason": row["stop_reason"],
            "stop_message": row.get("stop_message", ""), "time_to_goal": true_time,
            "final_goal_error": float(goal_error[-1]) if goal_error.size else np.nan,
            "peak_axial_force": row["peak_axial_force"], "rms_axial_force": row["rms_axial_force"],
            "sim_time": row["sim_time"], "wall_time": row["wall_time"],
            "peak_wrist_force": float(np.nanmax(np.linalg.norm(r.f_object, axis=-1))),
            "max_grip_slip": float(np.nanmax(np.abs(r.grip_slip))) if np.isfinite(r.grip_slip).any() else None,
            "max_pose_error": float(np.max(np.hypot(*(r.platform_believed - r.platform)[:, :2].T))),
            "t": r.t.tolist(), "f_axial": r.f_axial[:, 0].tolist(), "xi": xi.tolist(),
            "distance": r.distance[:, 0].tolist(), "goal_error": goal_error.tolist(),
            "platform": r.platform.tolist(), "platform_velocity": r.platform_velocity.tolist()}


def _as_overrides(values: dict) -> tuple[tuple[str, object], ...]:
    """Imperfection tables ``{"sensor": {"noise_force": 0.3}, "pushes": [...]}`` as the runner's dotted overrides."""
    out = []
    for table, content in values.items():
        if isinstance(content, dict):
            out += [(f"imperfections.{table}.{key}", value) for key, value in content.items()]
        else:
            out.append((f"imperfections.{table}", content))
    return tuple(out)


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text).strip("_")




def _lowpass(x: np.ndarray, dt: float, cutoff: float) -> np.ndarray:
    """Zero-phase first-order low-pass of the rows of ``x`` (T, ...): y_i = y_{i−1} + a (x_i − y_{i−1}) forward,
    then the same backward, each started at its first sample (scipy's lfilter along time)."""
    from scipy.signal import lfilter

    a = 1.0 - np.exp(-2.0 * np.pi * cutoff * dt)
    b_coef, a_coef = [a], [1.0, -(1.0 - a)]
    y = lfilter(b_coef, a_coef, x, axis=0, zi=(1.0 - a) * x[:1])[0]
    return lfilter(b_coef, a_coef, y[::-1], axis=0, zi=(1.0 - a) * y[-1:])[0][::-1]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="coopsim hypotheses", description=describe(__doc__))
    p.add_argument("--preset", default="paper", help="design preset (default paper: the hardware's weights)")
    p.add_argument("--out", type=Path, default=None, help="output directory (default results/hypotheses/<preset>)")
    add_executor_arguments(p)
    p.add_argument("--only", choices=("a", "b", "bases", "hw"), default=None, help="one part only")
    p.add_argument("--duration", type=float, default=None, help="bound of every run [s] (default: 1.25 × the "
                   "linear model's time to the goal + 10 s per gain)")
    args = p.parse_args(argv)
    from controller.config import preset

    try:
        preset(args.preset)
    except ConfigError as exc:
        print(f"coopsim hypotheses: {exc}", file=sys.stderr)
        return 2
    out = args.out or Path("results") / "hypotheses" / args.preset
    limit_blas_threads(1)

    try:
        choice = executor_choice_from_args(args)
        check_scheduler_reachable(choice)
    except CoopsimError as exc:
        print(f"coopsim hypotheses: {exc}", file=sys.stderr)
        return 2
    try:
        with hold_output_lock(out, "coopsim hypotheses " + " ".join(sys.argv[2:] if argv is None else argv), _log):
            return _run_parts(args, choice, out)
    except OutputLocked as exc:
        print(f"coopsim hypotheses: {exc}", file=sys.stderr)
        return 2


def _run_parts(args, choice, out: Path) -> int:
    """Plan, run (the batch runner) and report the parts asked for (main's body while it holds ``out``'s lock)."""
    from coopsim.scenario import load_scenario

    t0 = time.perf_counter()
    log = _log
    designs = {}  # scene → (design, its file, its hash): the design cache's (made there if missing)
    for scene in ("paper_bar", "paper_free"):
        config = load_scenario(scene).design_config(args.preset)
        directory = find_cached_design_dir(config)
        design, meta = obtain_design(config, directory, log=log)
        designs[scene] = (design, str(directory / "design.npz"), meta["config_hash"])
    design = designs["paper_bar"][0]
    bounds = {gain: bound_duration(design, gain, [0], args.duration) for gain in ("relaxed", "lqr")}
    jobs = []
    if args.only in (None, "a"):
        for label, values in [*CANDIDATES.items(), ("all together", _merge(CANDIDATES.values()))]:
            jobs += [(args.preset, g, values, bounds[g], f"a:{label}", 10) for g in ("relaxed", "lqr")]
    if args.only in (None, "b", "bases"):
        for label, lag, vmax, amax in BASES:
            values = {} if label == "ideal" else {"platform": {"lag": lag, "max_velocity": vmax,
                                                               "max_acceleration": amax}}
            if "unknown" in label:
                values["model"] = {"platform_acceleration_known": False}
            jobs.append((args.preset, "relaxed", values, bounds["relaxed"], f"b:{label}", 10))
        jobs.append((args.preset, "lqr", {}, bounds["lqr"], "b:ideal (lqr)", 10))
    if args.only in (None, "hw"):
        if args.only == "hw":  # the plausible suspects and the ideal runs of part a, which hw compares against
            for label, values in [*((k, CANDIDATES[k]) for k in ("ideal", *HARDWARE)),
                                  ("all together", _merge(CANDIDATES.values()))]:
                jobs += [(args.preset, g, values, bounds[g], f"a:{label}", 10) for g in ("relaxed", "lqr")]
        for label, values in BEYOND.items():
            jobs += [(args.preset, g, values, bounds[g], f"hw:{label}", 10) for g in ("relaxed", "lqr")]
        for label in ("ideal", *FREE, "all together"):
            values = CANDIDATES[label] if label != "all together" else _merge(CANDIDATES[k] for k in FREE)
            jobs += [(args.preset, g, values, bounds[g], f"free:{label}", 10, "paper_free") for g in ("relaxed", "lqr")]
    tasks = [_task(job, designs, out) for job in jobs]
    log(f"{len(tasks)} runs on {choice.describe()} (bounds {bounds} s)")
    try:
        batch = run_batch(tasks, choice, log)
    except BatchInterrupted as exc:
        log(f"{exc.what}: {len(exc.result.rows)} runs finished and kept in {out / 'runs'}; run the same command "
            "again to finish the rest (no tables written)")
        return exc.exit_status
    except BatchDiskFull as exc:
        print(f"coopsim hypotheses: {exc}", file=sys.stderr)
        return 1
    except CoopsimError as exc:
        print(f"coopsim hypotheses: {exc}", file=sys.stderr)
        return 2
    failed = [t.name for t in tasks if "error" in batch.rows.get(t.name, {"error": "missing"})]
    if failed:
        print(f"coopsim hypotheses: {len(failed)} runs raised: {failed[:5]}", file=sys.stderr)
        return 1
    try:
        rows = [read_row(t, batch.rows[t.name]) for t in tasks]
    except DamagedRunFile as exc:
        print(f"coopsim hypotheses: {exc}", file=sys.stderr)
        return 2
    result = summarise(rows)
    result["preset"], result["bounds_s"], result["wall_time_s"] = args.preset, bounds, time.perf_counter() - t0
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "hypotheses.json", result)
    write_text_atomic(out / "hypotheses.md", format_markdown(result))
    plot(out, rows, result)
    print(format_markdown(result))
    print(f"wrote {out / 'hypotheses.md'}, hypotheses.json and figures ({result['wall_time_s']:.0f} s)",
          file=sys.stderr)
    return 0


@dataclass(frozen=True)
class HypothesisTask(RunTask):
    """A runner task with the label (part:case) its row is filed under in the tables."""

    label: str = ""


def _task(job: tuple, designs: dict, out: Path) -> HypothesisTask:
    """The runner's task of one planned run (preset, gain, imperfection tables, bound, label, record_every[, scene])."""
    from coopsim.scenario import load_scenario

    _preset, gain, values, duration, label, _every, *rest = job
    scene = rest[0] if rest else "paper_bar"
    scenario = load_scenario(scene)
    design, path, digest = designs[scene]
    name = f"{_slug(label)}_{gain}" + ("" if scene == "paper_bar" else f"_{scene}")
    return HypothesisTask(name=name, folder=str(out / "runs" / name), scenario=scenario, design_path=path,
                          design_hash=digest, gain=gain, ic=0, seed=scenario.run.seed, duration=float(duration),
                          overrides=_as_overrides(values), label=label)


def _log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def _merge(tables) -> dict:
    merged: dict = {}
    for values in tables:
        for key, table in values.items():
            merged[key] = {**merged.get(key, {}), **table}
    return merged


def summarise(rows: list[dict]) -> dict:
    """The tables of (a), (b) and the bases, from the result rows."""
    a = {}
    for row in rows:
        if row["label"].startswith("a:"):
            a.setdefault(row["label"][2:], {})[row["gain"]] = {
                k: row[k] for k in ("stop_reason", "time_to_goal", "final_goal_error", "peak_axial_force",
                                    "rms_axial_force", "sim_time")}
    b, bases = {}, {}
    ideal = next((r for r in rows if r["label"] == "b:ideal"), None)
    for row in rows:
        if not row["label"].startswith("b:"):
            continue
        t, xi = np.asarray(row["t"]), np.asarray(row["xi"])
        vel = np.asarray(row["platform_velocity"])
        dt = float(t[1] - t[0]) if len(t) > 1 else 0.01
        smooth = _lowpass(xi, dt, 1.0)
        chatter = float(np.sqrt(np.mean(np.sum((xi - smooth) ** 2, axis=-1))))
        ripple = float(np.sqrt(np.mean(np.sum((vel - _lowpass(vel, dt, 1.0))[:, :2] ** 2, axis=-1))))
        deviation = None
        if ideal is not None and row is not ideal and row["gain"] == ideal["gain"]:
            n = min(len(t), len(ideal["t"]))
            deviation = float(np.max(np.linalg.norm(xi[:n] - np.asarray(ideal["xi"])[:n], axis=-1)))
        acc = np.diff(vel, axis=0) / dt
        entry = {"stop_reason": row["stop_reason"], "time_to_goal": row["time_to_goal"],
                 "max_path_deviation_from_ideal_base": deviation, "chattering_rms_above_1hz": chatter,
                 "platform_velocity_ripple_rms": ripple, "peak_axial_force": row["peak_axial_force"],
                 "platform_peak_speed": float(np.max(np.hypot(vel[:, 0], vel[:, 1]))),
                 "platform_peak_acceleration": float(np.max(np.hypot(acc[:, 0], acc[:, 1]))) if len(acc) else 0.0}
        label = row["label"][2:]
        b[label] = entry
        if label.startswith("ideal"):
            bases[row["gain"]] = {k: entry[k] for k in ("platform_peak_speed", "platform_peak_acceleration")}
    return {"a": a, "b": b, "bases": bases, "realistic_base": REALISTIC_BASE, "hw": summarise_hardware(rows)}


def summarise_hardware(rows: list[dict]) -> dict:
    """Part hw: each hardware run (part a's suspects and all together, :data:`BEYOND`, the free scene's) against
    the ideal run of its gain and scene — the path's largest departure, the chattering, the formation's violation —
    and the verdict on (a): does the LQR stop short of the goal while the relaxed team reaches it?"""
    ideal = {(r["gain"], r.get("scene", "paper_bar")): r for r in rows if r["label"] in ("a:ideal", "free:ideal")}
    out: dict = {}
    for row in rows:
        part, _, label = row["label"].partition(":")
        if part not in ("a", "hw", "free") or (part == "a" and label not in (*HARDWARE, "all together", "ideal")):
            continue
        scene = row.get("scene", "paper_bar")
        ref = ideal.get((row["gain"], scene))
        t, xi = np.asarray(row["t"]), np.asarray(row["xi"])
        dt = float(t[1] - t[0]) if len(t) > 1 else 0.01
        deviation = None
        if ref is not None and ref is not row:
            n = min(len(t), len(ref["t"]))
            deviation = float(np.max(np.linalg.norm(xi[:n] - np.asarray(ref["xi"])[:n], axis=-1)))
        dist = np.asarray(row["distance"])
        out.setdefault(f"{part}:{label}", {})[row["gain"]] = {
            "scene": scene, "stop_reason": row["stop_reason"], "stop_message": row.get("stop_message", ""),
            "time_to_goal": row["time_to_goal"], "final_goal_error": row["final_goal_error"],
            "peak_axial_force": row["peak_axial_force"], "rms_axial_force": row["rms_axial_force"],
            "peak_wrist_force": row.get("peak_wrist_force"), "max_grip_slip": row.get("max_grip_slip"),
            "max_pose_error": row.get("max_pose_error"), "max_path_deviation_from_ideal": deviation,
            "chattering_rms_above_1hz": float(np.sqrt(np.mean(np.sum((xi - _lowpass(xi, dt, 1.0)) ** 2, axis=-1)))),
            "max_formation_violation": float(np.max(np.abs(dist - dist[0]))) if dist.size else None,
            "sim_time": row["sim_time"], "wall_time": row.get("wall_time")}
    for entry in out.values():
        lqr, relaxed = entry.get("lqr"), entry.get("relaxed")
        if lqr and relaxed:
            entry["explains_a"] = bool(lqr["time_to_goal"] is None and relaxed["time_to_goal"] is not None)
    return out


def _fmt(v, scale=1.0, digits=3) -> str:
    if v is None:
        return "–"
    if isinstance(v, str):
        return v
    return f"{v * scale:.{digits}g}"


def format_markdown(result: dict) -> str:
    lines = [f"# The paper's open hypotheses — preset `{result.get('preset', '?')}`", ""]
    if result["a"]:
        lines += ["## (a) what makes the LQR team fail with the bar?", "",
                  "| imperfection | gain | stop | time to 1 cm [s] | final goal error [mm] | peak force [N] | RMS force [N] |",
                  "|---|---|---|---|---|---|---|"]
        for label, gains in result["a"].items():
            for gain, e in gains.items():
                lines.append(f"| {label} | {gain} | {e['stop_reason']} | {_fmt(e['time_to_goal'])} | "
                             f"{_fmt(e['final_goal_error'], 1000)} | {_fmt(e['peak_axial_force'])} | "
                             f"{_fmt(e['rms_axial_force'])} |")
        lines.append("")
    if result["b"]:
        lines += ["## (b) a base that cannot follow: path departure and chattering (relaxed gain)", "",
                  "| base | stop | time to 1 cm [s] | max deviation from the ideal base [mm] | chattering RMS > 1 Hz "
                  "[mm] | base velocity ripple [mm/s] | peak force [N] |", "|---|---|---|---|---|---|---|"]
        for label, e in result["b"].items():
            lines.append(f"| {label} | {e['stop_reason']} | {_fmt(e['time_to_goal'])} | "
                         f"{_fmt(e['max_path_deviation_from_ideal_base'], 1000)} | "
                         f"{_fmt(e['chattering_rms_above_1hz'], 1000)} | {_fmt(e['platform_velocity_ripple_rms'], 1000)}"
                         f" | {_fmt(e['peak_axial_force'])} |")
        lines.append("")
    if result.get("hw"):
        lines += ["## (hw) the hardware's suspects: with the bar (a, hw) and without it (free)", "",
                  "| run | gain | stop | time to 1 cm [s] | final goal error [mm] | peak / RMS force [N] | peak wrist "
                  "force [N] | max slip [mm] | max pose error [mm] | path departure from ideal [mm] | chattering "
                  "> 1 Hz [mm] | formation violation [mm] |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for label, gains in result["hw"].items():
            for gain in ("relaxed", "lqr"):
                e = gains.get(gain)
                if e is None:
                    continue
                lines.append(
                    f"| {label} | {gain} | {e['stop_reason']} | {_fmt(e['time_to_goal'])} | "
                    f"{_fmt(e['final_goal_error'], 1000)} | {_fmt(e['peak_axial_force'])} / "
                    f"{_fmt(e['rms_axial_force'])} | {_fmt(e['peak_wrist_force'])} | {_fmt(e['max_grip_slip'], 1000)} | "
                    f"{_fmt(e['max_pose_error'], 1000)} | {_fmt(e['max_path_deviation_from_ideal'], 1000)} | "
                    f"{_fmt(e['chattering_rms_above_1hz'], 1000)} | {_fmt(e['max_formation_violation'], 1000)} |")
        explained = [label for label, g in result["hw"].items() if g.get("explains_a")]
        lines += ["", "LQR short of the goal while the relaxed team reaches it: "
                  + (", ".join(explained) if explained else "none"), ""]
    if result["bases"]:
        rb = result["realistic_base"]
        lines += [f"## the base the designs ask for (ideal runs) against a realistic one ({rb['max_velocity']} m/s, "
                  f"{rb['max_acceleration']} m/s²)", "", "| gain | peak speed [m/s] | peak acceleration [m/s²] | within |",
                  "|---|---|---|---|"]
        for gain, e in result["bases"].items():
            ok = e["platform_peak_speed"] <= rb["max_velocity"] and e["platform_peak_acceleration"] <= \
                rb["max_acceleration"]
            lines.append(f"| {gain} | {e['platform_peak_speed']:.3g} | {e['platform_peak_acceleration']:.3g} | "
                         f"{'yes' if ok else 'no'} |")
        lines.append("")
    return "\n".join(lines)


def build_hypothesis_a_figure(a_rows: list[dict]):
    """``hypothesis_a.png``: the bar's internal force (left) and the worst grip point's distance to its goal (right)
    over time for each candidate of part (a); one colour per candidate (all pairwise distinct), relaxed solid, LQR
    dashed; the legend names every candidate once."""
    import matplotlib.pyplot as plt

    from experiments.figures import distinct_colours

    fig, axes = plt.subplots(1, 2, figsize=(13, 4.6))
    labels = list(dict.fromkeys(r["label"] for r in a_rows))
    colours = dict(zip(labels, distinct_colours(len(labels)), strict=True))
    named = {}  # the run whose line names its candidate in the legend: the relaxed one, else the first
    for r in a_rows:
        if r["label"] not in named or (r["gain"] == "relaxed" and named[r["label"]]["gain"] != "relaxed"):
            named[r["label"]] = r
    for r in a_rows:
        style = "-" if r["gain"] == "relaxed" else "--"
        t = np.asarray(r["t"])
        axes[0].plot(t, np.asarray(r["f_axial"]), style, lw=0.7, color=colours[r["label"]],
                     label=r["label"][2:] if named[r["label"]] is r else None)
        axes[1].plot(t, 1000 * np.asarray(r["goal_error"]), style, lw=0.8, color=colours[r["label"]])
    axes[1].axhline(10.0, color="k", lw=0.8, ls=":")
    axes[1].text(2, 11.5, "1 cm: at the goal", fontsize=8)
    axes[0].set(xlabel="time [s]", ylabel="internal force along the bar [N] (+ stretch)",
                title="(a) the bar's internal force: relaxed (solid), LQR (dashed)")
    axes[1].set(xlabel="time [s]", ylabel="worst grip point's distance to its goal [mm]", yscale="log",
                title="(a) the way to the goal, same colours")
    axes[0].legend(fontsize=7, title="imperfection (colour)", title_fontsize=7)
    fig.tight_layout()
    return fig


def _save_figure(fig, path: Path) -> None:
    """``fig`` as a PNG at ``path``, atomically, then closed."""
    import matplotlib.pyplot as plt

    from coopsim.atomic import atomic_path

    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=120, format="png")
    finally:
        plt.close(fig)


def plot(out: Path, rows: list[dict], result: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from experiments.figures import distinct_colours

    a_rows = [r for r in rows if r["label"].startswith("a:")]
    if a_rows:
        _save_figure(build_hypothesis_a_figure(a_rows), out / "hypothesis_a.png")
    hw_rows = [r for r in rows if r["label"].startswith(("hw:", "free:"))
               or r["label"][2:] in (*HARDWARE, "all together", "ideal") and r["label"].startswith("a:")]
    if result.get("hw") and hw_rows:
        plot_hardware(out / "hypotheses_hardware.png", hw_rows)
    b = result["b"]
    if b:
        fig, axes = plt.subplots(1, 2, figsize=(13, 4.6))
        labels = [k for k in b if k != "ideal (lqr)"]
        dev = [1000 * (b[k]["max_path_deviation_from_ideal_base"] or 0.0) for k in labels]
        chat = [1000 * b[k]["chattering_rms_above_1hz"] for k in labels]
        x = np.arange(len(labels))
        axes[0].bar(x - 0.2, dev, 0.4, label="max deviation from the ideal-base path [mm]")
        axes[0].bar(x + 0.2, chat, 0.4, label="chattering: RMS of the path above 1 Hz [mm]")
        axes[0].set_xticks(x, labels, rotation=30, ha="right", fontsize=7)
        axes[0].set(title="(b) relaxed gain, a base that cannot follow", ylabel="[mm]")
        axes[0].legend(fontsize=7)
        ideal = next((r for r in rows if r["label"] == "b:ideal"), None)
        if ideal is not None:
            xi0 = np.asarray(ideal["xi"])
            others = [r for r in rows if r["label"].startswith("b:") and r["gain"] == "relaxed" and r is not ideal]
            for r, colour in zip(others, distinct_colours(len(others)), strict=True):
                xi = np.asarray(r["xi"])
                n = min(len(xi), len(xi0))
                dev = 1000 * np.linalg.norm(xi[:n] - xi0[:n], axis=-1).max(axis=1)
                axes[1].plot(np.asarray(r["t"])[:n], np.maximum(dev, 1e-6), lw=0.8, color=colour,
                             label=r["label"][2:])
        axes[1].set(xlabel="time [s]", ylabel="distance from the ideal-base run [mm]", yscale="log",
                    title="(b) the grip points against the ideal base's run")
        if axes[1].get_legend_handles_labels()[0]:
            axes[1].legend(fontsize=6)
        fig.tight_layout()
        _save_figure(fig, out / "hypothesis_b.png")


def plot_hardware(path: Path, rows: list[dict]) -> None:
    """The hardware's suspects: the worst grip point's true distance to its goal over time, with the bar (left) and
    without it (right); relaxed solid, LQR dashed, one colour per suspect; a cross where a safety monitor stopped the
    team."""
    import matplotlib.pyplot as plt

    from experiments.figures import distinct_colours

    fig, axes = plt.subplots(1, 2, figsize=(13, 4.8), sharey=True)
    labels = list(dict.fromkeys(r["label"].partition(":")[2] for r in rows))
    colours = dict(zip(labels, distinct_colours(len(labels)), strict=True))
    for r in rows:
        ax = axes[1 if r.get("scene") == "paper_free" else 0]
        label = r["label"].partition(":")[2]
        colour = colours[label]
        t, err = np.asarray(r["t"]), 1000 * np.maximum(np.asarray(r["goal_error"]), 1e-4)
        ax.plot(t, err, "-" if r["gain"] == "relaxed" else "--", lw=0.9, color=colour,
                label=label if r["gain"] == "relaxed" else None)
        if r["stop_reason"] == "safety_stop" and t.size:
            ax.plot(t[-1], err[-1], "x", color=colour, ms=8, mew=2)
    for ax, title in zip(axes, ("with the bar", "without the bar (Fig. 4's experiment)"), strict=True):
        ax.axhline(10.0, color="k", lw=0.8, ls=":")
        ax.set(xlabel="time [s]", yscale="log", title=f"{title}: relaxed (solid), LQR (dashed)")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6)
    axes[0].set_ylabel("worst grip point's true distance to its goal [mm]")
    fig.tight_layout()
    _save_figure(fig, path)


if __name__ == "__main__":
    sys.exit(main())
