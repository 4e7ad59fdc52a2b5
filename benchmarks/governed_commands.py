"""The base velocity a governed bench run asked, against the limit it was told: per Monte Carlo run of a
``coopsim bench`` output folder, the largest x or y of the platform law's feed-forward from the commanded ξ_d, ξ̇_d
(ṗ* = ċ_d − ψ̇_d e_z × o: :func:`controller.formation.compute_base_feed_forward`; recorded every 10 ms) and of the
centroid velocity ċ_d alone, each ÷ the sample's base velocity limit.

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
    from controller.formation import compute_base_feed_forward, compute_heading_weights
    from sim.record.npz import load_run_npz

    for name in args.controller:
        ratios, centroid = [], []
        for run in sorted((args.folder / "runs").glob(f"mc_*_{name}_p*")):
            manifest = json.loads((run / "manifest.json").read_text())
            limit = np.asarray(_find_limit(manifest)[:2])
            rec = load_run_npz(run / "run.npz")
            u, xi_d = np.asarray(rec.u), np.asarray(rec.xi_d)  # (T, N, 6), (T, N, 3)
            weights = compute_heading_weights(np.asarray(rec.xi)[0])
            law = compute_base_feed_forward(xi_d, u[:, :, :3], np.asarray(rec.platform)[:, :2], weights)
            ratios.append(float(np.max(np.abs(law).max(axis=0) / limit)))
            centroid.append(float(np.max(np.abs(u[:, :, :2].mean(axis=1)).max(axis=0) / limit)))
        if not ratios:
            print(f"{name}: no Monte Carlo runs in {args.folder}")
            continue
        r = np.array(ratios)
        print(f"{name}: {len(r)} runs, the law's feed-forward ÷ told: largest {r.max():.3f}, median "
              f"{np.median(r):.3f}, above 1: {int((r > 1).sum())}, above 1.02: {int((r > 1.02).sum())}; the "
              f"centroid's alone: largest {max(centroid):.3f}")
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
