"""Full-record comparison, the guard of every refactor: make the reference records, change the code, make them
again, compare every array and summary value.

    python tests/golden/records.py make DIR      # 22 runs (CASES): 8 of the 9 built-ins (not ur5_panda_bar) and imperfections
                                                 # x relaxed/lqr, robustness x 2, a ramp, model errors + friction
                                                 # + random pushes; each 3 s from IC 1
    python tests/golden/records.py compare A B   # prints each difference; "differences: 0" is the pass
    python tests/golden/records.py make DIR --stream S   # the same runs with their records streamed into S/<case>
                                                         # and read back (sim.record.stream): must equal in memory

Designs are made once into DIR/designs (the fast preset, one BLAS thread) and reused, so that both sides of a
comparison run the same gains: make the second set with ``--designs A/designs``. Every record array and body pose
must be equal (NaN equal to NaN); the summaries are compared without their timings (``wall_time``,
``real_time_factor``, ``controller_us_per_step``) and ``compiled_kernels``, each read with today's keys
(:func:`sim.summary.normalise_summary`: a set made before 2026-12-24 names ``controller`` and ``scenario`` ``gain``
and ``scene``), so that a set made before the rename still compares key by key with one made after it; a key
only the second set has is a difference too.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
CASES = [(name, name, gain, {}) for name in ("paper_bar", "paper_free", "panda_bar", "three_arm_plate",
                                             "four_arm_plate", "ur5_bar", "mixed_bar", "four_arm_box")
         for gain in ("relaxed", "lqr")]
CASES += [("robust", str(ROOT / "scenarios" / "robustness.toml"), gain, {}) for gain in ("relaxed", "lqr")]
CASES += [("ramp", "paper_bar", "relaxed", {"run.ramp_time": 0.5}),
          ("modelerr", "paper_bar", "lqr", {
              "imperfections.model.link_mass_error": 0.05, "imperfections.model.payload_mass_error": 0.3,
              "imperfections.friction.arm_coulomb": 0.5, "imperfections.random_pushes.count": 2,
              "imperfections.random_pushes.window": [0.5, 2.5], "imperfections.random_pushes.force_max": 20.0,
              "imperfections.random_pushes.duration": 0.2,
              "imperfections.model.platform_acceleration_known": False}),
          ("odometry", "paper_bar", "relaxed", {
              "imperfections.odometry.drift_per_metre": 0.02, "imperfections.odometry.yaw_drift_per_metre": 0.01,
              "imperfections.odometry.random_walk_per_metre": 0.002, "imperfections.odometry.noise_position": 0.001,
              "imperfections.odometry.noise_yaw": 0.001}),
          ("platform", "four_arm_box", "relaxed", {
              "imperfections.platform.max_velocity": [0.3, 0.3, 0.3], "imperfections.platform.lag": 0.05})]


def make(out: Path, designs: Path, stream_dir: Path | None = None) -> None:
    from threadpoolctl import threadpool_limits

    from controller.io import load_design, save_design
    from controller.pipeline import run_design
    from coopsim.scenario import apply_overrides, load_scenario
    from sim.loop import run_simulation

    out.mkdir(parents=True, exist_ok=True)
    designs.mkdir(parents=True, exist_ok=True)
    for label, name, gain, overrides in CASES:
        scenario = load_scenario(name)
        if overrides:
            scenario = apply_overrides(scenario, overrides)
        path = designs / f"{scenario.team.name}.npz"
        if not path.exists():
            with threadpool_limits(1):
                save_design(path, run_design(scenario.design_config("fast")).to_design())
        stream = {} if stream_dir is None else {"stream": stream_dir / f"{label}_{gain}"}
        res = run_simulation(load_design(path), scenario, gain=gain, ic=1, duration=3.0, **stream)
        arrays = {f.name: getattr(res.record, f.name) for f in dataclasses.fields(res.record)}
        arrays.update(poses_xpos=res.poses.xpos, poses_xquat=res.poses.xquat)
        np.savez(out / f"{label}_{gain}.npz", **arrays)
        summary = {k: v for k, v in res.summary.items() if "wall" not in k and "real_time" not in k}
        (out / f"{label}_{gain}.json").write_text(json.dumps(summary, indent=1, sort_keys=True, default=str))
        print(label, gain, res.stop_reason, res.record.t.shape)


def compare(a: Path, b: Path) -> int:
    from sim.summary import normalise_summary

    bad = 0
    for f in sorted(a.glob("*.npz")):
        x, y = np.load(f), np.load(b / f.name)
        for k in x.files:
            if k not in y.files:
                print(f.name, k, "missing")
                bad += 1
            elif x[k].shape != y[k].shape or not np.array_equal(x[k], y[k], equal_nan=True):
                print(f.name, k, "DIFF", np.nanmax(np.abs(x[k] - y[k])) if x[k].shape == y[k].shape else "shape")
                bad += 1
        ja = normalise_summary(json.loads(f.with_suffix(".json").read_text()))
        jb = normalise_summary(json.loads((b / f.with_suffix(".json").name).read_text()))
        for k in ja:
            if k not in ("compiled_kernels", "controller_us_per_step") and ja[k] != jb.get(k):
                print(f.name, "summary", k, ja[k], jb.get(k))
                bad += 1
        for k in sorted(set(jb) - set(ja)):  # (e.g. an old key written beside its new name)
            print(f.name, "summary", k, "only in", b)
            bad += 1
    print("differences:", bad)
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python tests/golden/records.py", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    m = sub.add_parser("make")
    m.add_argument("out", type=Path)
    m.add_argument("--designs", type=Path, default=None, help="design folder (default OUT/designs)")
    m.add_argument("--stream", type=Path, default=None, help="stream each run's record into this folder")
    c = sub.add_parser("compare")
    c.add_argument("a", type=Path)
    c.add_argument("b", type=Path)
    args = p.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    if args.command == "make":
        make(args.out, args.designs or args.out / "designs", args.stream)
        return 0
    return compare(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
