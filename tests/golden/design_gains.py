"""Design-gain comparison, the guard of every change to Algorithm 1: design every built-in again and compare exactly.

    python tests/golden/design_gains.py make FILE.npz     # every gain and cost history (about 3 min, one BLAS thread)
    python tests/golden/design_gains.py compare A.npz B.npz   # prints each difference; "differences: 0" is the pass

The designs: both presets; every built-in scenario's own design configuration; the ``fast`` preset and
three_arm_plate with a ``local`` decentralised gain; a six-robot ring (benchmarks/design_scale.py's team) with a
``formation`` gain. Kept per design: the relaxed K, its cost history and the decentralised K. Exact equality is
meaningful between two runs on the same machine only (another CPU's BLAS rounds differently).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

BUILT_INS = (
    "paper_bar",
    "paper_free",
    "panda_bar",
    "three_arm_plate",
    "four_arm_plate",
    "ur5_bar",
    "mixed_bar",
    "four_arm_box",
    "ur5_panda_bar",
)


def _ring_state(n: int, center, angle: float) -> tuple[float, ...]:
    a = angle + 2 * np.pi * np.arange(n) / n
    pts = np.stack([0.3 * np.cos(a), 0.3 * np.sin(a), np.zeros(n)], axis=1) + np.asarray(center)
    return tuple(np.concatenate([np.concatenate([p, p, np.zeros(3)]) for p in pts]).tolist())


def build_ring_config(n: int, max_time: float):
    """benchmarks/design_scale.py's ring team (written out here, so that an older tree can run this file)."""
    from controller.config import preset

    center = np.array([1.769, 1.8, 1.0])
    return dataclasses.replace(
        preset("fast"),
        n_robots=n,
        edges=tuple(sorted({tuple(sorted((i, (i + 1) % n))) for i in range(n)})),
        start=_ring_state(n, center, 0.0),
        goal=_ring_state(n, center + np.array([-2.5, -2.7, 0.0]), np.pi / 2),
        max_time=max_time,
        name=f"ring-N{n}",
    )


def list_configs():
    """(label, DesignConfig) of every design compared."""
    from controller.config import preset
    from coopsim.scenario import load_scenario

    out = [(f"preset-{p}", preset(p)) for p in ("fast", "paper")]
    out.append(("preset-fast-local", dataclasses.replace(preset("fast"), structure="local")))
    out += [(f"scenario-{s}", load_scenario(s).design_config(None)) for s in BUILT_INS]
    three = load_scenario("three_arm_plate").design_config(None)
    out.append(("three_arm_plate-local", dataclasses.replace(three, structure="local")))
    out.append(("ring6-formation", dataclasses.replace(build_ring_config(6, 600.0), structure="formation")))
    return out


def make(path: Path) -> None:
    from controller.pipeline import run_design
    from experiments.threads import limit_blas_threads

    limit_blas_threads(1)
    arrays = {}
    for label, config in list_configs():
        team = run_design(config)
        arrays[f"{label}:relaxed"] = team.result.K
        arrays[f"{label}:cost_history"] = team.result.cost_history
        if team.structured is not None:
            arrays[f"{label}:decentralised"] = team.structured.result.K
        print(f"{label}: J {team.result.cost:.12g} after {team.result.iterations} iterations", flush=True)
    np.savez(path, **arrays)


def compare(a: Path, b: Path) -> int:
    A, B = np.load(a), np.load(b)
    differences = sorted(set(A.files) ^ set(B.files))
    for key in differences:
        print(f"{key}: only in {'A' if key in A.files else 'B'}")
    for key in sorted(set(A.files) & set(B.files)):
        # exact on purpose: A and B are made on the same machine, before and after a change
        if A[key].shape != B[key].shape or not np.array_equal(A[key], B[key]):
            differences.append(key)
            print(f"{key}: differs")
    print(f"{len(set(A.files) | set(B.files))} arrays; differences: {len(differences)}")
    return 1 if differences else 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("make").add_argument("path", type=Path)
    c = sub.add_parser("compare")
    c.add_argument("a", type=Path)
    c.add_argument("b", type=Path)
    args = parser.parse_args(argv)
    if args.command == "make":
        make(args.path)
        return 0
    return compare(args.a, args.b)


if __name__ == "__main__":
    sys.exit(main())
