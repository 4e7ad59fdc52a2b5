"""The MuJoCo tuning of the baselines: their named gains over a small grid on the ideal paper_bar / paper_free runs.

    python -m experiments.tune_baselines                         # the sweep (IC 0 and 1), one table per controller
    python -m experiments.tune_baselines --final                 # the defaults, 5 ICs, both scenes
    python -m experiments.tune_baselines --controllers rigid --ics 0 1 2 3 4 --json out.json

This is the record of what was tried (``docs/baselines.md`` holds its tables). Each configuration (a controller and
its parameters, the rest at their defaults) runs from each IC in each scene, the fast design, the ideal run (no
imperfection, ``ramp_time`` 0). Per run, from ``SimResult.summary``: the stop reason, the time to the goal
(``settle_tol`` 1 cm), the internal force along the bar from the sensors and the truth (peak and RMS over every 1 ms
step), the formation error (the free scene's figure: max |‖ξ_1 − ξ_2‖ − 0.56 m|), the peak torque ÷ limit; the effort
∫‖τ‖² dt (trapezoid over the record's rows) [N²·m²·s]; the controller's own cost, µs per ``compute_input`` (timed
around the call in the loop) and the loop's µs per step.

A configuration's row is its worst over the ICs (largest force, error, time, ratio; ``never`` if an IC does not reach
the goal; ``ok`` only if every run ended normally). The criterion that picks among a controller's configurations
(:func:`pick`): every run ends normally and peak torque ÷ limit < 1 (in every scene run, imperfect ones too); then,
if some configuration reaches the goal from every IC within ``--pace`` (25 s: the relaxed design's ≈ 20 s and a
margin), only those; among them the smallest worst RMS internal force along the bar (truth) with the object, then the
smallest formation error without it; a configuration within 2 % of the defaults' RMS force does not replace them (:data:`TIE`). Two steps beyond it are
the tuner's, recorded by runs of this script too (docs/baselines.md): the force feedbacks' gains checked with
``--scenes scenarios/robustness.toml --ics 0 --duration 12`` (the ideal run has no delay and no noise, and favours
the largest gains), and the update rate (``--only rate_hz``): the lowest rate within 5 % of the 1 kHz RMS force and
10 % of its peak.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

#: the sweep: controller → configurations (parameter overrides of its defaults; ``{}`` = the defaults), and for each
#: whether it runs in the free scene too (the force feedbacks read ~0 N without an object: only their defaults do)
FORCE_GRID = [{"kp": kp, "ki": ki} for kp in (0.0, 1.0, 2.0, 4.0, 8.0) for ki in (0.0, 20.0, 80.0)]
RATES = [{"rate_hz": r} for r in (500.0, 250.0, 100.0)]
GRIDS: Mapping[str, list[dict]] = {
    "lqr_force": FORCE_GRID + [{"max_integral": 5.0}, {"motion_gain": "relaxed"}] + RATES,
    "rigidity_force": FORCE_GRID + [{"motion_gain": "relaxed"}] + RATES,
    "rigid": [{"q_position": q, "q_yaw": q, "k_anchor": k} for q in (0.01, 0.0256, 0.0625) for k in (0.0, 2.0, 10.0)]
    + RATES,
    "leader_follower": [{"r_velocity": r, "k_follow": k} for r in (10.0, 25.0, 100.0) for k in (2.0, 5.0, 20.0)]
    + [{"turn_time": 1.0}, {"turn_time": 8.0}]
    + [{"r_velocity": r, "turn_time": 1.0} for r in (10.0, 40.0, 60.0)] + [{"r_velocity": 40.0}, {"r_velocity": 60.0}]
    + RATES,
}
FREE_ONLY_DEFAULTS = ("lqr_force", "rigidity_force")
SCENES = ("paper_bar", "paper_free")
NOT_CANDIDATES = ("motion_gain",)
"""Parameters whose rows are shown but not picked: ``motion_gain = relaxed`` makes ``lqr_force`` the relaxed design plus
force feedback, another controller than the LQR-motion baseline it stands for."""
TIE = 0.02
"""Relative difference of the worst RMS force below which two configurations tie (the defaults are kept)."""


@dataclass(frozen=True)
class Run:
    """One run's figures (see the module docstring; SI units)."""

    controller: str
    params: str
    scene: str
    ic: int
    stop_reason: str
    failed: bool
    time_to_goal: float | None
    final_goal_error: float
    peak_force: float
    rms_force: float
    peak_force_true: float | None
    rms_force_true: float | None
    formation_error: float
    peak_torque_ratio: float
    effort: float
    us_per_update: float
    us_per_step: float
    sim_time: float


class TimedController:
    """A TeamController that times its inner controller's ``compute_input`` [s in total, calls]."""

    def __init__(self, inner) -> None:
        self.inner, self.name, self.rate_hz = inner, inner.name, inner.rate_hz
        self.seconds, self.calls = 0.0, 0

    def reset(self, team) -> None:
        self.seconds, self.calls = 0.0, 0
        self.inner.reset(team)

    def compute_input(self, obs):
        t0 = time.perf_counter()
        u = self.inner.compute_input(obs)
        self.seconds += time.perf_counter() - t0
        self.calls += 1
        return u


def describe_params(params: Mapping[str, Any]) -> str:
    return ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in params.items()) or "defaults"


def compute_effort(t: np.ndarray, tau: np.ndarray) -> float:
    """∫‖τ‖² dt [N²·m²·s] over the recorded rows (trapezoid); ``tau`` (T, N, J)."""
    if len(t) < 2:
        return 0.0
    sq = (np.asarray(tau, float).reshape(len(t), -1) ** 2).sum(axis=1)
    return float(np.sum(0.5 * (sq[1:] + sq[:-1]) * np.diff(t)))


class Bench:
    """The designs, plants and frame maps of the two scenes, made once; :meth:`run` runs one configuration."""

    def __init__(self, scenes: Sequence[str] = SCENES, preset: str = "fast") -> None:

        from coopsim.scenario import load_scenario
        from experiments.design import find_cached_design_dir, obtain_design
        from sim.loop import load_plant, map_design_gains

        self.scenes, self.designs, self.gains = {}, {}, {}
        for name in scenes:
            scenario = load_scenario(name)
            cfg = scenario.design_config(preset)
            design, _ = obtain_design(cfg, find_cached_design_dir(cfg))
            self.scenes[name], self.designs[name] = scenario, design
            self.gains[name] = map_design_gains(design, load_plant(scenario))  # the loop's frame map

    def run(self, target: str, params: Mapping[str, Any], scene: str, ic: int, duration: float) -> Run:
        from controller.registry import LINEAR_GAINS, load_controller
        from sim.loop import run_simulation

        design, scenario = self.designs[scene], self.scenes[scene]
        timed = None
        if target in LINEAR_GAINS:
            result = run_simulation(design, scenario, gain=target, ic=ic, duration=duration)
        else:
            timed = TimedController(load_controller(target).build(dict(params), gains=self.gains[scene]))
            result = run_simulation(design, scenario, controller=timed, ic=ic, duration=duration)
        s, rec = result.summary, result.record
        return Run(controller=target, params=describe_params(params), scene=scene, ic=ic,
                   stop_reason=s["stop_reason"], failed=bool(s["failed"]), time_to_goal=s["time_to_goal"],
                   final_goal_error=float(max(s["final_goal_error"])), peak_force=s["peak_axial_force"],
                   rms_force=s["rms_axial_force"], peak_force_true=s["peak_axial_force_true"],
                   rms_force_true=s["rms_axial_force_true"], formation_error=s["max_formation_error"],
                   peak_torque_ratio=float(max(s["peak_torque_ratio"])), effort=compute_effort(rec.t, rec.tau),
                   us_per_update=1e6 * timed.seconds / max(timed.calls, 1) if timed else 0.0,
                   us_per_step=1e6 * s["wall_time"] / max(s["steps"], 1), sim_time=s["sim_time"])


def _worst(values: Iterable[float | None]) -> float | None:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return max(vals) if vals else None


def summarise(runs: Sequence[Run]) -> dict[str, Any]:
    """A configuration's worst over its runs in one scene (see the module docstring)."""
    ttg = [r.time_to_goal for r in runs]
    return {"n": len(runs), "ok": all(not r.failed for r in runs),
            "stops": ",".join(sorted({r.stop_reason for r in runs})),
            "time_to_goal": None if any(t is None for t in ttg) else max(ttg),
            "goal_error": _worst(r.final_goal_error for r in runs),
            "peak_force": _worst(r.peak_force for r in runs), "rms_force": _worst(r.rms_force for r in runs),
            "peak_force_true": _worst(r.peak_force_true for r in runs),
            "rms_force_true": _worst(r.rms_force_true for r in runs),
            "formation_error": _worst(r.formation_error for r in runs),
            "torque_ratio": _worst(r.peak_torque_ratio for r in runs), "effort": _worst(r.effort for r in runs),
            "us_update": float(np.mean([r.us_per_update for r in runs])),
            "us_step": float(np.mean([r.us_per_step for r in runs]))}


def pick(rows: Mapping[str, Mapping[str, dict]], pace: float) -> str | None:
    """The configuration (its description) picked by the module docstring's criterion among ``rows``
    (configuration → scene → :func:`summarise`), or None if none is admissible."""
    def admissible(by_scene):
        return all(s["ok"] and (s["torque_ratio"] or 0.0) < 1.0 for s in by_scene.values())

    def at_pace(by_scene):
        return all(s["time_to_goal"] is not None and s["time_to_goal"] <= pace for s in by_scene.values())

    cands = {k: v for k, v in rows.items() if admissible(v) and "paper_bar" in v
             and not any(k.startswith(f"{name}=") or f", {name}=" in k for name in NOT_CANDIDATES)}
    paced = {k: v for k, v in cands.items() if at_pace(v)}
    cands = paced or cands
    if not cands:
        return None

    def key(item):
        by_scene = item[1]
        free = by_scene.get("paper_free")
        return (by_scene["paper_bar"]["rms_force_true"], free["formation_error"] if free else 0.0)
    best = min(cands.items(), key=key)
    # a tie (within TIE of the best RMS force: below the run-to-run spread of the ICs) keeps the current defaults
    if "defaults" in cands and key(("defaults", cands["defaults"]))[0] <= (1.0 + TIE) * key(best)[0]:
        return "defaults"
    return best[0]


def _fmt(v, spec: str = ".3f") -> str:
    if v is None:
        return "never" if spec == "ttg" else "–"
    if spec == "ttg":
        return f"{v:.1f}"
    return format(v, spec)


HEADER = ("| controller | parameters | scene | ends | at the goal [s] | goal error [mm] | peak F [N] | RMS F [N] | "
          "peak F true [N] | RMS F true [N] | formation error [mm] | τ/limit | effort [kN²m²s] | µs/update | "
          "µs/step |\n|" + "---|" * 15)


def format_row(controller: str, params: str, scene: str, s: dict) -> str:
    ends = "ok" if s["ok"] else s["stops"]
    return (f"| {controller} | {params} | {scene} | {ends} | {_fmt(s['time_to_goal'], 'ttg')} | "
            f"{_fmt(1e3 * s['goal_error'], '.1f')} | {_fmt(s['peak_force'], '.2f')} | {_fmt(s['rms_force'])} | "
            f"{_fmt(s['peak_force_true'], '.2f')} | {_fmt(s['rms_force_true'])} | "
            f"{_fmt(1e3 * s['formation_error'], '.1f')} | {_fmt(s['torque_ratio'], '.2f')} | "
            f"{_fmt(1e-3 * s['effort'], '.1f')} | {_fmt(s['us_update'], '.0f')} | {_fmt(s['us_step'], '.0f')} |")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--controllers", nargs="+", default=list(GRIDS), help=f"default: {' '.join(GRIDS)}")
    p.add_argument("--ics", nargs="+", type=int, default=None, help="default: 0 1 (sweep), 0..4 (--final)")
    p.add_argument("--scenes", nargs="+", default=list(SCENES),
                   help="built-in names or TOML files of the paper's team (e.g. scenarios/robustness.toml: the "
                        "imperfections); default: paper_bar paper_free")
    p.add_argument("--final", action="store_true", help="only the defaults (and the linear gains as peers)")
    p.add_argument("--duration", type=float, default=30.0, help="simulated seconds per run (stops when settled)")
    p.add_argument("--pace", type=float, default=25.0, help="the criterion's time to the goal [s]")
    p.add_argument("--only", nargs="+", default=None, metavar="PARAMETER",
                   help="only the defaults and the grid's rows that set one of these parameters (e.g. rate_hz)")
    p.add_argument("--json", default=None, help="also write every run's figures here (atomically)")
    args = p.parse_args(argv)
    from experiments.threads import limit_blas_threads

    limit_blas_threads(1)
    ics = args.ics if args.ics is not None else ([0, 1, 2, 3, 4] if args.final else [0, 1])
    bench = Bench(args.scenes)
    runs: list[Run] = []
    load0, wall0 = os.getloadavg()[0], time.perf_counter()
    print(f"# load {load0:.2f}; ICs {ics}; {args.duration:g} s per run (stops when settled); pace {args.pace:g} s")
    targets = (["relaxed", "lqr"] if args.final else []) + args.controllers
    for target in targets:
        configs = [{}] if args.final or target not in GRIDS else [{}] + GRIDS[target]
        if args.only:
            configs = [c for c in configs if not c or any(key in c for key in args.only)]
        table: dict[str, dict[str, dict]] = {}
        lines = []
        for params in configs:
            desc = describe_params(params)
            scenes = [sc for sc in args.scenes
                      if sc != "paper_free" or not params or target not in FREE_ONLY_DEFAULTS]
            for scene in scenes:
                these = [bench.run(target, params, scene, ic, args.duration) for ic in ics]
                runs += these
                table.setdefault(desc, {})[scene] = s = summarise(these)
                lines.append(format_row(target, desc, scene, s))
        print(f"\n## {target}\n\n{HEADER}")
        print("\n".join(lines), flush=True)
        if len(table) > 1:
            print(f"\npicked ({target}): {pick(table, args.pace)}")
    print(f"\n# {len(runs)} runs in {time.perf_counter() - wall0:.0f} s; load {load0:.2f} → {os.getloadavg()[0]:.2f}")
    if args.json:
        from coopsim.atomic import write_json_atomic

        write_json_atomic(args.json, [dataclasses.asdict(r) for r in runs])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
