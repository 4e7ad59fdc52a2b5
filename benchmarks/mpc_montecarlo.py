"""The bench's paper_bar Monte Carlo for ``mpc`` told each sample's base limit (the governed gains' rule), in one
process.

    python benchmarks/mpc_montecarlo.py [--samples N] [--controllers mpc ...] [--param KEY=VALUE ...]

``coopsim bench`` tells ``mpc`` the limits as it tells a governed gain (experiments.bench.tell_limits); this runs
the same samples in one process (sweeps/robustness.toml: its fixed overrides and its first N random draws, drawn as
``coopsim bench --samples N`` draws them), the same bound (the longest linear bound, ≈ 180 s) and seed, with
``[limits]`` as the bench sets them: base velocity = the sample's true ``imperfections.platform.max_velocity``, base
acceleration :data:`experiments.bench.GOVERNED_ACCELERATION`, so that the MPC's own parameters can be varied.
``relaxed`` (a design gain) is run as in the bench,
unlimited. ``--param`` sets an mpc parameter (``relieve_squeeze=false``, ``relief_time=0.5``). Prints one line per
run (stop reason, time to the goal, RMS/peak edge force, the MPC's update time) and per controller the share ending
normally and at the goal (the bench's definitions: experiments/bench_report.py), the update time mean and worst.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
import tomllib
from pathlib import Path

from controller.registry import LINEAR_GAINS, ControllerSpec
from coopsim.scenario import apply_overrides
from experiments.bench import MC_FILE, _Designs, bound_durations, tell_limits
from experiments.design import design_cache_dir
from experiments.sweep import iterate_points, read_sweep
from experiments.threads import limit_blas_threads


def _parse_param(text: str) -> tuple[str, object]:
    key, _, value = text.partition("=")
    return key, tomllib.loads(f"v = {value}")["v"]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--samples", type=int, default=40)
    p.add_argument("--first", type=int, default=0, help="the first sample (0-based)")
    p.add_argument("--controllers", nargs="+", default=["mpc"])
    p.add_argument("--param", action="append", default=[], help="an mpc parameter, KEY=VALUE (TOML value)")
    args = p.parse_args(argv)
    limit_blas_threads(1)  # as the bench's workers
    here = str(Path(__file__).resolve().parent)
    sys.path[:] = [x for x in sys.path if str(Path(x or ".").resolve()) != here]  # benchmarks/sim.py is not sim
    from sim.loop import STOP_REASONS, run_simulation

    # the draws depend on the sample count (as the bench's --samples): draw first + samples, run from first on
    spec = dataclasses.replace(read_sweep(MC_FILE), samples=args.first + args.samples)
    base = spec.scenarios[0]
    designs = _Designs(spec.preset, design_cache_dir(), print)
    params = tuple(sorted(_parse_param(t) for t in args.param))
    fixed = dict(spec.overrides)
    totals: dict[str, list] = {c: [] for c in args.controllers}
    for k, point in enumerate(iterate_points(spec)):
        if k < args.first:
            continue
        values = {**fixed, **point}
        _, _, design = designs.obtain(apply_overrides(base, values), spec.preset)
        bounds = bound_durations(design, args.controllers, list(spec.ics), None)
        v = values["imperfections.platform.max_velocity"]
        for name in args.controllers:
            if name in LINEAR_GAINS:
                scenario, choice = apply_overrides(base, values), name
            else:
                told = tell_limits(values)
                scenario = apply_overrides(base, {**values, **told})
                choice = ControllerSpec(name, params)
            t0 = time.perf_counter()
            res = run_simulation(design, scenario, controller=choice, ic=spec.ics[0], duration=bounds[name],
                                 seed=base.run.seed)
            s, ok = res.summary, not STOP_REASONS[res.stop_reason]
            report = s.get("controller_report") or {}
            totals[name].append((ok, ok and s.get("time_to_goal") is not None, report))
            print(f"p{k:04d} {name:8s} v={v:.2f} m/s payload_err={values['imperfections.model.payload_mass_error']:+.2f} "
                  f"kg: {res.stop_reason:14s} t={res.record.t[-1]:6.1f} s goal={s.get('time_to_goal')} "
                  f"RMS/peak F={s.get('rms_axial_force', float('nan')):.3f}/{s.get('peak_axial_force', float('nan')):.2f} N "
                  f"upd={report.get('mean_update_ms', float('nan')):.1f}/{report.get('worst_update_ms', float('nan')):.1f} "
                  f"ms fails={report.get('failed_solves')} [{time.perf_counter() - t0:.0f} s]", flush=True)
    for name, rows in totals.items():
        n = len(rows)
        reports = [r for _, _, r in rows if r]
        line = (f"{name}: {n} samples, ok {100.0 * sum(o for o, _, _ in rows) / n:.0f} %, at goal "
                f"{100.0 * sum(g for _, g, _ in rows) / n:.0f} %")
        if reports:
            updates = sum(r["updates"] for r in reports)
            mean = sum(r["mean_update_ms"] * r["updates"] for r in reports) / max(1, updates)
            line += (f"; update mean {mean:.1f} ms, worst {max(r['worst_update_ms'] for r in reports):.1f} ms "
                     f"(its CPU time at most {max(r.get('worst_update_cpu_ms', float('nan')) for r in reports):.1f} "
                     f"ms), failed solves {sum(r['failed_solves'] for r in reports)}")
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
