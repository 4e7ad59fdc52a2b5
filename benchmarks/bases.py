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
cost per step (loop off − mj_step) and that per arm [µs]. One BLAS thread, like the command-line tools; the machine's
1-minute load average before and after (a busy core slows every figure: compare ratios of one run only).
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


def measure_plain_step(scenario, n_steps: int) -> float:
    """Plain ``mj_step`` of the scenario's scene from its home keyframe, contacts off [s per step]."""
    from sim.scene import load_scene

    scene = load_scene(scenario.team)
    model = scene.model
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    data = scene.make_data()
    t0 = time.perf_counter()
    for _ in range(n_steps):
        mujoco.mj_step(model, data)
    return (time.perf_counter() - t0) / n_steps


def measure_loop_step(design, scenario, duration: float, files: bool) -> float:
    """The loop's wall time per step [s]: recording off, or on with the run's files written after it (included)."""
    from sim.loop import run_simulation
    from sim.record.files import write_run

    result = run_simulation(design, scenario, gain="relaxed", duration=duration, stop_when_settled=False,
                            record=files)
    wall, steps = result.summary["wall_time"], result.summary["steps"]
    if files:
        with tempfile.TemporaryDirectory(prefix="coopsim_bench_") as tmp:
            t0 = time.perf_counter()
            write_run(Path(tmp), result)
            wall += time.perf_counter() - t0
    return wall / max(steps, 1)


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
    best = {name: {"plain": float("inf"), "off": float("inf"), "files": float("inf")} for name in names}
    for _ in range(args.repeats):
        for name in names:
            sc, b = scenarios[name], best[name]
            b["plain"] = min(b["plain"], measure_plain_step(sc, n_steps))
            b["off"] = min(b["off"], measure_loop_step(designs[name], sc, args.duration, files=False))
            b["files"] = min(b["files"], measure_loop_step(designs[name], sc, args.duration, files=True))
    print(f"{n_steps} steps of 1 ms per run, best of {args.repeats} interleaved rounds; 1-min load average "
          f"{load_before:.2f} before, {os.getloadavg()[0]:.2f} after ({os.cpu_count()} cores)")
    print("| scenario | N | B | design [s] | mj_step [µs] | loop, rec. off [µs] | loop, with files [µs] | "
          "plain/loop with files | control layer [µs] | per arm [µs] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in names:
        plant, b = load_plant(scenarios[name]), best[name]
        n = plant.n_robots
        layer = b["off"] - b["plain"]
        print(f"| {name} | {n} | {plant.n_bases} | {design_s[name]:.2f} | {1e6 * b['plain']:.1f} | "
              f"{1e6 * b['off']:.1f} | {1e6 * b['files']:.1f} | {b['plain'] / b['files']:.2f} | "
              f"{1e6 * layer:.1f} | {1e6 * layer / n:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
