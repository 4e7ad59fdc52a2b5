"""Benchmark of the design (issue 2 item 7); prints its figures. One BLAS thread (experiments/threads.py).

    python benchmarks/design.py [--repeats 3] [--peer-budget 120]

1. Wall time of each preset's full design (``run_design``: both LQRs and Algorithm 1), median of ``--repeats``.
2. One cost+gradient evaluation for N = 2, 3, 4, 6, 8 robots, complete edge graph (all N(N−1)/2 pairs, rigid for any
   N), the ``fast`` weights (T = 20 s, h = 0.02 s, five initial conditions); the formation is a regular N-gon of
   0.28 m radius translated 2.6 m and turned 90°. Median of 7; growth exponent = least-squares slope of log t on log N.
3. A naive peer on the same cost and start (``fast`` preset, margin-σ LQR start): scipy.optimize.minimize(method="BFGS")
   with its default finite-difference gradient. Reported: the time each method needs to reach the relaxed design's
   final cost within 1e-3, 1e-4 and 1e-6 relative, and the cost the peer has reached when Algorithm 1 has finished.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time

import numpy as np
import scipy.optimize

from controller.config import DesignConfig, preset
from controller.cost import compute_cost, compute_cost_and_gradient
from controller.lqr import design_lqr
from controller.pipeline import run_design
from experiments.threads import limit_blas_threads

N_VALUES = (2, 3, 4, 6, 8)
TARGET_RTOLS = (1e-3, 1e-4, 1e-6)


def _polygon_state(n: int, radius: float, center, angle: float) -> tuple[float, ...]:
    a = angle + 2 * np.pi * np.arange(n) / n
    pts = np.stack([radius * np.cos(a), radius * np.sin(a), np.zeros(n)], axis=1) + np.asarray(center)
    return tuple(np.concatenate([np.concatenate([p, p, np.zeros(3)]) for p in pts]).tolist())


def bench_presets(repeats: int) -> None:
    print(f"1. full design, median of {repeats}:")
    for name in ("fast", "paper"):
        times, team = [], None
        for _ in range(repeats):
            t0 = time.perf_counter()
            team = run_design(preset(name))
            times.append(time.perf_counter() - t0)
        r = team.result
        print(
            f"   {name:5s}: {statistics.median(times):6.2f} s  (runs {', '.join(f'{t:.2f}' for t in times)}); "
            f"J {r.cost:.6g} after {r.iterations} iterations, {sum(h.evaluations for h in r.history)} "
            f"evaluations, stop {r.stop_reason}; baseline J {team.baseline_cost:.6g}"
        )


def bench_scaling() -> None:
    print(
        "2. one cost+gradient evaluation (complete edge graph, fast weights, T = 20 s, h = 0.02 s, 5 ICs), median of 7:"
    )
    ns, ts = [], []
    for n in N_VALUES:
        cfg = dataclasses.replace(
            preset("fast"),
            n_robots=n,
            edges=None,
            goal=_polygon_state(n, 0.28, (-0.8, -0.95, 1.0), np.pi / 2),
            start=_polygon_state(n, 0.28, (1.769, 1.8, 1.0), 0.0),
        )
        problem = cfg.build_cost_problem()
        K = design_lqr(problem.model.A, problem.model.B, cfg.Q, cfg.R, cfg.margin).K
        compute_cost_and_gradient(problem, K)  # warm-up
        t = statistics.median(
            time_once(lambda p=problem, k=K: compute_cost_and_gradient(p, k)) for _ in range(7)
        )
        t_cost = min(time_once(lambda p=problem, k=K: compute_cost(p, k)) for _ in range(5))
        ns.append(n)
        ts.append(t)
        print(
            f"   N = {n}: {len(cfg.edges):2d} edges, K {K.shape[0]}×{K.shape[1]}: {1e3 * t:7.2f} ms "
            f"(cost only {1e3 * t_cost:6.2f} ms)"
        )
    slope = np.polyfit(np.log(ns), np.log(ts), 1)[0]
    print(f"   growth exponent (log t vs log N, N = {ns[0]}..{ns[-1]}): {slope:.2f}")


def time_once(fn) -> float:
    """Wall time of one call of ``fn`` [s]."""
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def bench_peer(budget: float) -> None:
    cfg: DesignConfig = preset("fast")
    print(
        f"3. naive peer: scipy BFGS with finite-difference gradients, fast preset, same start and cost, "
        f"budget {budget:.0f} s:"
    )
    team = run_design(cfg)
    r = team.result
    targets = {rtol: r.cost * (1 + rtol) for rtol in TARGET_RTOLS}
    ours = {rtol: next(h.time for h in r.history if h.cost <= t) for rtol, t in targets.items()}
    print(f"   Algorithm 1 (adjoint gradient): J {r.cost:.6f} in {r.wall_time:.2f} s")

    problem, K0 = team.problem, team.start.K
    trace: list[tuple[float, float]] = []
    t0 = time.perf_counter()
    tightest = min(targets.values())

    def fun(k):
        return compute_cost(problem, k.reshape(K0.shape))

    def callback(intermediate_result):
        trace.append((time.perf_counter() - t0, float(intermediate_result.fun)))
        if intermediate_result.fun <= tightest or trace[-1][0] > budget:
            raise StopIteration

    res = scipy.optimize.minimize(
        fun, K0.ravel(), method="BFGS", callback=callback, options={"maxiter": 100000}
    )
    elapsed = time.perf_counter() - t0
    at_ours = min((f for t, f in trace if t <= r.wall_time), default=float(fun(K0.ravel())))
    print(
        f"   scipy BFGS + FD: {len(trace)} iterations, {res.nfev} cost evaluations in {elapsed:.1f} s, "
        f"final J {res.fun:.6f}"
    )
    print(
        f"   cost the peer had reached after {r.wall_time:.2f} s (when Algorithm 1 finished): {at_ours:.6f}"
    )
    for rtol, target in targets.items():
        reached = next((t for t, f in trace if f <= target), None)
        head = (
            f"   time to J <= {target:.6f} (final J + {rtol:g} rel.): Algorithm 1 {ours[rtol]:.2f} s, peer "
        )
        if reached is not None:
            print(head + f"{reached:.1f} s -> ratio {reached / ours[rtol]:.0f}×")
        else:
            print(head + f"not within {elapsed:.0f} s -> ratio > {elapsed / ours[rtol]:.0f}×")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--peer-budget", type=float, default=120.0, help="time cap of the scipy peer [s]")
    args = parser.parse_args(argv)
    changed = limit_blas_threads(1)
    print(f"coopsim design benchmark (BLAS libraries limited to one thread: {changed})")
    bench_presets(args.repeats)
    bench_scaling()
    bench_peer(args.peer_budget)
    return 0


if __name__ == "__main__":
    sys.exit(main())
