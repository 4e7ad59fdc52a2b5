"""The compiled baselines against the compiled relaxed gain and against their own Python twins, per physics step.

    python benchmarks/compiled_controllers.py [--scenario paper_bar] [--duration 5] [--repeats 3]

Runs, interleaved, best of ``--repeats``, recording off and settling off (the loop only), from IC 0: the design's
relaxed gain (compiled into the impedance map), then each compiled baseline (``lqr_force``, ``rigidity_force``,
``rigid``, ``leader_follower``: their kernels, :mod:`controller.baselines.kernels`) and its Python reference twin
(:class:`controller.compiled.PythonTwin`). Prints per case the loop's µs per step, the cost on top of the relaxed
gain's loop [µs/step], the controller's own time per step (kernel or ``compute_input``) and the real-time factor as a
fraction of the relaxed gain's (the issue's target: ≥ 0.85); then the same in the process's CPU time per step (the
difference of a run of ``--duration`` and one of an eighth of it, so that building the run cancels, after a
round that warms every case: on a loaded
machine the wall times hold the waits for a core, the CPU times much less of them); and the 1-minute load before and
after.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

NAMES = ("lqr_force", "rigidity_force", "rigid", "leader_follower")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="paper_bar")
    p.add_argument("--duration", type=float, default=5.0, help="simulated seconds per run (default 5)")
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args(argv)
    here = str(Path(__file__).resolve().parent)
    sys.path[:] = [x for x in sys.path if str(Path(x or ".").resolve()) != here]  # benchmarks/sim.py is not sim
    sys.modules.pop("sim", None)

    from controller.compiled import PythonTwin
    from controller.registry import load_controller
    from coopsim.scenario import load_scenario
    from experiments.design import find_cached_design_dir, obtain_design
    from experiments.threads import limit_blas_threads
    from sim.loop import load_plant, map_design_gains, run_simulation

    limit_blas_threads(1)
    scenario = load_scenario(args.scenario)
    cfg = scenario.design_config("fast")
    design = obtain_design(cfg, find_cached_design_dir(cfg))[0]
    gains = map_design_gains(design, load_plant(scenario))  # as sim.loop's

    def build(name: str, twin: bool):
        controller = load_controller(name).build({}, gains=gains)
        return PythonTwin(controller) if twin else controller

    cases = {"relaxed (compiled gain)": lambda: dict(gain="relaxed")}
    for name in NAMES:
        cases[f"{name} compiled"] = lambda name=name: dict(controller=build(name, False))
        cases[f"{name} python twin"] = lambda name=name: dict(controller=build(name, True))
    per_step: dict[str, list[tuple[float, float]]] = {name: [] for name in cases}
    cpu_per_step: dict[str, list[float]] = {name: [] for name in cases}
    for choice in cases.values():  # warm: every kernel compiled or loaded, every first-run cost paid
        run_simulation(design, scenario, duration=0.05, record=False, stop_when_settled=False, **choice())
    load_before = os.getloadavg()[0]
    for _ in range(args.repeats):
        for name, choice in cases.items():
            cpu = []
            for duration in (args.duration / 8, args.duration):
                c0 = time.process_time()
                s = run_simulation(design, scenario, duration=duration, record=False, stop_when_settled=False,
                                   **choice()).summary
                cpu.append((time.process_time() - c0, s["steps"]))
            per_step[name].append((1e6 * s["wall_time"] / s["steps"], s["controller_us_per_step"] or 0.0))
            cpu_per_step[name].append(1e6 * (cpu[1][0] - cpu[0][0]) / (cpu[1][1] - cpu[0][1]))
    print(f"scenario {args.scenario}, {args.duration:g} s per run, best of {args.repeats} interleaved, recording off; "
          f"1-min load {load_before:.2f} before, {os.getloadavg()[0]:.2f} after ({os.cpu_count()} cores)")
    base = min(per_step["relaxed (compiled gain)"])[0]
    print(f"{'case':<28} {'us/step':>8} {'on top':>8} {'own':>7} {'RTF / relaxed':>14}")
    for name, values in per_step.items():
        best, own = min(values)
        print(f"{name:<28} {best:8.2f} {best - base:+8.2f} {own:7.2f} {base / best:14.2f}")
    base = min(cpu_per_step["relaxed (compiled gain)"])
    print(f"{'case (CPU time)':<28} {'us/step':>8} {'on top':>8} {'':>7} {'RTF / relaxed':>14}")
    for name, values in cpu_per_step.items():
        best = min(values)
        print(f"{name:<28} {best:8.2f} {best - base:+8.2f} {'':>7} {base / best:14.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
