"""Why ``mpc`` squeezed the bar and what the squeeze relief changes: paper_bar's ideal run (IC 0) in MuJoCo.

    python benchmarks/mpc_squeeze.py [--duration S]

Runs ``relaxed``, ``mpc`` (with the squeeze relief, the default) and ``mpc`` with ``relieve_squeeze = false`` (the
plan alone) for S seconds (default 30) and prints, per controller, the RMS / peak edge force, and at a few times the
edge force, the desired formation's error ‖ξ_d,2 − ξ_d,1‖ − d₀ (the grip formation's stays at d₀: the bar), the
relative ξ̇_d along the bar (robot 2 − robot 1, + = apart) that the controller commanded, and for the plan alone the
relaxed gain's −K (x − x_e) on the same physics state. Then the same three on the engine-free elastic bar of
:mod:`controller.linear_team` (2e5 N/m, 200 N·s/m), which reproduces the MuJoCo figures in a few seconds. The
design is the scenario's fast preset (from the design cache, or designed here).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from controller.linear_team import simulate_team_controller
from controller.mpc import MpcController, MpcParams
from controller.registry import ControllerSpec
from controller.team import LinearGainController, TeamDescription
from coopsim.scenario import load_scenario
from experiments.design import design_cache_dir, find_cached_design_dir, obtain_design
from experiments.threads import limit_blas_threads

TIMES = (1.0, 2.0, 5.0, 10.0, 20.0)


def _along_bar(rec, k: int) -> tuple[float, float]:
    """(desired formation's error [m], relative commanded ξ̇_d along the bar [m/s]) at row k."""
    bar = rec.xi[k, 1] - rec.xi[k, 0]
    unit = bar / np.linalg.norm(bar)
    d0 = np.linalg.norm(rec.xi[0, 1] - rec.xi[0, 0])
    return (float(np.linalg.norm(rec.xi_d[k, 1] - rec.xi_d[k, 0]) - d0),
            float((rec.u[k, 1, :3] - rec.u[k, 0, :3]) @ unit))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=30.0, help="simulated seconds per run (default 30)")
    args = p.parse_args(argv)
    limit_blas_threads(1)
    here = str(Path(__file__).resolve().parent)
    sys.path[:] = [x for x in sys.path if str(Path(x or ".").resolve()) != here]  # benchmarks/sim.py is not sim
    from sim.loop import load_plant, map_design_gains, run_simulation

    scenario = load_scenario("paper_bar")
    config = scenario.design_config("fast")
    design, _ = obtain_design(config, find_cached_design_dir(config, design_cache_dir()), print)
    K_sim = map_design_gains(design, load_plant(scenario.team))["relaxed"]
    runs = {"relaxed": "relaxed", "mpc": ControllerSpec("mpc"),
            "mpc plan alone": ControllerSpec("mpc", (("relieve_squeeze", False),))}
    print(f"MuJoCo, paper_bar ideal, IC 0, {args.duration:g} s")
    for label, choice in runs.items():
        res = run_simulation(design, scenario, **({"gain": choice} if isinstance(choice, str) else
                                                  {"controller": choice}), ic=0, duration=args.duration)
        rec, s = res.record, res.summary
        report = s.get("controller_report") or {}
        print(f"{label}: {res.stop_reason}, RMS {s['rms_axial_force']:.4f} N, peak {s['peak_axial_force']:.3f} N, "
              f"at goal {s['time_to_goal']} s" + (f", update {report['mean_update_ms']:.1f} / "
                                                   f"{report['worst_update_ms']:.1f} ms mean / worst" if report else ""))
        x_e = np.concatenate([res.goal, res.goal, np.zeros_like(res.goal)], axis=1).reshape(-1)
        for t in TIMES:
            k = int(np.searchsorted(rec.t, t))
            if k >= len(rec.t):
                continue
            error, relative = _along_bar(rec, k)
            line = (f"  t = {rec.t[k]:5.1f} s: edge force {rec.f_axial[k, 0]:+.3f} N, desired formation "
                    f"{1e3 * error:+6.2f} mm, relative ξ̇_d along the bar {1e3 * relative:+6.2f} mm/s")
            if label == "mpc plan alone":
                x = np.concatenate([rec.xi_d[k], rec.xi[k], rec.xi_dot[k]], axis=1).reshape(-1)
                u = (-K_sim @ (x - x_e)).reshape(2, 6)
                unit = (rec.xi[k, 1] - rec.xi[k, 0]) / np.linalg.norm(rec.xi[k, 1] - rec.xi[k, 0])
                line += f" (the relaxed gain on this state: {1e3 * (u[1, :3] - u[0, :3]) @ unit:+6.2f} mm/s)"
            print(line)
    n = design.n_robots
    x0, x_e = np.asarray(design.x0)[0], np.asarray(design.x_e)
    team = TeamDescription.at_rest(x0.reshape(n, 3, 3)[:, 1], x_e.reshape(n, 3, 3)[:, 1], design.edges,
                                   design.imp_M, design.imp_D, design.imp_K, dt=1e-3, object_mass=2.0)
    print(f"the elastic bar of controller.linear_team (2e5 N/m, 200 N·s/m), {args.duration:g} s")
    for label, ctrl in (("relaxed", LinearGainController(np.asarray(design.gains["relaxed"]), name="relaxed")),
                        ("mpc", MpcController(MpcParams(), dict(design.gains))),
                        ("mpc plan alone", MpcController(MpcParams(relieve_squeeze=False), dict(design.gains)))):
        traj = simulate_team_controller(ctrl, team, x0, args.duration, object_stiffness=2e5, object_damping=200.0)
        d = np.linalg.norm(traj.xi_d[:, 1] - traj.xi_d[:, 0], axis=1) - np.linalg.norm(x0[12:15] - x0[3:6])
        print(f"{label}: RMS {np.sqrt(np.mean(traj.f_edge ** 2)):.4f} N, peak {np.abs(traj.f_edge).max():.3f} N, "
              f"desired formation at the end {1e3 * d[-1]:+.2f} mm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
