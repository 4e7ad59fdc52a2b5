"""The governor's figures in docs/limits.md: paper_bar, ideal and with a slow base, relaxed / lqr, with and without it.

    python benchmarks/limits_table.py

One run each (IC 0, fast design, a row every step): the stop reason, RMS / peak force along the bar, the first
second's peak, the time to the goal, the largest base velocity asked (the commanded ξ̇_d's centroid) and reached.
The governed gain is told 0.8 m/s (ideal) or the slow base's 0.3 m/s, and 1 m/s²; the slow base: 0.3 m/s, 50 ms lag.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from controller.config import preset
from controller.pipeline import run_design
from coopsim.scenario import apply_overrides, load_scenario
from experiments.threads import limit_blas_threads


def main() -> int:
    limit_blas_threads(1)
    here = str(Path(__file__).resolve().parent)
    sys.path[:] = [x for x in sys.path if str(Path(x or ".").resolve()) != here]  # benchmarks/sim.py is not sim
    from sim.loop import run_simulation

    design = run_design(preset("fast")).to_design()
    for base in ("ideal", "slow"):
        for gain in ("relaxed", "lqr"):
            for governed in (False, True):
                v = 0.8 if base == "ideal" else 0.3
                ov = {} if base == "ideal" else {"imperfections.platform.max_velocity": [0.3, 0.3, 1.0],
                                                 "imperfections.platform.lag": 0.05}
                if governed:
                    ov.update({"limits.base_velocity": [v, v, 1.0], "limits.base_acceleration": [1.0, 1.0, 2.0],
                               "limits.governor": True})
                r = run_simulation(design, apply_overrides(load_scenario("paper_bar"), ov), gain=gain,
                                   duration=150.0 if gain == "lqr" else 60.0, record_every=1)
                s, rec = r.summary, r.record
                t, f = np.asarray(rec.t), np.asarray(rec.f_axial)
                asked = float(np.abs(np.asarray(rec.u)[:, :, :2].mean(axis=1)).max())
                reached = float(np.abs(np.asarray(rec.platform_velocity)[:, :2]).max())
                print(f"{base:5s} {gain + (' + governor' if governed else ''):20s} {s['stop_reason']:12s} "
                      f"RMS {s['rms_axial_force']:.4f} N, peak {s['peak_axial_force']:.3f} N, first second "
                      f"{float(np.abs(f[t <= 1.0]).max()):.3f} N, at goal {s['time_to_goal']} s, base asked "
                      f"{asked:.3f} / reached {reached:.3f} m/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
