"""Decentralised gains: what a communication graph costs, for N = 2…8 robots (linear model); prints a table.

    python benchmarks/decentralised.py [--max-time 60] [--workers 2] [--n 2 3 4 6 8]

Problem: the ``fast`` preset's weights (Q = I, R = 20 I, S = I, q̄ = 1000, T = 20 s, σ = 0.01 1/s, its five
initial conditions); N robots at rest on a regular N-gon of 0.3 m radius centred at (1.769, 1.8, 1.0) m, goal the
same N-gon translated by (−2.5, −2.7, 0) m and turned 90° about the vertical. Rigid edge sets: path (i, i+1), ring
(path + (N−1, 0)), complete (all pairs); an edge set equal to an earlier one (N = 2: all three; N = 3: ring =
complete) is run once.

Gains: ``full`` (Algorithm 1 from the margin-σ LQR, as ``coopsim design``), ``formation`` (communication on the rigid
edges; skipped where it equals ``full``, i.e. complete edges), ``local`` (block-diagonal), each from
controller.structure.design_structured_gain with its own start search; and the standard LQR baseline
(Q = I, R = 1000 I, no margin). Every design is capped at ``--max-time`` seconds of Algorithm 1 (stop ``time_cap``
in the table: J is then an upper bound of that structure's local optimum). Design time includes the start search
(full: the LQR start). Figures: J (the design's cost, fine grid), max formation error over the motion
(|‖ξ_i − ξ_j‖ − rest| over the rigid edges, 0–600 s every 0.02 s, all five initial conditions) [mm], time until every
robot stays within 1 cm of its goal [s]. One BLAS thread per worker process.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from controller.config import DesignConfig, preset
from controller.cost import compute_cost
from controller.linear import formation_error, simulate_linear, time_to_goal
from controller.lqr import design_lqr
from controller.structure import build_gain_mask, design_structured_gain
from experiments.threads import limit_blas_threads

N_VALUES = (2, 3, 4, 6, 8)
EDGE_SETS = ("path", "ring", "complete")
STRUCTURES = ("full", "formation", "local")
CENTER = np.array([1.769, 1.8, 1.0])
TRAVEL = np.array([-2.5, -2.7, 0.0])
RADIUS = 0.3
SIM_DURATION, SIM_DT = 600.0, 0.02


def _polygon_state(n: int, center, angle: float) -> tuple[float, ...]:
    """N robots at rest on a regular N-gon of RADIUS [m] about ``center``, first vertex at ``angle`` [rad]."""
    a = angle + 2 * np.pi * np.arange(n) / n
    pts = np.stack([RADIUS * np.cos(a), RADIUS * np.sin(a), np.zeros(n)], axis=1) + np.asarray(center)
    return tuple(np.concatenate([np.concatenate([p, p, np.zeros(3)]) for p in pts]).tolist())


def build_edges(kind: str, n: int) -> tuple[tuple[int, int], ...]:
    """The rigid edge set ``kind`` (path, ring, complete) of N robots, without duplicates, as sorted pairs."""
    if kind == "path":
        pairs = [(i, i + 1) for i in range(n - 1)]
    elif kind == "ring":
        pairs = [(i, i + 1) for i in range(n - 1)] + [(0, n - 1)]
    else:
        pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    return tuple(sorted(set(pairs)))


def build_config(n: int, edges, max_time: float) -> DesignConfig:
    """The benchmark's design problem for N robots and rigid ``edges`` (module docstring)."""
    return dataclasses.replace(
        preset("fast"),
        n_robots=n,
        edges=edges,
        start=_polygon_state(n, CENTER, 0.0),
        goal=_polygon_state(n, CENTER + TRAVEL, np.pi / 2),
        max_time=max_time,
        name=f"decentralised-N{n}",
    )


def run_case(n: int, edge_kind: str, structure: str, label: str, max_time: float) -> dict:
    """Design one gain (or the LQR baseline) and measure it on the linear model; plain values for the table."""
    limit_blas_threads(1)
    cfg = build_config(n, build_edges(edge_kind, n), max_time)
    problem = cfg.build_cost_problem()
    m = problem.model
    t0 = time.perf_counter()
    if structure == "lqr":
        K = design_lqr(m.A, m.B, cfg.baseline_Q, cfg.baseline_R).K
        row = {"free": K.size, "start": "-", "iterations": 0, "stop": "-", "cost": compute_cost(problem, K)}
    else:
        d = design_structured_gain(problem, structure, cfg.bfgs_settings())
        K, r = d.result.K, d.result
        row = {
            "free": int(d.mask.sum()),
            "start": d.start.method.replace("own_loop_lqr", "own"),
            "iterations": r.iterations,
            "stop": r.stop_reason,
            "cost": r.cost,
        }
    row["time"] = time.perf_counter() - t0
    traj = simulate_linear(m.A, m.B, K, cfg.goal, problem.x0, duration=SIM_DURATION, dt=SIM_DT)
    row["formation_mm"] = 1e3 * formation_error(traj, cfg.edges, cfg.goal)
    row["goal_s"] = time_to_goal(traj, cfg.goal, tol=0.01)
    row.update(n=n, edges=edge_kind, n_edges=len(cfg.edges), structure=structure, label=label)
    return row


def list_cases(n_values) -> list[tuple[int, str, str, str]]:
    """(N, edge set, structure, label) to run, skipping edge sets and structures that repeat an earlier one (the
    label of the one run names the ones it stands for, e.g. ``full=formation``)."""
    cases = []
    for n in n_values:
        seen: list[tuple[tuple[int, int], ...]] = []
        for kind in EDGE_SETS:
            edges = build_edges(kind, n)
            if edges in seen:
                continue
            seen.append(edges)
            masks: dict[str, np.ndarray] = {}
            labels: dict[str, list[str]] = {}
            for s in STRUCTURES:
                mask = build_gain_mask(s, n, edges)
                same = next((t for t, other in masks.items() if np.array_equal(mask, other)), None)
                if same is None:
                    masks[s], labels[s] = mask, [s]
                else:
                    labels[same].append(s)
            cases += [(n, kind, s, "=".join(labels[s])) for s in masks]
            cases.append((n, kind, "lqr", "lqr"))
    return cases


def _aliases(n: int, kind: str) -> str:
    """The edge set's name with the later names it also stands for (N = 2: path = ring = complete)."""
    same = [k for k in EDGE_SETS if k != kind and build_edges(k, n) == build_edges(kind, n)]
    return "=".join([kind, *[k for k in same if EDGE_SETS.index(k) > EDGE_SETS.index(kind)]])


def print_table(rows: list[dict], max_time: float) -> None:
    head = (
        f"{'N':>2} {'edges':<18} {'gain':<14} {'free':>5} {'start':<14} {'iter':>5} {'stop':<18} "
        f"{'time [s]':>8} {'J':>10} {'J/J_full':>8} {'form. [mm]':>10} {'1 cm [s]':>8}"
    )
    print(head)
    print("-" * len(head))
    full_cost = {(r["n"], r["edges"]): r["cost"] for r in rows if r["structure"] == "full"}
    for r in rows:
        ratio = r["cost"] / full_cost[(r["n"], r["edges"])]
        label = r["label"].replace("formation", "form")
        edges = f"{_aliases(r['n'], r['edges'])} ({r['n_edges']})"
        print(
            f"{r['n']:>2} {edges:<18} {label:<14} {r['free']:>5} {r['start']:<14} {r['iterations']:>5} "
            f"{r['stop']:<18} {r['time']:>8.2f} {r['cost']:>10.2f} {ratio:>8.4f} {r['formation_mm']:>10.2f} "
            f"{r['goal_s']:>8.2f}"
        )
    print(
        f"(Algorithm 1 capped at {max_time:g} s per design: stop 'time_cap' means J is an upper bound; "
        f"'max_iterations' is the preset's 1000-step cap; a=b names structures with the same mask.)"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--max-time", type=float, default=60.0, help="cap of each design's Algorithm 1 [s]")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (one BLAS thread each)")
    parser.add_argument("--n", type=int, nargs="+", default=list(N_VALUES), help="team sizes")
    args = parser.parse_args(argv)
    cases = list_cases(args.n)
    print(f"coopsim decentralised-gain benchmark: {len(cases)} cases on {args.workers} worker(s)", flush=True)
    t0 = time.perf_counter()
    # longest first (large N) so that the pool ends evenly; the table is printed in the natural order
    order = sorted(range(len(cases)), key=lambda i: -cases[i][0])
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = {i: pool.submit(run_case, *cases[i], args.max_time) for i in order}
        rows = [futures[i].result() for i in range(len(cases))]
    print_table(rows, args.max_time)
    print(f"total wall time {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
