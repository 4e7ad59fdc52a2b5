"""``coopsim design``: design the relaxed gain and the LQR baseline, write ``design.npz`` and ``design.json``.

    coopsim design [--preset fast|paper] [--config FILE] [--out DIR]

``--config`` reads a TOML file whose keys override the preset (see :mod:`controller.config`). Progress (iteration,
cost, gradient norm) goes to stderr. Both files are written atomically into DIR (default ``results/design/<preset>``).
Exit status: 0 done, 1 the design failed, 2 bad arguments or configuration.
"""

from __future__ import annotations

import argparse
import platform
import sys
from importlib import metadata
from pathlib import Path

from controller.config import PRESETS, hash_config, load_config, preset
from controller.io import save_design
from controller.pipeline import TeamDesign, run_design
from coopsim.atomic import write_json_atomic
from coopsim.errors import ConfigError, DesignError
from experiments.threads import limit_blas_threads


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("coopsim", "numpy", "scipy"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def write_design_files(out_dir: Path, team: TeamDesign, extra: dict | None = None) -> dict:
    """Write ``design.npz`` and ``design.json`` (configuration, its hash, the run's figures, versions) atomically
    into ``out_dir``; return the JSON content. ``extra`` adds keys at the front (e.g. the preset's name)."""
    meta = {**(extra or {}), "config_hash": hash_config(team.config), "config": team.config.to_dict(),
            **team.summary(), "versions": _versions()}
    save_design(out_dir / "design.npz", team.to_design())
    write_json_atomic(out_dir / "design.json", meta)
    return meta


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1 but received {text!r}")
    return value


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="coopsim design", description=__doc__.split("\n\n")[0])
    p.add_argument(
        "--preset", default="fast", help=f"base configuration: {' | '.join(PRESETS)} (default fast)"
    )
    p.add_argument("--config", type=Path, help="TOML file of DesignConfig fields overriding the preset")
    p.add_argument("--out", type=Path, help="output directory (default results/design/<preset>)")
    p.add_argument(
        "--every",
        type=_positive_int,
        default=10,
        help="print progress every this many iterations (default 10)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        config = preset(args.preset)
        if args.config is not None:
            config = load_config(args.config, base=config)
    except ConfigError as exc:
        print(f"coopsim design: {exc}", file=sys.stderr)
        return 2
    out = args.out if args.out is not None else Path("results") / "design" / args.preset
    limit_blas_threads(1)  # small matrices: one BLAS thread is several times faster (experiments/threads.py)
    every = args.every

    def progress(rec) -> None:
        if rec.iteration % every == 0:
            print(
                f"iter {rec.iteration:4d}  J {rec.cost:.8g}  |grad| {rec.grad_norm:.3e}  step {rec.step:.2e}  "
                f"t {rec.time:.2f}s",
                file=sys.stderr,
                flush=True,
            )

    print(
        f"coopsim design: preset {args.preset} ({config.name}), N = {config.n_robots}, T = {config.T} s, "
        f"σ = {config.margin} 1/s",
        file=sys.stderr,
    )
    try:
        team = run_design(config, progress=progress)
    except DesignError as exc:
        print(f"coopsim design: design failed: {exc}", file=sys.stderr)
        return 1
    r = team.result
    print(
        f"iter {r.iterations:4d}  J {r.cost:.8g}  |grad| {r.grad_norm:.3e}  stop: {r.stop_reason}  "
        f"(baseline J {team.baseline_cost:.6g}, {team.wall_time:.2f} s)",
        file=sys.stderr,
    )
    write_design_files(out, team, {"preset": args.preset,
                                   "config_file": str(args.config) if args.config is not None else None})
    print(f"wrote {out / 'design.npz'} and {out / 'design.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
