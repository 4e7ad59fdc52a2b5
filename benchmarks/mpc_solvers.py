"""The mpc controller's solve time per update, by solver, on paper_bar and three_arm_plate (warm-started).

    python benchmarks/mpc_solvers.py [--seconds S]

For each team: its fast-preset design (designed here, or from the design cache), the limits 0.3 m/s, 1 m/s², grips
0.5 m/s, the paper's linear model for S seconds (default 5) under ``mpc`` (10 Hz, 3 s horizon) with each QP backend
(proxsuite's dense ProxQP, OSQP), and CasADi + IPOPT solving the exact NLP (the biquadratic term not linearised)
at the same states, warm-started from its previous solution. Prints per solver the mean and worst update time [ms]
and the ratio of each mean to proxsuite's (measured in the same run: the ratio is what holds on another machine).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from controller.limits import Limits
from controller.linear_team import simulate_team_controller
from controller.mpc import MpcController, MpcParams
from controller.team import TeamDescription
from coopsim.scenario import load_scenario
from experiments.design import design_cache_dir, find_cached_design_dir, obtain_design

LIMITS = Limits(base_velocity=(0.3, 0.3, 0.5), base_acceleration=(1.0, 1.0, 2.0), grip_speed=0.5)


def _team(design) -> TeamDescription:
    n = design.n_robots
    x0, x_e = np.asarray(design.x0)[0], np.asarray(design.x_e)
    team = TeamDescription.at_rest(x0.reshape(n, 3, 3)[:, 1], x_e.reshape(n, 3, 3)[:, 1], design.edges,
                                   design.imp_M, design.imp_D, design.imp_K, dt=1e-3)
    return dataclasses.replace(team, limits=LIMITS)


class _Recorder:
    """Wraps an MpcController to keep the states it was asked at."""

    def __init__(self, inner: MpcController) -> None:
        self.inner, self.name, self.rate_hz, self.states = inner, inner.name, inner.rate_hz, []

    def reset(self, team) -> None:
        self.inner.reset(team)

    def compute_input(self, obs):
        self.states.append(np.asarray(obs.x, float).reshape(-1).copy())
        return self.inner.compute_input(obs)


def time_casadi(ctrl: MpcController, states: list[np.ndarray]) -> list[float]:
    """CasADi + IPOPT on the exact NLP of ``ctrl`` (its prediction, weights and constraint rows) at ``states``."""
    import casadi as ca

    m = ctrl.N * ctrl.nu
    U = ca.SX.sym("U", m)
    x0 = ca.SX.sym("x0", ctrl.nx)
    X = ca.mtimes(ca.DM(ctrl.Phi.reshape(-1, ctrl.nx)), x0) + ca.mtimes(ca.DM(ctrl._Gam_flat), U)
    X = ca.reshape(X, ctrl.nx, ctrl.N).T  # (N, nx), row k the state after step k
    h, qb2 = ctrl.h, ctrl.params.q_bar ** 2
    cost = h * ca.dot(U, U) * ctrl.params.r
    for k in range(ctrl.N):
        xk = X[k, :].T
        weight = ctrl.P if k == ctrl.N - 1 else h * ctrl.Q
        cost += ca.mtimes([xk.T, ca.DM(weight), xk])
        dp = ca.mtimes(ca.DM(ctrl.Dp), xk + ca.DM(ctrl.x_e))
        dv = ca.mtimes(ca.DM(ctrl.Dv), xk)
        for e in range(ctrl.n_edges):
            g = ca.dot(dp[3 * e : 3 * e + 3], dv[3 * e : 3 * e + 3])
            cost += h * qb2 * g * g
    # the constraint rows as the MPC builds them at each state (the base's rows depend on the plan: linearised
    # about the guess), a parameter of the NLP
    rows = ctrl.C.shape[0]
    C = ca.SX.sym("C", rows, m)
    solver = ca.nlpsol("mpc", "ipopt", {"x": U, "p": ca.vertcat(x0, ca.vec(C)), "f": cost, "g": ca.mtimes(C, U)},
                       {"ipopt.print_level": 0, "print_time": False, "ipopt.warm_start_init_point": "yes",
                        "ipopt.tol": 1e-6})
    guess, times = np.zeros(m), []
    if ctrl._offset is None:  # as the MPC's first update: the base (linear_team's, at the origin) from ξ_d
        first = states[0].reshape(ctrl.n, 9)
        ctrl._offset = first[:, 0:2].mean(axis=0)
        ctrl._heading0 = float(np.angle((first[:, 0] + 1j * first[:, 1]) @ ctrl._heading_weights))
    for x in states:
        x_tilde = x - ctrl.x_e
        C_now, lo, hi = ctrl._assemble(ctrl.fill_base_rows(x_tilde, guess), np.zeros(ctrl.nu))
        t0 = time.perf_counter()
        res = solver(x0=guess, p=np.concatenate([x_tilde, C_now.ravel(order="F")]), lbg=lo, ubg=hi)
        times.append(time.perf_counter() - t0)
        U_opt = np.asarray(res["x"]).ravel()
        guess = np.concatenate([U_opt[ctrl.nu :], U_opt[-ctrl.nu :]])
        ctrl._base_last = C_now[: ctrl._axes, : ctrl.nu] @ U_opt[: ctrl.nu] if ctrl._vel_rows is not None else \
            ctrl._base_last
    return times


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per solver (default 5)")
    args = p.parse_args(argv)
    for name in ("paper_bar", "three_arm_plate"):
        config = load_scenario(name).design_config()
        design, _ = obtain_design(config, find_cached_design_dir(config, design_cache_dir()))
        team = _team(design)
        gains = dict(design.gains)
        figures = {}
        states = None
        for solver in ("proxsuite", "osqp"):
            ctrl = _Recorder(MpcController(MpcParams(solver=solver), gains))
            simulate_team_controller(ctrl, team, np.asarray(design.x0)[0], args.seconds)
            report = ctrl.inner.describe_run()
            figures[solver] = (report["mean_update_ms"], report["worst_update_ms"], report["failed_solves"])
            states = states or ctrl.states
        try:
            inner = MpcController(MpcParams(), gains)
            inner.reset(team)
            times = time_casadi(inner, states)
            figures["casadi+ipopt (exact NLP)"] = (1e3 * float(np.mean(times)), 1e3 * float(np.max(times)), 0)
        except ImportError:
            print("  casadi is not installed (pip install 'coopsim[mpc-solvers]'): skipped")
        base = figures["proxsuite"][0]
        print(f"{name}: {len(states)} updates at 10 Hz, horizon 3 s ({inner.N} steps, {inner.N * inner.nu} inputs)")
        for solver, (mean, worst, failed) in figures.items():
            print(f"  {solver:26s} mean {mean:8.2f} ms  worst {worst:8.2f} ms  ({mean / base:5.2f} x proxsuite)"
                  f"{f', {failed} failed solves' if failed else ''}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
