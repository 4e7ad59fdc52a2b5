"""The governor's cost per physics step, against the step itself, in the same runs.

    python benchmarks/governor.py [--duration S]

paper_bar (fast design) with a base limited to 0.3 m/s (lag 50 ms), the relaxed gain governed within 0.3 m/s,
1 m/s²: prints the governor's time per update and per physics step (over the whole run, and over the part before
s reaches 1, after which it costs nothing), the whole step's wall time per physics step of the same run and of the
ungoverned ideal run, and their ratio (measured in the same process: the ratio is what holds on another machine).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from controller.config import preset
from controller.pipeline import run_design
from coopsim.scenario import apply_overrides, load_scenario
from experiments.threads import limit_blas_threads

SLOW_BASE = {"imperfections.platform.max_velocity": [0.3, 0.3, 1.0], "imperfections.platform.lag": 0.05}
TOLD = {"limits.base_velocity": [0.3, 0.3, 1.0], "limits.base_acceleration": [1.0, 1.0, 2.0],
        "limits.governor": True}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run (default 20)")
    args = p.parse_args(argv)
    limit_blas_threads(1)
    here = str(Path(__file__).resolve().parent)
    sys.path[:] = [x for x in sys.path if str(Path(x or ".").resolve()) != here]  # benchmarks/sim.py is not sim
    from sim.loop import run_simulation

    design = run_design(preset("fast")).to_design()
    base = load_scenario("paper_bar")
    run_simulation(design, base, gain="relaxed", duration=1.0)  # compile / load the kernels first
    free = run_simulation(design, base, gain="relaxed", duration=args.duration, stop_when_settled=False)
    governed = run_simulation(design, apply_overrides(base, {**SLOW_BASE, **TOLD}), gain="relaxed",
                              duration=args.duration, stop_when_settled=False)
    g = governed.summary["governor"]
    steps = governed.summary["steps"]
    active = g["full_speed_at"] if g["full_speed_at"] is not None else args.duration
    active_steps = max(1.0, active / 1e-3)
    per_update = g["us_per_update"]
    per_step_active = per_update * g["updates"] / active_steps
    step_free = 1e6 * free.summary["wall_time"] / max(1, free.summary["steps"])
    step_governed = 1e6 * governed.summary["wall_time"] / max(1, steps)
    print(f"governor: {g['updates']} updates, {per_update:.1f} µs per update; per physics step {g['us_per_step']:.2f} µs "
          f"over the run, {per_step_active:.2f} µs while s < 1 (the first {active:.2f} s)")
    print(f"the step: {step_governed:.1f} µs governed (its own governor included), {step_free:.1f} µs ungoverned ideal; "
          f"governor / step = {per_step_active / step_free:.3f} while active")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
