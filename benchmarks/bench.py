"""A slice of ``coopsim bench`` against its physical limit, measured in the same minute, and where the rest goes.

    python benchmarks/bench.py [--scenarios paper_bar three_arm_plate] [--jobs 2] [--ics 0 1 2 3 4]
                               [--max-duration S] [--controllers NAME ...] [--plain-seconds 3] [--keep DIR]

Per scenario, one after the other:

1. plain ``mj_step`` of the slice's two scenes (with the object and ``Scenario.without_object``'s), contacts off as
   in the loop, from the home keyframe with its holding torques: its real-time factor, best of three readings of
   ``--plain-seconds`` each, before the bench and again after it (the better of the two is the limit's);
2. ``coopsim bench --scenarios S --samples 0 --network none --jobs J --out TMP`` (the ideal block only) as its own process: the wall
   time W from its start to its exit — interpreter start-up, imports, designs (from the design cache), the pool,
   the runs, their files, the tables;
3. the same command with ``--dry-run`` (start-up, imports, the plan with its designs; no run): its wall time;
   then one step's Pinocchio calls and impedance kernels timed on a frozen mid-run state (:func:`measure_floor_calls`);
4. one run outside the pool, relaxed from IC 0 for ``SAMPLE_SECONDS``, as a worker makes it (the record streamed,
   then ``run.npz`` and ``summary.json`` written and their checksums taken): a run's cost beyond its loop per run
   and per simulated second (building the run, reading the stream back, the files).

Printed: W; the physical limit L = Σ_runs (simulated seconds ÷ plain real-time factor of its scene) ÷ J and W ÷ L;
per controller its runs, simulated seconds and real-time factor of its loops (Σ simulated ÷ Σ loop wall, the
runs' ``wall_time``) with the ratio to the relaxed gain's on the same slice (the issue's target: ≥ 0.85); and W
split (in wall seconds: worker seconds ÷ J for what runs on the workers) into the physics (L), the control layer
(the loops' wall less the physics and the controllers), the team controllers' own time (their
``controller_us_per_step``), outside the loops (the measured per-run cost × the runs), the start-up (the dry run)
and the rest (the pool's start, workers idle at the end of the batch, what the estimate misses); and the floor: the
loops at plain ``mj_step`` plus those calls, no Python between them (what the slice would take if nothing but the
computation that keeps the records bit-identical were left), alone and with the measured parts beside the loops.
The 1-minute load
before and after each measurement is printed: on a shared machine every figure is slowed alike, the ratios less.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import resource
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

from profile_step import per_call  # benchmarks/profile_step.py, beside this file (the same timing of a call)

ROOT = Path(__file__).resolve().parents[1]
SAMPLE_SECONDS = (5.0, 20.0)
"""The durations [s] of the two sample runs that measure a run's cost beyond its loop (fixed and per second)."""


def measure_plain_rate(scenario, seconds: float) -> tuple[float, float]:
    """The real-time factors of plain ``mj_step`` on ``scenario``'s scene (contacts off), from its home keyframe:
    simulated seconds per wall second and per CPU second of this process (the best of three readings each)."""
    import copy

    import mujoco

    from sim.scene import load_scene

    scene = load_scene(scenario.team)
    model = copy.copy(scene.model)
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, scene.ids.home_key_id)
    mujoco.mj_forward(model, data)
    n = max(int(seconds / model.opt.timestep), 1)
    best = cpu_best = 0.0
    for _ in range(3):
        mujoco.mj_resetDataKeyframe(model, data, scene.ids.home_key_id)
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(n):
            mujoco.mj_step(model, data)
        best = max(best, n * model.opt.timestep / (time.perf_counter() - t0))
        cpu_best = max(cpu_best, n * model.opt.timestep / max(time.process_time() - c0, 1e-9))
    return best, cpu_best


def measure_run_overhead(scenario) -> tuple[float, float]:
    """(fixed [s], per simulated second [s/s]) of a run's wall time beyond its loop, from two relaxed runs of
    :data:`SAMPLE_SECONDS` made as a worker makes one (streamed, files written, checksums taken)."""
    from experiments.design import find_cached_design_dir, obtain_design
    from sim.loop import run_simulation
    from sim.record.files import write_run_files
    from sim.record.stream import STREAM_DIR

    cfg = scenario.design_config("fast")
    design = obtain_design(cfg, find_cached_design_dir(cfg))[0]
    extra = []
    for seconds in SAMPLE_SECONDS:
        with tempfile.TemporaryDirectory(prefix="coopsim_bench_sample_") as tmp:
            t0 = time.perf_counter()
            result = run_simulation(design, scenario, gain="relaxed", duration=seconds, stop_when_settled=False,
                                    stream=Path(tmp) / STREAM_DIR)
            out = Path(tmp) / "files"
            out.mkdir()
            write_run_files(out, result, rrd=False)
            for f in out.iterdir():
                hashlib.sha256(f.read_bytes()).hexdigest()
            extra.append(time.perf_counter() - t0 - result.summary["wall_time"])
    (s0, s1), (e0, e1) = SAMPLE_SECONDS, extra
    per_second = max((e1 - e0) / (s1 - s0), 0.0)
    return max(e0 - per_second * s0, 0.0), per_second


def measure_floor_calls(scenario, reps: int = 5000) -> float:
    """[µs] one step's Pinocchio calls and impedance kernels (sense, forwardKinematics, computeJointJacobians, the
    grip kinematics and the linear middle, rnea, the torque tail), each the best of 5 blocks of ``reps`` calls on a
    frozen mid-run state of the relaxed gain (t = 2 s): the loop's work that no change leaving the records
    bit-identical can remove (benchmarks/profile_step.py times them the same way)."""
    import pinocchio as pin

    from experiments.design import find_cached_design_dir, obtain_design
    from sim.loop import _Run, load_plant

    cfg = scenario.design_config("fast")
    design = obtain_design(cfg, find_cached_design_dir(cfg))[0]
    run = _Run(design, scenario, scenario.run.replace(duration=2.0, stop_when_settled=False), "relaxed", 0,
               load_plant(scenario.team), ())
    run.execute(None)
    layer = run.layer
    layer.step(run.sense.measured, run.actuate.computed)
    d = layer.impedance_data
    model, data, q, v, s = layer.model, d.pin, d.q, d.v, d.arrays
    calls = (lambda: layer._sense(s), lambda: pin.forwardKinematics(model, data, q, v, d.a_fk),
             lambda: pin.computeJointJacobians(model, data), lambda: (layer._kinematics(s), layer._middle(s)),
             lambda: pin.rnea(model, data, q, v, d.a_id), lambda: layer._tail(s))
    return sum(per_call(fn, reps) for fn in calls)


def run_bench(args, scenario_name: str, out: Path, dry_run: bool) -> tuple[float, float]:
    """The wall time [s] of ``coopsim bench`` on the slice, as its own process (start to exit), and the CPU time [s]
    of that process and its workers (user + system, ``RUSAGE_CHILDREN``)."""
    cmd = [sys.executable, "-m", "experiments.cli", "bench", "--scenarios", scenario_name, "--samples", "0",
           "--network", "none", "--jobs", str(args.jobs), "--out", str(out)]  # the ideal block only
    if args.ics:
        cmd += ["--ics", *map(str, args.ics)]
    if args.max_duration:
        cmd += ["--max-duration", str(args.max_duration)]
    if args.controllers:
        cmd += ["--controllers", *args.controllers]
    if dry_run:
        cmd.append("--dry-run")
    t0, r0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)  # the repository's results/designs
    wall, r1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} exited {done.returncode}:\n{done.stderr[-2000:]}")
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def load() -> str:
    return f"{os.getloadavg()[0]:.1f}"


def report_slice(args, scenario_name: str, keep: Path | None) -> None:
    import pandas as pd

    from coopsim.scenario import load_scenario

    scenario = load_scenario(scenario_name)
    scenes = {"object": scenario, "free": scenario.without_object()}
    loads = [load()]
    before = {k: measure_plain_rate(s, args.plain_seconds) for k, s in scenes.items()}
    loads.append(load())
    with tempfile.TemporaryDirectory(prefix="coopsim_bench_slice_") as tmp:
        out = (keep / scenario_name) if keep else Path(tmp) / "bench"
        wall, cpu = run_bench(args, scenario_name, out, dry_run=False)
        loads.append(load())
        rows = pd.read_parquet(out / "results.parquet")
    after = {k: measure_plain_rate(s, args.plain_seconds) for k, s in scenes.items()}
    loads.append(load())
    with tempfile.TemporaryDirectory(prefix="coopsim_bench_dry_") as tmp:
        start_up = run_bench(args, scenario_name, Path(tmp) / "bench", dry_run=True)[0]
    fixed, per_second = measure_run_overhead(scenario)
    floor_us = measure_floor_calls(scenario)
    loads.append(load())
    rate = {k: max(before[k][0], after[k][0]) for k in scenes}
    cpu_rate = {k: max(before[k][1], after[k][1]) for k in scenes}
    rows = rows[rows["status"] == "ok"] if "status" in rows else rows
    scene_kind = ["free" if s == "free" else "object" for s in rows["scene"]]
    physics = sum(t / rate[k] for t, k in zip(rows["sim_time"], scene_kind, strict=True))
    physics_cpu = sum(t / cpu_rate[k] for t, k in zip(rows["sim_time"], scene_kind, strict=True))
    loops = float(rows["wall_time"].sum())
    us = rows["controller_us_per_step"].fillna(0.0)
    controllers = float((us * rows["steps"]).sum()) * 1e-6
    outside = fixed * len(rows) + per_second * float(rows["sim_time"].sum())
    J = args.jobs
    limit = physics / J
    print(f"\n== {scenario_name}: `coopsim bench --scenarios {scenario_name} --samples 0 --jobs {J}"
          f"{' --ics ' + ' '.join(map(str, args.ics)) if args.ics else ''}"
          f"{f' --max-duration {args.max_duration:g}' if args.max_duration else ''}` — {len(rows)} runs, "
          f"{rows['sim_time'].sum():,.0f} s simulated; 1-min load {' / '.join(loads)} (before the plain steps, "
          f"after them, after the bench, after the plain steps again, at the end; {os.cpu_count()} cores)")
    for k in scenes:
        print(f"plain mj_step, {k:<6} scene: {before[k][0]:6.1f}x / {after[k][0]:6.1f}x real time before / after "
              f"the bench ({rate[k]:.1f}x used; per CPU second {cpu_rate[k]:.1f}x)")
    object_rule = float(rows["sim_time"].sum()) / rate["object"] / J
    print(f"wall time {wall:7.1f} s; physical limit {limit:7.1f} s (the simulated seconds / plain mj_step of each "
          f"run's scene / {J} workers); wall / limit {wall / limit:.2f}")
    print(f"the issue's rule (the object scene's rate for every run): limit {object_rule:7.1f} s; wall / limit "
          f"{wall / object_rule:.2f}")
    print(f"CPU time {cpu:7.1f} s (the command and its workers); the physics in CPU time {physics_cpu:7.1f} s; "
          f"CPU / physics {cpu / physics_cpu:.2f} (a loaded machine inflates this ratio less than the wall's)")
    floor_loops = sum(t / rate[k] + round(t / 1e-3) * floor_us * 1e-6
                      for t, k in zip(rows["sim_time"], scene_kind, strict=True)) / J
    beside = wall - (loops / J) - start_up  # what is not the loops: the pool, the runs' setup and files, the tables
    print(f"floor: the loops at plain mj_step + the step's Pinocchio calls and impedance kernels ({floor_us:.2f} us a "
          f"step) take {floor_loops:.1f} s per worker: {floor_loops / object_rule:.2f} x the issue's limit; with this "
          f"run's start-up ({start_up:.1f} s) and the rest beside the loops ({beside:.1f} s) "
          f"{(floor_loops + start_up + beside) / object_rule:.2f} x")
    relaxed = None
    table = defaultdict(lambda: [0, 0.0, 0.0])
    for c, t, w in zip(rows["controller"], rows["sim_time"], rows["wall_time"], strict=True):
        table[c][0] += 1
        table[c][1] += t
        table[c][2] += w
    if "relaxed" in table:
        relaxed = table["relaxed"][1] / table["relaxed"][2]
    print(f"{'controller':<18} {'runs':>5} {'simulated [s]':>14} {'loop RTF':>9} {'/ relaxed':>10}")
    for c, (n, t, w) in table.items():
        rtf = t / w
        print(f"{c:<18} {n:>5} {t:>14,.0f} {rtf:>9.1f} {rtf / relaxed if relaxed else float('nan'):>10.2f}")
    parts = [("physics (the limit)", limit), ("control layer (loops - physics - controllers)",
                                               (loops - physics - controllers) / J),
             ("team controllers' own time", controllers / J),
             (f"outside the loops ({fixed * 1e3:.0f} ms a run + {per_second * 1e3:.1f} ms per simulated s)",
              outside / J),
             ("start-up, imports, plan, designs (the --dry-run)", start_up)]
    rest = wall - sum(v for _, v in parts)
    print("where the wall time goes [s]:")
    for name, value in [*parts, ("the rest (pool start, idle workers at the end, misestimates)", rest)]:
        print(f"  {name:<62} {value:8.1f}  {100 * value / wall:5.1f} %")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenarios", nargs="+", default=["paper_bar"])
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--ics", type=int, nargs="+", default=None, help="initial conditions (default the bench's: all)")
    p.add_argument("--max-duration", type=float, default=None, help="bound every run [s] (default the bench's)")
    p.add_argument("--controllers", nargs="+", default=None, help="default the bench's: every built-in")
    p.add_argument("--plain-seconds", type=float, default=3.0, help="simulated seconds per plain reading")
    p.add_argument("--keep", type=Path, default=None, help="keep the bench's output in DIR/<scenario>")
    args = p.parse_args(argv)
    here = str(Path(__file__).resolve().parent)
    sys.path[:] = [x for x in sys.path if str(Path(x or ".").resolve()) != here]  # benchmarks/sim.py is not sim
    sys.modules.pop("sim", None)
    from experiments.threads import limit_blas_threads

    limit_blas_threads(1)
    for name in args.scenarios:
        report_slice(args, name, args.keep)
    return 0


if __name__ == "__main__":
    sys.exit(main())
