"""``coopsim design``: design the relaxed gain and the LQR baseline, write ``design.npz`` and ``design.json``.

    coopsim design [--scenario NAME|FILE.toml] [--preset fast|paper] [--config FILE] [--out DIR]

``--scenario`` designs for a scenario's team (its start is the scene's home grip points, its goal and rigid edges
the scenario's; ``coopsim scenarios`` lists the built-ins) into the design cache ``results/designs/<hash>/`` that
``coopsim simulate`` reads; without it, the paper's two robots. ``--config`` reads a TOML file whose keys override
the preset (see :mod:`controller.config`). Progress (iteration, cost, gradient norm) goes to stderr. Both files are
written atomically into DIR (default ``results/design/<preset>``, or the cache with ``--scenario``).
Exit status: 0 done, 1 the design failed, 2 bad arguments or configuration.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import sys
from importlib import metadata
from pathlib import Path

from controller.config import PRESETS, DesignConfig, hash_config, load_config, preset
from controller.io import Design, load_design, save_design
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


DESIGN_CACHE = Path("results") / "designs"
"""Designs by configuration hash: ``DESIGN_CACHE/<hash[:12]>/design.npz`` (``coopsim design --scenario``, and
``coopsim simulate`` without ``--design``)."""


def find_cached_design_dir(config: DesignConfig, cache: Path = DESIGN_CACHE) -> Path:
    """The cache folder of ``config``'s design."""
    return Path(cache) / hash_config(config)[:12]


def write_design_files(out_dir: Path, team: TeamDesign, extra: dict | None = None) -> dict:
    """Write ``design.json`` (configuration, its hash, the run's figures, versions), then ``design.npz`` (which
    carries the same hash, so that a reader can tell a mismatched pair), each atomically, into ``out_dir``; return
    the JSON content. ``extra`` adds keys at the front (e.g. the preset's name)."""
    digest = hash_config(team.config)
    meta = {**(extra or {}), "config_hash": digest, "config": team.config.to_dict(),
            **team.summary(), "versions": _versions()}
    write_json_atomic(out_dir / "design.json", meta)
    save_design(out_dir / "design.npz", dataclasses.replace(team.to_design(), config_hash=digest))
    return meta


def obtain_design(config: DesignConfig, directory: Path, log=lambda _msg: None,
                  extra: dict | None = None) -> tuple[Design, dict]:
    """The design of ``config`` in ``directory``: reused when ``design.npz`` there carries ``config``'s hash (and
    ``design.json`` is readable), otherwise designed and written (:func:`write_design_files`)."""
    npz, meta_path = Path(directory) / "design.npz", Path(directory) / "design.json"
    digest = hash_config(config)
    if npz.is_file() and meta_path.is_file():
        try:
            design = load_design(npz)
            meta = json.loads(meta_path.read_text())
        except (ConfigError, ValueError):
            design, meta = None, {}
        if design is not None and design.config_hash == digest and meta.get("config_hash") == digest:
            log(f"reusing the cached design {npz} (configuration hash {digest[:12]})")
            return design, meta
    log(f"designing the relaxed gain and the LQR baseline ({config.name}, N = {config.n_robots}) ...")
    team = run_design(config)
    meta = write_design_files(Path(directory), team, extra)
    r = team.result
    log(f"design: J {r.cost:.6g} after {r.iterations} iterations ({r.stop_reason}), {team.wall_time:.1f} s "
        f"-> {npz}")
    return load_design(npz), meta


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
    p.add_argument("--scenario", help="design for this scenario (a built-in name or a .toml file; "
                                      "`coopsim scenarios` lists them); default: the paper's two robots")
    p.add_argument(
        "--preset", default=None, help=f"base configuration: {' | '.join(PRESETS)} (default fast, or the "
                                       "scenario's)"
    )
    p.add_argument("--config", type=Path, help="TOML file of DesignConfig fields overriding the preset")
    p.add_argument("--structure", default=None,
                   help="also design the decentralised gain K_decentralised with this communication structure: "
                        "local | formation | full (controller.structure)")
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
        if args.scenario is not None:
            from sim.scenario import load_scenario

            scenario = load_scenario(args.scenario)
            config = scenario.design_config(args.preset)
        else:
            scenario, config = None, preset(args.preset or "fast")
        if args.config is not None:
            config = load_config(args.config, base=config)
        if args.structure is not None:
            config = dataclasses.replace(config, structure=args.structure)
    except ConfigError as exc:
        print(f"coopsim design: {exc}", file=sys.stderr)
        return 2
    preset_name = args.preset or (scenario.preset if scenario is not None else "fast")
    if args.out is not None:
        out = args.out
    elif scenario is not None:
        out = find_cached_design_dir(config)
    else:
        out = Path("results") / "design" / preset_name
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
        f"coopsim design: {'scenario ' + scenario.name + ', ' if scenario else ''}preset {preset_name} "
        f"({config.name}), N = {config.n_robots}, T = {config.T} s, "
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
    if team.structured is not None:
        sd = team.structured
        print(f"decentralised ({sd.structure}, {int(sd.mask.sum())} free entries, start: {sd.start.method}): "
              f"J {sd.result.cost:.8g} after {sd.result.iterations} iterations, stop: {sd.result.stop_reason}, "
              f"slowest eigenvalue {sd.result.spectral_abscissa:.4g} 1/s", file=sys.stderr)
    write_design_files(out, team, {"preset": preset_name, "scenario": scenario.name if scenario else None,
                                   "config_file": str(args.config) if args.config is not None else None})
    print(f"wrote {out / 'design.npz'} and {out / 'design.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
