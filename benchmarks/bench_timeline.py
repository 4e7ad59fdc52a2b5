"""Where a bench slice's pool time goes, run by run: each run's start and end on its worker, its setup and files
beside its loop, the workers' idle time at the end, and what another submission order would give.

    python benchmarks/bench_timeline.py [--scenarios paper_bar] [--controllers NAME ...] [--jobs 2] [--ics I ...]
                                        [--max-duration S] [--show 8]

Plans the ideal block of ``coopsim bench --scenarios S --samples 0 --network none`` as the command does
(:func:`experiments.bench.plan_bench`, the same design cache) and runs it on the same batch runner
(:func:`experiments.runner.run_batch`, a local process pool of ``--jobs``), each run wrapped in a timer inside its
worker: wall-clock start and end (``time.time``, comparable across processes), the worker's pid, and the run's
own parts — the loop (the summary's ``wall_time``), ``run_simulation`` before and after it (building the run,
reading the stream back, the summary) and the files (``run.npz``, ``summary.json``, manifest, checksums).

Printed: the pool's wall time from the first submission to the last result; per worker, its first start, busy
seconds and its idle seconds before the last run ends (load imbalance); the runs' parts summed; the first run on
each worker against that controller's later runs (a cold worker's compiles); and the makespan of greedy list
scheduling of the measured run times in the plan's order and longest-first (what the runner's order is worth,
independent of the machine's load in the minute). The slowest runs are listed with their times.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]  # benchmarks/sim.py


def _timed_run(task) -> dict:
    """Worker: :func:`experiments.runner.execute_run`, with wall-clock start and end and the parts of the run."""
    import sim.loop as loop
    from experiments import runner

    inner = {}
    simulate = loop.run_simulation

    def timed_simulation(*a, **k):
        t = time.perf_counter()
        result = simulate(*a, **k)
        inner["simulate"] = time.perf_counter() - t
        inner["loop"] = result.summary["wall_time"]
        return result

    loop.run_simulation = timed_simulation  # execute_run imports it from sim.loop at call time
    start = time.time()
    t0 = time.perf_counter()
    try:
        row = runner.execute_run(task)
    finally:
        loop.run_simulation = simulate
    total = time.perf_counter() - t0
    return {**row, "_start": start, "_end": time.time(), "_pid": os.getpid(), "_total": total, **{
        f"_{k}": v for k, v in inner.items()}}


def makespan(times: list[float], workers: int) -> float:
    """Greedy list scheduling of ``times`` in their order on ``workers`` identical workers: the last end [s]."""
    free = [0.0] * workers
    for t in times:
        i = min(range(workers), key=free.__getitem__)
        free[i] += t
    return max(free)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenarios", nargs="+", default=["paper_bar"])
    p.add_argument("--controllers", nargs="+", default=None)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--ics", type=int, nargs="+", default=None)
    p.add_argument("--max-duration", type=float, default=None)
    p.add_argument("--show", type=int, default=8, help="list this many of the slowest runs")
    args = p.parse_args(argv)

    from controller.registry import BUILT_IN
    from coopsim.scenario import load_scenario
    from experiments.bench import _Designs, plan_bench
    from experiments.design import design_cache_dir
    from experiments.runner import ExecutorChoice, run_batch
    from experiments.threads import limit_blas_threads

    limit_blas_threads(1)
    controllers = args.controllers or list(BUILT_IN)
    scenarios = [load_scenario(s) for s in args.scenarios]
    with tempfile.TemporaryDirectory(prefix="coopsim_bench_timeline_") as tmp:
        t_plan = time.perf_counter()
        plan = plan_bench(scenarios, controllers, args.ics, None, Path(tmp), _Designs(None, design_cache_dir(),
                                                                                      lambda _m: None),
                          args.max_duration, lambda _m: None, network=None)
        t_plan = time.perf_counter() - t_plan
        tasks = [r.task for r in plan.runs]
        load0 = os.getloadavg()[0]
        t0 = time.time()
        batch = run_batch(tasks, ExecutorChoice(jobs=args.jobs), function=_timed_run)
        wall = time.time() - t0
        load1 = os.getloadavg()[0]
    if batch.failed:
        raise SystemExit(f"runs raised: {batch.failed}")
    rows = [batch.rows[t.name] for t in tasks]
    end = max(r["_end"] for r in rows)
    by_pid = defaultdict(list)
    for r in rows:
        by_pid[r["_pid"]].append(r)
    sim_total = sum(r["sim_time"] for r in rows)
    print(f"{' '.join(args.scenarios)}: {len(rows)} runs, {sim_total:,.0f} s simulated, {args.jobs} workers; plan "
          f"(designs from the cache) {t_plan:.1f} s; pool {wall:.1f} s from the first submission to the last result; "
          f"1-min load {load0:.1f} / {load1:.1f} ({os.cpu_count()} cores)")
    print(f"{'worker':>8} {'runs':>5} {'first start [s]':>16} {'busy [s]':>9} {'idle before the end [s]':>24}")
    idle_total = 0.0
    for pid, rs in by_pid.items():
        busy = sum(r["_end"] - r["_start"] for r in rs)
        idle_end = end - max(r["_end"] for r in rs)
        idle_total += idle_end
        print(f"{pid:>8} {len(rs):>5} {min(r['_start'] for r in rs) - t0:>16.2f} {busy:>9.1f} {idle_end:>24.2f}")
    parts = {"loop": sum(r["_loop"] for r in rows),
             "run_simulation beside the loop (build, read back, summary)": sum(r["_simulate"] - r["_loop"]
                                                                               for r in rows),
             "files (npz, summary, manifest, checksums)": sum(r["_total"] - r["_simulate"] for r in rows)}
    gaps = sum(r["_end"] - r["_start"] - r["_total"] for r in rows)
    print("the runs' worker seconds:")
    for name, v in parts.items():
        print(f"  {name:<62} {v:8.2f} s  ({1e3 * v / len(rows):6.1f} ms a run)")
    print(f"  {'wrapper (timing)':<62} {gaps:8.2f} s")
    per = defaultdict(list)
    for r in rows:
        per[r["controller"]].append(r["_total"] - r["_loop"])
    print("a run's time beside its loop (build, read back, files) per controller [ms]: "
          + "; ".join(f"{c} mean {1e3 * sum(v) / len(v):.0f}, max {1e3 * max(v):.0f}" for c, v in per.items()))
    cold = []
    for rs in by_pid.values():
        first = min(rs, key=lambda r: r["_start"])
        same = [r for r in rows if r["controller"] == first["controller"] and r is not first
                and r["has_object"] == first["has_object"]]
        if same:
            per_sim = sum(r["_total"] - r["_loop"] for r in same) / len(same)
            cold.append(first["_total"] - first["_loop"] - per_sim)
    if cold:
        print(f"first run on each worker, its setup beyond its controller's other runs': "
              f"{', '.join(f'{c:.2f}' for c in cold)} s")
    times = [r["_end"] - r["_start"] for r in rows]
    lpt = sorted(times, reverse=True)
    bound = sorted(range(len(rows)), key=lambda i: -tasks[i].duration)  # the runner's key: the run's bound
    print(f"makespan of the measured run times, greedy on {args.jobs} workers: plan order "
          f"{makespan(times, args.jobs):.1f} s, by duration bound (longest first, stable) "
          f"{makespan([times[i] for i in bound], args.jobs):.1f} s, by measured time (LPT) "
          f"{makespan(lpt, args.jobs):.1f} s; sum / workers {sum(times) / args.jobs:.1f} s; "
          f"idle at the end measured {idle_total:.1f} worker-s")
    print(f"the {args.show} slowest runs [s]: start, end, total, loop (start order of the pool):")
    for r in sorted(rows, key=lambda r: -(r["_end"] - r["_start"]))[: args.show]:
        print(f"  {r['name']:<52} {r['_start'] - t0:7.2f} {r['_end'] - t0:7.2f} {r['_total']:6.2f} "
              f"{r['_loop']:6.2f}")
    print("the last runs to end:")
    for r in sorted(rows, key=lambda r: r["_end"])[-2 * args.jobs:]:
        print(f"  {r['name']:<52} {r['_start'] - t0:7.2f} {r['_end'] - t0:7.2f} pid {r['_pid']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
