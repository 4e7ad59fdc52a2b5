"""Regenerate ``tests/golden/paper_short.json``: the headline metrics of the shortened paper experiment.

    python tests/golden/regenerate.py [--out FILE]

It runs exactly what ``tests/test_paper.py`` runs (``coopsim paper`` with :data:`SHORT_ARGS`, through
``experiments.paper.main``) and stores the metrics the test compares, with the versions they were made with. Golden
values move when the physics, the impedance layer or the design changes on purpose: regenerate, look at the diff,
and say why in the commit message.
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


def extract_headline(summary: dict) -> dict:
    """The golden metrics from a ``summary.json``: per scene and gain."""
    table = summary["table"]
    return {
        "bar_relaxed_peak_axial_force": table["bar"]["relaxed"]["peak_axial_force"]["worst"],
        "bar_lqr_peak_axial_force": table["bar"]["lqr"]["peak_axial_force"]["worst"],
        "bar_relaxed_rms_axial_force": table["bar"]["relaxed"]["rms_axial_force"]["worst"],
        "bar_lqr_rms_axial_force": table["bar"]["lqr"]["rms_axial_force"]["worst"],
        "free_relaxed_max_formation_error": table["free"]["relaxed"]["max_formation_error"]["worst"],
        "free_lqr_max_formation_error": table["free"]["lqr"]["max_formation_error"]["worst"],
        "free_relaxed_linear_deviation": table["free"]["relaxed"]["linear_deviation"]["worst"],
        "free_lqr_linear_deviation": table["free"]["lqr"]["linear_deviation"]["worst"],
    }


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
