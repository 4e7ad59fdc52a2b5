"""Designs for large teams on the linear model (issue 28 item 4): dense BFGS against limited-memory BFGS; prints tables.

    python benchmarks/design_scale.py [--max-time 120] [--n 2 4 6 8 16] [--big 50] [--peer-n 4 8] [--skip-n6]
                                      [--pairs 10 30 100 300] [--memory-n 2 4 6 8 16 32] [--dense-budget 2]
                                      [--step-n 4 6 7 8 16] [--no-limit-size]

Problem: the ``fast`` weights (Q = I, R = 20 I, S = I, q̄ = 1000, T = 20 s, h = 0.02 s, σ = 0.01 1/s, its five initial
conditions); N robots at rest on a regular N-gon of 0.3 m radius centred at (1.769, 1.8, 1.0) m, goal the same N-gon
moved by (−2.5, −2.7, 0) m and turned 90°; rigid edges: the ring (i, i+1), (N−1, 0) (benchmarks/decentralised.py's
teams). Every design starts from the margin-σ LQR and is capped at ``--max-time`` seconds of Algorithm 1 (* in the
tables: stopped on that cap, J an upper bound). One BLAS thread.

1. Per N: the memory estimate of the dense and the limited-memory design (controller.design_memory) and, where the
   dense one fits ``--dense-budget`` (default 2 GiB), both designs: time, iterations, evaluations, stop, J, and
   J_lbfgs / J_bfgs. The smallest N whose dense design no longer fits the budget is added to the sizes.
2. ``--big`` N (default 50): the limited-memory design that used to die with a MemoryError, capped; and the refusal
   message of its dense design against this machine's memory.
3. The alternative measured for the choice of the limited-memory solver, on ``--peer-n``: scipy.optimize's L-BFGS-B
   on the same J and ∇J (maxcor = the pairs, gtol = grad_rtol·‖∇J(K_0)‖_∞, ftol = cost_rtol), an unstable trial
   answered with J = +inf (it has no other way to see the margin), against our own two-loop L-BFGS.
4. N = 6: the relaxed (full) design and the decentralised ones (formation = ring, local): time, iterations, stop.
5. The number of L-BFGS pairs, ``--pairs`` on ``--peer-n``: time, iterations, J against the dense design's.
6. The memory estimate against tracemalloc's peak of building the problem, the start LQR and a four-step design
   (two L-BFGS pairs, so that its memory is full), for the ``--memory-n`` sizes (dense up to N = 6).
7. Per iteration, for the ``--step-n`` sizes: the inverse-Hessian model's own work (direction and update; dense D,
   and L-BFGS with its pairs full) against one evaluation of J and ∇J, interleaved, median of 7 (a ratio that a busy
   machine changes less than the times).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
import tracemalloc

import numpy as np
import scipy.optimize

from controller.config import DesignConfig, preset
from controller.cost import compute_closed_loop, compute_cost_and_gradient, compute_spectral_abscissa
from controller.design import BfgsSettings, design_gain
from controller.design_memory import check_design_memory, estimate_design_memory, format_bytes
from controller.lqr import design_lqr
from controller.quasi_newton import (
    SOLVER_DENSE,
    SOLVER_LIMITED,
    DenseInverseHessian,
    LimitedMemoryInverseHessian,
)
from controller.structure import design_structured_gain
from coopsim.errors import DesignError
from experiments.threads import limit_blas_threads

CENTER = np.array([1.769, 1.8, 1.0])
TRAVEL = np.array([-2.5, -2.7, 0.0])
RADIUS = 0.3


def build_ring_state(n: int, center, angle: float) -> tuple[float, ...]:
    """N robots at rest on a regular N-gon of RADIUS [m] about ``center``, first vertex at ``angle`` [rad]."""
    a = angle + 2 * np.pi * np.arange(n) / n
    pts = np.stack([RADIUS * np.cos(a), RADIUS * np.sin(a), np.zeros(n)], axis=1) + np.asarray(center)
    return tuple(np.concatenate([np.concatenate([p, p, np.zeros(3)]) for p in pts]).tolist())


def build_ring_config(n: int, max_time: float) -> DesignConfig:
    """The benchmark's problem for N robots (module docstring)."""
    return dataclasses.replace(
        preset("fast"),
        n_robots=n,
        edges=tuple(sorted({tuple(sorted((i, (i + 1) % n))) for i in range(n)})),
        start=build_ring_state(n, CENTER, 0.0),
        goal=build_ring_state(n, CENTER + TRAVEL, np.pi / 2),
        max_time=max_time,
        name=f"ring-N{n}",
    )


def _start(cfg: DesignConfig):
    problem = cfg.build_cost_problem()
    return problem, design_lqr(problem.model.A, problem.model.B, cfg.Q, cfg.R, margin=cfg.margin).K


def _row(label: str, r) -> str:
    star = "" if r.converged else "*"
    evals = sum(h.evaluations for h in r.history)
    return (
        f"{label:>6s}: {r.wall_time:7.1f} s, {r.iterations:5d} it, {evals:5d} ev, {r.stop_reason:20s} "
        f"J {r.cost:.8g}{star}"
    )


def bench_sizes(ns, max_time: float, dense_budget: int) -> None:
    print(
        f"1. dense BFGS against L-BFGS ({BfgsSettings.lbfgs_pairs} pairs), ring teams, cap {max_time:g} s; "
        f"dense only where its estimate fits {format_bytes(dense_budget)}:"
    )
    for n in ns:
        cfg = build_ring_config(n, max_time)
        problem, K0 = _start(cfg)
        n_free = K0.size
        est = {
            s: estimate_design_memory(problem, n_free, s, BfgsSettings.lbfgs_pairs)
            for s in (SOLVER_DENSE, SOLVER_LIMITED)
        }
        print(
            f"   N = {n}: {n_free} free entries; memory estimate dense {format_bytes(est[SOLVER_DENSE].total)}, "
            f"L-BFGS {format_bytes(est[SOLVER_LIMITED].total)}"
        )
        results = {}
        for solver in (SOLVER_DENSE, SOLVER_LIMITED):
            settings = dataclasses.replace(cfg.bfgs_settings(), solver=solver, memory_budget=dense_budget)
            try:
                results[solver] = r = design_gain(problem, K0, settings)
            except DesignError as exc:
                print(f"   {solver:>6s}: refused: {str(exc)[:110]}…")
                continue
            print("   " + _row(solver, r))
        if len(results) == 2:
            ratio = results[SOLVER_LIMITED].cost / results[SOLVER_DENSE].cost
            print(f"   J_lbfgs / J_bfgs = {ratio:.6f}")


def bench_big(n: int, max_time: float) -> None:
    cfg = build_ring_config(n, max_time)
    problem, K0 = _start(cfg)
    dense = estimate_design_memory(problem, K0.size, SOLVER_DENSE, BfgsSettings.lbfgs_pairs)
    print(f"2. N = {n} ({K0.size} free entries):")
    try:
        check_design_memory(dense)
        print(f"   dense BFGS would fit this machine: {dense.describe()}")
    except DesignError as exc:
        print(f"   dense BFGS (solver 'bfgs'): DesignError: {exc}")
    r = design_gain(problem, K0, cfg.bfgs_settings())
    print(f"   solver auto -> {r.solver}; need {r.memory.describe()}")
    print("   " + _row(r.solver, r) + f" (start J {r.history[0].cost:.8g})")


def run_scipy_lbfgsb(problem, K0: np.ndarray, settings: BfgsSettings):
    """scipy's L-BFGS-B on J(K) with the margin as J = +inf; (J, iterations, evaluations, seconds, message,
    slowest eigenvalue)."""
    shape = K0.shape
    evals = 0

    def fun(k):
        nonlocal evals
        evals += 1
        K = k.reshape(shape)
        if compute_spectral_abscissa(compute_closed_loop(problem, K)) > -settings.margin:
            return np.inf, np.zeros_like(k)
        cg = compute_cost_and_gradient(problem, K)
        return cg.cost, cg.gradient.ravel()

    g0 = compute_cost_and_gradient(problem, K0).gradient
    t0 = time.perf_counter()
    res = scipy.optimize.minimize(
        fun,
        K0.ravel(),
        jac=True,
        method="L-BFGS-B",
        options={
            "maxcor": settings.lbfgs_pairs,
            "gtol": settings.grad_rtol * float(np.abs(g0).max()),
            "ftol": settings.cost_rtol,
            "maxiter": settings.max_iterations,
            "maxfun": 20 * settings.max_iterations,
        },
    )
    K = res.x.reshape(shape)
    return (
        float(res.fun),
        int(res.nit),
        evals,
        time.perf_counter() - t0,
        str(res.message),
        compute_spectral_abscissa(compute_closed_loop(problem, K)),
    )


def bench_peer(ns, max_time: float) -> None:
    print("3. scipy L-BFGS-B (margin as J = +inf) against our L-BFGS (same J, ∇J, start, pairs):")
    for n in ns:
        cfg = build_ring_config(n, max_time)
        problem, K0 = _start(cfg)
        settings = dataclasses.replace(cfg.bfgs_settings(), solver=SOLVER_LIMITED)
        ours = design_gain(problem, K0, settings)
        J, nit, ev, t, msg, a = run_scipy_lbfgsb(problem, K0, settings)
        print(
            f"   N = {n}: ours  " + _row("lbfgs", ours) + f", slowest eigenvalue {ours.spectral_abscissa:.4g}"
        )
        print(
            f"   N = {n}: scipy  {t:7.1f} s, {nit:5d} it, {ev:5d} ev, J {J:.8g}, slowest eigenvalue {a:.4g} "
            f"(margin −{cfg.margin:g}); {msg}"
        )


def bench_n6(max_time: float) -> None:
    cfg = build_ring_config(6, max_time)
    problem, K0 = _start(cfg)
    print(f"4. N = 6, ring edges, cap {max_time:g} s:")
    r = design_gain(problem, K0, cfg.bfgs_settings())
    print("   " + _row("full", r) + f" ({r.solver}, {K0.size} entries)")
    for structure in ("formation", "local"):
        sd = design_structured_gain(problem, structure, cfg.bfgs_settings())
        print(
            "   "
            + _row(structure, sd.result)
            + f" ({sd.result.solver}, {int(sd.mask.sum())} entries, start {sd.start.method} {sd.start_time:.1f} s)"
        )


def bench_pairs(ns, pairs, max_time: float) -> None:
    print(f"5. L-BFGS pairs {', '.join(map(str, pairs))} against dense BFGS, cap {max_time:g} s:")
    for n in ns:
        cfg = build_ring_config(n, max_time)
        problem, K0 = _start(cfg)
        dense = design_gain(problem, K0, dataclasses.replace(cfg.bfgs_settings(), solver=SOLVER_DENSE))
        print(f"   N = {n}: " + _row("bfgs", dense))
        for m in pairs:
            settings = dataclasses.replace(cfg.bfgs_settings(), solver=SOLVER_LIMITED, lbfgs_pairs=m)
            r = design_gain(problem, K0, settings)
            print(f"   N = {n}: " + _row(f"m={m}", r) + f", J / J_bfgs {r.cost / dense.cost:.6f}")


def bench_memory(ns) -> None:
    print("6. memory estimate against the tracemalloc peak (problem + start LQR + 4 design steps):")
    for n in ns:
        solver = SOLVER_DENSE if n <= 6 else SOLVER_LIMITED
        cfg = dataclasses.replace(build_ring_config(n, 60.0), max_iterations=4)
        tracemalloc.start()
        try:
            problem, K0 = _start(cfg)
            settings = dataclasses.replace(cfg.bfgs_settings(), solver=solver, lbfgs_pairs=2)
            r = design_gain(problem, K0, settings)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        print(
            f"   N = {n:2d} {solver:5s}: peak {format_bytes(peak):>9s}, estimate {format_bytes(r.memory.total):>9s}, "
            f"ratio {r.memory.total / peak:.2f}"
        )


def bench_step_cost(ns, pairs: int) -> None:
    print(
        "7. per iteration: the inverse-Hessian model's direction + update against one J, ∇J (median of 7):"
    )
    rng = np.random.default_rng(0)
    for n in ns:
        cfg = build_ring_config(n, 60.0)
        problem, K0 = _start(cfg)
        size = K0.size
        dense = DenseInverseHessian(size)
        limited = LimitedMemoryInverseHessian(size, pairs)
        for model in (dense, limited):
            for _ in range(pairs if model is limited else 1):
                p = rng.standard_normal(size)
                model.update(p, p + 0.1 * rng.standard_normal(size))
        g = rng.standard_normal(size)
        p, q = rng.standard_normal(size), rng.standard_normal(size)
        q = q if p @ q > 0 else -q
        t = {"eval": [], "bfgs": [], "lbfgs": []}
        for _ in range(7):
            t0 = time.perf_counter()
            compute_cost_and_gradient(problem, K0)
            t["eval"].append(time.perf_counter() - t0)
            for name, model in (("bfgs", dense), ("lbfgs", limited)):
                t0 = time.perf_counter()
                model.compute_direction(g)
                model.update(p, q)
                t[name].append(time.perf_counter() - t0)
        med = {k: float(np.median(v)) for k, v in t.items()}
        print(
            f"   N = {n:2d} ({size} entries): J, ∇J {1e3 * med['eval']:8.2f} ms; dense {1e3 * med['bfgs']:8.2f} ms "
            f"({med['bfgs'] / med['eval']:.2f}×); L-BFGS {1e3 * med['lbfgs']:7.2f} ms ({med['lbfgs'] / med['eval']:.3f}×)"
        )


def find_dense_limit_n(budget: int, problem_of) -> int:
    """The smallest N whose dense design's estimate exceeds ``budget`` [bytes]."""
    n = 2
    while True:
        problem = problem_of(n)
        n_free = problem.model.n_inputs * problem.model.n_states
        if estimate_design_memory(problem, n_free, SOLVER_DENSE, BfgsSettings.lbfgs_pairs).total > budget:
            return n
        n += 1


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--max-time", type=float, default=120.0, help="cap of each design [s]")
    parser.add_argument(
        "--n", type=int, nargs="*", default=[2, 4, 6, 8, 16], help="sizes of part 1 (none: skip it)"
    )
    parser.add_argument("--big", type=int, default=50)
    parser.add_argument("--peer-n", type=int, nargs="*", default=[4, 8])
    parser.add_argument(
        "--dense-budget", type=float, default=2.0, help="[GiB] where the dense design must fit"
    )
    parser.add_argument("--skip-n6", action="store_true")
    parser.add_argument("--step-n", type=int, nargs="*", default=[4, 6, 7, 8, 16], help="sizes of part 7")
    parser.add_argument(
        "--no-limit-size",
        dest="limit_size",
        action="store_false",
        help="do not add the smallest N whose dense design exceeds --dense-budget to part 1",
    )
    parser.add_argument(
        "--memory-n", type=int, nargs="*", default=[2, 4, 6, 8, 16, 32], help="sizes of part 6"
    )
    parser.add_argument(
        "--pairs", type=int, nargs="*", default=[], help="L-BFGS pair counts to compare (part 5)"
    )
    args = parser.parse_args(argv)
    print(f"coopsim design-scale benchmark (BLAS libraries limited to one thread: {limit_blas_threads(1)})")
    if args.memory_n:
        bench_memory(args.memory_n)
    if args.step_n:
        bench_step_cost(args.step_n, BfgsSettings.lbfgs_pairs)
    budget = int(args.dense_budget * 2**30)
    n_limit = find_dense_limit_n(budget, lambda n: build_ring_config(n, args.max_time).build_cost_problem())
    print(f"dense BFGS stops fitting {format_bytes(budget)} at N = {n_limit}")
    if args.n:
        bench_sizes(sorted(set(args.n) | ({n_limit} if args.limit_size else set())), args.max_time, budget)
    if args.big:
        bench_big(args.big, args.max_time)
    if args.peer_n:
        bench_peer(args.peer_n, args.max_time)
    if not args.skip_n6:
        bench_n6(args.max_time)
    if args.pairs:
        bench_pairs(args.peer_n, args.pairs, args.max_time)
    return 0


if __name__ == "__main__":
    sys.exit(main())
