"""Speed of the 1 kHz loop against plain ``mj_step`` on the same scene, in one run.

    python benchmarks/sim.py [--scenario paper_bar|three_arm_plate|...] [--design FILE] [--duration 10] [--repeats 3]

Prints, per measurement, the best (and median) over ``--repeats`` interleaved repetitions, so that another process
on the machine disturbs all of them alike:

- plain ``mj_step`` from the home pose with the keyframe's holding torques: steps/s and real-time factor, with
  collision detection off as in the loop (``RunSettings.contacts=False``: nothing touches the floor in a normal run)
  and, for reference, on;
- the full loop (Pinocchio impedance + platform law + ``mj_step``), recording off (``RunSettings.record=False``: the
  checks still run every 10 steps) and on (rows every 10 steps, then ``run.npz``, ``run.rrd`` and ``summary.json``
  written to a temporary directory; the writing is timed and included);
- the full loop with the record streamed to disk as it goes (``run_simulation(stream=...)``, as ``coopsim simulate``
  runs it: a flush every 1000 steps);
- their ratios to plain ``mj_step``, the control layer's cost per step, (1/loop_off − 1/plain) [µs], and
  recording's, (1/loop_on_with_files − 1/loop_off) [µs], split into the rows in the loop, ``run.npz`` with
  ``summary.json`` (timed apart, ``write_run(..., rrd=False)``) and ``run.rrd``, with each file's cost per run
  [ms] (a fixed cost per file is most of it: divide by the steps of another duration to see it there), and the
  process's CPU time writing them (all threads: rerun writes from its own; under load the wall time also holds
  the waits for them);
- ``run_simulation`` outside its loop (building the run, and the record, summary and shapes after it) [ms];
- the machine's 1-minute load average before and after (another busy core slows every measurement).

Without ``--design`` it designs the scenario's ``fast`` design in-process first (~1–6 s). One BLAS thread, like the command-line
tools. The loop uses the relaxed gain from initial condition 0 for ``--duration`` simulated seconds (no early stop).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import mujoco

from experiments.threads import limit_blas_threads


def _plain_steps_per_s(scene_name: str, n_steps: int, contacts: bool) -> float:
    from sim.scene import load_scene

    scene = load_scene(scene_name)
    model = scene.model
    if not contacts:
        model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    data = scene.make_data()
    t0 = time.perf_counter()
    for _ in range(n_steps):
        mujoco.mj_step(model, data)
    return n_steps / (time.perf_counter() - t0)


def _loop_run(design, scene: str, duration: float, record: bool, stream: bool = False) -> dict[str, float]:
    """One run's wall times [s]: ``loop`` (the loop itself), ``outside`` (the rest of ``run_simulation``), and
    with ``record``, ``files`` (``write_run``: run.npz, run.rrd, summary.json) and ``npz`` (``write_run`` without
    the .rrd, into another folder); and its ``steps``. ``stream``: the record streamed to a temporary folder as the
    run goes (as ``coopsim simulate`` does), no files written after it."""
    from coopsim.scenario import load_scenario
    from sim.loop import run_simulation
    from sim.record.files import write_run

    scenario = load_scenario(scene)
    if stream:
        with tempfile.TemporaryDirectory(prefix="coopsim_bench_") as tmp:
            result = run_simulation(design, scenario, gain="relaxed", duration=duration, stop_when_settled=False,
                                    stream=Path(tmp) / "run.partial")
        return {"loop": result.summary["wall_time"], "steps": result.summary["steps"]}
    t0 = time.perf_counter()
    result = run_simulation(design, scenario, gain="relaxed", duration=duration, stop_when_settled=False,
                            record=record)
    loop_wall = result.summary["wall_time"]  # the loop itself, without setting up the run
    out = {"loop": loop_wall, "outside": time.perf_counter() - t0 - loop_wall, "files": 0.0, "npz": 0.0,
           "files_cpu": 0.0, "npz_cpu": 0.0, "steps": result.summary["steps"]}
    if record:
        for key, rrd in (("files", True), ("npz", False)):
            with tempfile.TemporaryDirectory(prefix="coopsim_bench_") as tmp:
                t0, c0 = time.perf_counter(), time.process_time()
                write_run(Path(tmp), result, rrd=rrd)
                out[key], out[key + "_cpu"] = time.perf_counter() - t0, time.process_time() - c0
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--design", type=Path, default=None, help="design.npz (default: design the fast preset now)")
    p.add_argument("--scenario", "--scene", dest="scene", default="paper_bar",
                   help="a built-in scenario (default paper_bar; bar and free are the paper's aliases)")
    p.add_argument("--duration", type=float, default=10.0, help="simulated seconds per loop run (default 10)")
    p.add_argument("--repeats", type=int, default=3, help="interleaved repetitions (default 3)")
    args = p.parse_args(argv)
    limit_blas_threads(1)
    here = str(Path(__file__).resolve().parent)
    sys.path[:] = [x for x in sys.path if str(Path(x or ".").resolve()) != here]  # this file is named sim.py too
    sys.modules.pop("sim", None)

    from controller.io import load_design
    from sim.loop import load_plant

    if args.design is None:
        from controller.pipeline import run_design
        from coopsim.scenario import load_scenario

        design = run_design(load_scenario(args.scene).design_config("fast")).to_design()
    else:
        design = load_design(args.design)
    load_plant(args.scene)  # scene and Pinocchio twin loaded once, outside the timings
    n_steps = int(round(args.duration * 1000))
    load_before = os.getloadavg()[0]
    plain, plain_contacts, off, on, on_total = [], [], [], [], []
    runs_off, runs_on, streamed = [], [], []
    for _ in range(args.repeats):
        plain.append(_plain_steps_per_s(args.scene, n_steps, contacts=False))
        plain_contacts.append(_plain_steps_per_s(args.scene, n_steps, contacts=True))
        runs_off.append(_loop_run(design, args.scene, args.duration, record=False))
        runs_on.append(_loop_run(design, args.scene, args.duration, record=True))
        off.append(runs_off[-1]["steps"] / runs_off[-1]["loop"])
        on.append(runs_on[-1]["steps"] / runs_on[-1]["loop"])
        on_total.append(runs_on[-1]["steps"] / (runs_on[-1]["loop"] + runs_on[-1]["files"]))
        run = _loop_run(design, args.scene, args.duration, record=True, stream=True)
        streamed.append(run["steps"] / run["loop"])

    dt = 1e-3

    def line(name: str, values: list[float]) -> str:
        best, med = max(values), statistics.median(values)
        return (f"{name:<44} {best:9.0f} steps/s  {best * dt:5.1f}x real time  (median {med:8.0f}, "
                f"{med * dt:5.1f}x)")

    print(f"scene {args.scene}, {n_steps} steps of 1 ms per run, best of {args.repeats} interleaved repetitions; "
          f"1-min load average {load_before:.2f} before, {os.getloadavg()[0]:.2f} after ({os.cpu_count()} cores)")
    print(line("plain mj_step (contacts off, as the loop)", plain))
    print(line("plain mj_step (contacts on)", plain_contacts))
    print(line("full loop, recording off", off))
    print(line("full loop, recording on (loop only)", on))
    print(line("full loop, recording on (+ run.npz, run.rrd)", on_total))
    print(line("full loop, recording streamed to disk (loop only)", streamed))
    b_plain, b_off, b_on, b_tot = max(plain), max(off), max(on), max(on_total)
    print(f"ratio loop/plain: recording off {b_off / b_plain:.2f}, on {b_on / b_plain:.2f}, "
          f"on with files {b_tot / b_plain:.2f}")
    print(f"control layer per step (1/loop_off - 1/plain): {1e6 * (1 / b_off - 1 / b_plain):.1f} us; "
          f"recording per step: {1e6 * (1 / b_tot - 1 / b_off):.1f} us; mj_step: {1e6 / b_plain:.1f} us")
    npz = min(r["npz"] for r in runs_on)
    rrd = max(min(r["files"] for r in runs_on) - npz, 0.0)
    print(f"recording per step, split: rows in the loop (1/on - 1/off) {1e6 * (1 / b_on - 1 / b_off):.1f} us; "
          f"run.npz + summary.json {1e6 * npz / n_steps:.1f} us ({1e3 * npz:.1f} ms a run); run.rrd "
          f"{1e6 * rrd / n_steps:.1f} us ({1e3 * rrd:.1f} ms a run; best of each)")
    print(f"streaming the record to disk as the run goes (1/streamed - 1/on, loop only): "
          f"{1e6 * (1 / max(streamed) - 1 / b_on):.2f} us per step; rows in the loop when streamed "
          f"(1/streamed - 1/off): {1e6 * (1 / max(streamed) - 1 / b_off):.2f} us per step")
    npz_cpu = min(r["npz_cpu"] for r in runs_on)
    print(f"writing, CPU time of the process (best): run.npz + summary.json {1e3 * npz_cpu:.1f} ms, run.rrd "
          f"{1e3 * max(min(r['files_cpu'] for r in runs_on) - npz_cpu, 0.0):.1f} ms a run")
    print(f"run_simulation outside its loop (set-up; record, summary, shapes after it), best: recording off "
          f"{1e3 * min(r['outside'] for r in runs_off):.1f} ms, on {1e3 * min(r['outside'] for r in runs_on):.1f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
