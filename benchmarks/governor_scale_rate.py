"""The governor's ρ (``limits.governor_scale_rate``, the fastest rise of its time scale) against the two things it
trades: the free team's formation and the start transient with the bar (docs/limits.md).

    python benchmarks/governor_scale_rate.py [--rates 0.25 0.5 0.75 1] [--ics 0 1 2 3 4]

paper_free and paper_bar, fast design, the relaxed gain told 0.8 m/s, 1 m/s², 2 rad/s² (the bench's ideal block),
40 s runs. Prints the ungoverned free formation error per IC, then per ρ: the governed one per IC and the largest
governed ÷ ungoverned ratio, when s reached 1 (IC 0, free), and with the bar the first second's peak edge force,
the RMS and the time to the goal per IC.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from controller.config import preset
from controller.pipeline import run_design
from coopsim.scenario import apply_overrides, load_scenario
from experiments.threads import limit_blas_threads

TOLD = {"limits.base_velocity": [0.8, 0.8, 1.0], "limits.base_acceleration": [1.0, 1.0, 2.0]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rates", type=float, nargs="+", default=[0.25, 0.5, 0.75, 1.0], help="the ρ values [1/s]")
    p.add_argument("--ics", type=int, nargs="+", default=[0, 1, 2, 3, 4], help="initial conditions")
    args = p.parse_args(argv)
    limit_blas_threads(1)
    here = str(Path(__file__).resolve().parent)
    sys.path[:] = [x for x in sys.path if str(Path(x or ".").resolve()) != here]  # benchmarks/sim.py is not sim
    from sim.loop import run_simulation

    design = run_design(preset("fast")).to_design()
    free = apply_overrides(load_scenario("paper_free"), TOLD)
    bar = apply_overrides(load_scenario("paper_bar"), TOLD)
    ungoverned = [run_simulation(design, free, gain="relaxed", ic=ic, duration=40.0).summary["max_formation_error"]
                  for ic in args.ics]
    print("ungoverned free formation error [mm]: " + " ".join(f"{1e3 * v:.4f}" for v in ungoverned))
    for rate in args.rates:
        governed = {"limits.governor": True, "limits.governor_scale_rate": rate}
        runs = [run_simulation(design, apply_overrides(free, governed), gain="relaxed", ic=ic, duration=40.0)
                for ic in args.ics]
        errors = [r.summary["max_formation_error"] for r in runs]
        full = runs[0].summary["governor"]["full_speed_at"]
        first, rms, goal = [], [], []
        for ic in args.ics:
            r = run_simulation(design, apply_overrides(bar, governed), gain="relaxed", ic=ic, duration=40.0,
                               record_every=1)
            t, f = np.asarray(r.record.t), np.asarray(r.record.f_axial)
            first.append(float(np.abs(f[t <= 1.0]).max()))
            rms.append(r.summary["rms_axial_force"])
            goal.append(r.summary["time_to_goal"])
        ratio = max(a / b for a, b in zip(errors, ungoverned, strict=True))
        print(f"rho {rate:g} 1/s: free formation [mm] " + " ".join(f"{1e3 * v:.4f}" for v in errors)
              + f" (largest governed / ungoverned {ratio:.4f}; s = 1 at {full} s, IC {args.ics[0]}); with the bar: "
              f"first second's peak [N] " + " ".join(f"{v:.3f}" for v in first) + ", RMS [N] "
              + " ".join(f"{v:.4f}" for v in rms) + ", at goal [s] " + " ".join(f"{v}" for v in goal), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
