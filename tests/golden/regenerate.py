"""Regenerate ``tests/golden/paper_short.json``: the headline metrics of the shortened paper experiment.

    python tests/golden/regenerate.py [--out FILE]

It runs exactly what ``tests/test_paper.py`` runs (``coopsim paper`` with :data:`SHORT_ARGS`, through
``experiments.paper.main``) and stores the metrics the test compares, with the versions they were made with. Golden
values move when the physics, the impedance layer or the design changes on purpose: regenerate, look at the diff,
and say why in the commit message. The test allows each value :data:`TOLERANCE` of itself (by gain).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
from importlib import metadata
from pathlib import Path

GOLDEN = Path(__file__).with_name("paper_short.json")
#: the shortened experiment: fast preset, initial condition 0, at most 20 s simulated per run (the LQR squeeze peaks
#: at about 18 s), both gains in both scenes
SHORT_ARGS = ["--preset", "fast", "--ics", "0", "--max-duration", "20", "--jobs", "2"]


#: the golden values: (scene, gain, metric), each the worst over the runs; stored as ``<scene>_<gain>_<metric>``
HEADLINE = [(scene, gain, metric) for scene, metrics in (("bar", ("peak_axial_force", "rms_axial_force")),
                                                         ("free", ("max_formation_error", "linear_deviation")))
            for metric in metrics for gain in ("relaxed", "lqr")]
#: the tolerance of a golden value as a fraction [1] of its stored value, by gain. Measured against the stored
#: values: this machine (AMD EPYC: numpy's AVX-512 loops, OpenBLAS's Haswell kernels) and the same experiment under
#: NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL" OPENBLAS_CORETYPE=Sandybridge and under
#: NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4 AVX512_ICL" OPENBLAS_CORETYPE=Prescott. The relaxed gain's values moved by
#: up to 2.3e-4 (its BFGS design follows the BLAS kernels' rounding), the LQR's by 9e-11 (a Riccati solution).
#: 3e-3 is 13x the first; 1e-6 leaves 10 000x the second.
TOLERANCE = {"relaxed": 3e-3, "lqr": 1e-6}


def extract_headline(summary: dict) -> dict:
    """The golden metrics from a ``summary.json``: per scene and gain (:data:`HEADLINE`)."""
    table = summary["table"]
    return {f"{scene}_{gain}_{metric}": table[scene][gain][metric]["worst"] for scene, gain, metric in HEADLINE}


def headline_tolerances(values: dict[str, float]) -> dict[str, float]:
    """The absolute tolerance of each stored golden value in ``values`` [N or m]: :data:`TOLERANCE` of its gain
    times its size."""
    return {f"{scene}_{gain}_{metric}": TOLERANCE[gain] * abs(values[f"{scene}_{gain}_{metric}"])
            for scene, gain, metric in HEADLINE}


def _parser() -> argparse.ArgumentParser:
    from experiments.arguments import plain_text

    first, _usage, rest = plain_text(__doc__).split("\n\n", 2)
    p = argparse.ArgumentParser(prog="python tests/golden/regenerate.py", description=first, epilog=rest)
    p.add_argument("--out", type=Path, default=GOLDEN, help=f"where to write the golden values (default {GOLDEN})")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from experiments import paper

    with tempfile.TemporaryDirectory() as tmp:
        code = paper.main([*SHORT_ARGS, "--out", tmp])
        if code != 0:
            print(f"the shortened experiment failed (exit {code}); golden values not written", file=sys.stderr)
            return code
        summary = json.loads((Path(tmp) / "summary.json").read_text())
    golden = {
        "command": "python tests/golden/regenerate.py",
        "coopsim_paper_args": SHORT_ARGS,
        "units": "forces [N], lengths [m]",
        "versions": {p: metadata.version(p) for p in ("mujoco", "pin", "numpy", "scipy", "numba")},
        "machine": platform.machine(),
        "values": extract_headline(summary),
    }
    args.out.write_text(json.dumps(golden, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
