"""The base velocity a governed bench run asked, against the limit it was told: per Monte Carlo run of a
``coopsim bench`` output folder, the largest centroid velocity of the commanded ξ̇_d (x, y; what the platform law
follows, recorded every 10 ms) ÷ the sample's base velocity limit.

    python benchmarks/governed_commands.py results/bench [--controller relaxed-governor]

Prints per controller the runs, the largest ratio and how many runs exceeded 1 (and 1.02: the state the governor
reads at its update is one step old, the team's tracking error adds −K e).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folder", type=Path, help="a coopsim bench output folder (its runs/)")
    p.add_argument("--controller", nargs="*", default=["relaxed-governor", "lqr-governor"],
                   help="the run names' controller part (default relaxed-governor lqr-governor)")
    args = p.parse_args(argv)
    here = str(Path(__file__).resolve().parent)
    sys.path[:] = [x for x in sys.path if str(Path(x or ".").resolve()) != here]  # benchmarks/sim.py is not sim
    from sim.record.npz import load_run_npz

    for name in args.controller:
        ratios = []
        for run in sorted((args.folder / "runs").glob(f"mc_*_{name}_p*")):
            manifest = json.loads((run / "manifest.json").read_text())
            limit = _find_limit(manifest)
            u = np.asarray(load_run_npz(run / "run.npz").u)  # (T, N, 6)
            asked = np.abs(u[:, :, :2].mean(axis=1)).max(axis=0)  # (2,) x, y
            ratios.append(float(np.max(asked / np.asarray(limit[:2]))))
        if not ratios:
            print(f"{name}: no Monte Carlo runs in {args.folder}")
            continue
        r = np.array(ratios)
        print(f"{name}: {len(r)} runs, asked ÷ told: largest {r.max():.3f}, median {np.median(r):.3f}, "
              f"above 1: {int((r > 1).sum())}, above 1.02: {int((r > 1.02).sum())}")
    return 0


def _find_limit(manifest: dict) -> list[float]:
    """The base velocity limit [m/s, m/s, rad/s] the run's controller was told (its overrides)."""
    for key in ("overrides", "parameters", "values"):
        table = manifest.get(key) or {}
        if "limits.base_velocity" in table:
            return [float(v) for v in table["limits.base_velocity"]]
    raise KeyError(f"no limits.base_velocity in the run's manifest (keys {sorted(manifest)})")


if __name__ == "__main__":
    raise SystemExit(main())
