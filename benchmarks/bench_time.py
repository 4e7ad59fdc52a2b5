"""A finished ``coopsim bench``'s time against its physical limit, from its folder: the simulated seconds, the limit
by issue 31's rule (each team's object scene at its plain ``mj_step`` rate, measured now on this machine, ÷ the
workers), the runs' own loop time, and per controller its loop time, simulated seconds and real-time factor.

    python benchmarks/bench_time.py results/bench --wall 2854 [--workers 2]

``--wall``: the bench's wall time [s] (its leaderboard.md says it). Plain ``mj_step`` is measured for 1 s per team
(contacts off, as benchmarks/bench.py measures it), so run this on a quiet machine.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folder", type=Path, help="a coopsim bench output folder (its results.parquet)")
    p.add_argument("--wall", type=float, required=True, help="the bench's wall time [s]")
    p.add_argument("--workers", type=int, default=2, help="the bench's workers (default 2)")
    args = p.parse_args(argv)
    here = Path(__file__).resolve().parent
    sys.path[:] = [x for x in sys.path if Path(x or ".").resolve() != here]  # benchmarks/sim.py is not sim
    import pandas as pd

    from coopsim.scenario import load_scenario
    from experiments.threads import limit_blas_threads

    sys.path.insert(0, str(here))
    from bench import measure_plain_rate  # benchmarks/bench.py
    sys.path.pop(0)

    limit_blas_threads(1)
    table = pd.read_parquet(args.folder / "results.parquet")
    limit = 0.0
    for name, simulated in table.groupby("scenario")["sim_time"].sum().items():
        team = "paper_bar" if name == "paper_free" else name.removesuffix("_free")  # the object scene's rate
        rate, _ = measure_plain_rate(load_scenario(team), 1.0)
        limit += simulated / rate
    limit /= args.workers
    loops = table["wall_time"].sum() / args.workers
    print(f"{len(table)} runs, {table['sim_time'].sum():,.0f} s simulated; limit {limit:,.0f} s; wall {args.wall:,.0f} s "
          f"= {args.wall / limit:.2f} x the limit; the loops' own time / {args.workers} workers {loops:,.0f} s = "
          f"{loops / limit:.2f} x; outside the loops {args.wall - loops:,.0f} s")
    per = table.groupby("controller").agg(runs=("wall_time", "size"), wall=("wall_time", "sum"),
                                          simulated=("sim_time", "sum"))
    per["real_time_factor"] = per.simulated / per.wall
    print(per.sort_values("wall", ascending=False).to_string(float_format=lambda v: f"{v:,.1f}"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
