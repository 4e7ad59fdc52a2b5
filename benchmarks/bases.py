"""The loop's cost for teams of separate bases against plain ``mj_step`` on each team's own scene, in one run.

    python benchmarks/bases.py [--scenarios two_base_bar,four_base_box,six_base_ring] [--duration 5] [--repeats 3]

For each scenario (default: the three built-in teams of separate bases and, as their one-base peers, paper_bar and
four_arm_box) it designs the ``fast`` design in-process (timed: ``design s``), loads the plant once, and then, in
``--repeats`` interleaved rounds (so that another process on the machine disturbs every team alike), measures:

- plain ``mj_step`` from the home keyframe with its holding torques, contacts off as in the loop [µs per step];
- the full loop (relaxed gain, IC 0, ``--duration`` simulated seconds, no early stop) with recording off, and with
  recording on and the run's files written after it (``run.npz``, ``run.rrd``, ``summary.json``: what ``coopsim
  simulate`` does; the writing is timed and spread over the steps) [µs per step].

It prints the best of the rounds per figure, as a table: N robots, B bases, design [s], mj_step [µs], loop off and
with files [µs], the ratio plain/loop with files (the issue's constraint: four_base_box ≥ 0.40), the control layer's
cost per step (loop off − mj_step) and that per arm [µs]; once by the wall clock and once by the process's CPU time
(all threads: rerun writes from its own; the loop's CPU time includes the run's set-up, ~10 ms a run), which a
machine shared with other work disturbs less. One BLAS thread, like the command-line tools; the machine's 1-minute
load average before and after (a busy core slows every figure: compare ratios of one run only).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import mujoco

from experiments.threads import limit_blas_threads

DEFAULT = ("paper_bar", "two_base_bar", "four_arm_box", "four_base_box", "six_base_ring")


def measure_plain_step(scenario, n_steps: int) -> tuple[float, float]:
    """Plain ``mj_step`` of the scenario's scene from its home keyframe, contacts off: (wall, CPU) [s per step]."""
    from sim.scene import load_scene

    scene = load_scene(scenario.team)
    model = scene.model
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    data = scene.make_data()
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n_steps):
        mujoco.mj_step(model, data)
    return (time.perf_counter() - t0) / n_steps, (time.process_time() - c0) / n_steps


def measure_loop_step(design, scenario, duration: float, files: bool) -> tuple[float, float]:
    """The loop's (wall, CPU) time per step [s]: recording off, or on with the run's files written after it
    (included); the wall time is the loop's own (``wall_time``), the CPU time the whole ``run_simulation``'s."""
    from sim.loop import run_simulation
    from sim.record.files import write_run

    c0 = time.process_time()
    result = run_simulation(design, scenario, gain="relaxed", duration=duration, stop_when_settled=False,
                            record=files)
    wall, steps = result.summary["wall_time"], max(result.summary["steps"], 1)
    if files:
        with tempfile.TemporaryDirectory(prefix="coopsim_bench_") as tmp:
            t0 = time.perf_counter()
            write_run(Path(tmp), result)
            wall += time.perf_counter() - t0
    return wall / steps, (time.process_time() - c0) / steps


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenarios", default=",".join(DEFAULT), help=f"comma-separated (default {','.join(DEFAULT)})")
    p.add_argument("--duration", type=float, default=5.0, help="simulated seconds per loop run (default 5)")
    p.add_argument("--repeats", type=int, default=3, help="interleaved rounds (default 3)")
    args = p.parse_args(argv)
    limit_blas_threads(1)
    here = str(Path(__file__).resolve().parent)
    sys.path[:] = [x for x in sys.path if str(Path(x or ".").resolve()) != here]  # benchmarks/sim.py is not sim/
    sys.modules.pop("sim", None)

    from controller.pipeline import run_design
    from coopsim.scenario import load_scenario
    from sim.loop import load_plant

    names = [s.strip() for s in args.scenarios.split(",") if s.strip()]
    scenarios, designs, design_s = {}, {}, {}
    for name in names:
        scenarios[name] = sc = load_scenario(name)
        t0 = time.perf_counter()
        designs[name] = run_design(sc.design_config("fast")).to_design()
        design_s[name] = time.perf_counter() - t0
        load_plant(sc)  # scene and Pinocchio twin loaded once, outside the timings
    n_steps = int(round(args.duration * 1000))
    load_before = os.getloadavg()[0]
    inf = (float("inf"), float("inf"))
    best = {name: {"plain": inf, "off": inf, "files": inf} for name in names}
    for _ in range(args.repeats):
        for name in names:
            sc, b = scenarios[name], best[name]
            for key, (wall, cpu) in (("plain", measure_plain_step(sc, n_steps)),
                                     ("off", measure_loop_step(designs[name], sc, args.duration, files=False)),
                                     ("files", measure_loop_step(designs[name], sc, args.duration, files=True))):
                b[key] = (min(b[key][0], wall), min(b[key][1], cpu))
    print(f"{n_steps} steps of 1 ms per run, best of {args.repeats} interleaved rounds; 1-min load average "
          f"{load_before:.2f} before, {os.getloadavg()[0]:.2f} after ({os.cpu_count()} cores)")
    for clock, c in (("wall clock", 0), ("CPU time", 1)):
        print(f"\n{clock}:")
        print("| scenario | N | B | design [s] | mj_step [µs] | loop, rec. off [µs] | loop, with files [µs] | "
              "plain/loop with files | control layer [µs] | per arm [µs] |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for name in names:
            plant, b = load_plant(scenarios[name]), best[name]
            n = plant.n_robots
            plain, off, files = b["plain"][c], b["off"][c], b["files"][c]
            print(f"| {name} | {n} | {plant.n_bases} | {design_s[name]:.2f} | {1e6 * plain:.1f} | "
                  f"{1e6 * off:.1f} | {1e6 * files:.1f} | {plain / files:.2f} | {1e6 * (off - plain):.1f} | "
                  f"{1e6 * (off - plain) / n:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
