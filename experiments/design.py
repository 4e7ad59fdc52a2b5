"""``coopsim design``: design the relaxed gain and the LQR baseline, write ``design.npz`` and ``design.json``.

    coopsim design [--scenario NAME|FILE.toml] [--preset fast|paper] [--config FILE] [--out DIR] [--accept-unconverged]

``--scenario`` designs for a scenario's team (its start is the scene's home grip points, its goal and rigid edges
the scenario's; ``coopsim scenarios`` lists the built-ins); without it, the paper's two robots. ``--config`` reads a
TOML file whose keys override the preset (see :mod:`controller.config`). Progress (iteration, cost, gradient norm)
goes to stderr. The two files are written as one unit into DIR (default ``results/design/<preset>``, or the cache
with ``--scenario``) and into the design cache that ``coopsim simulate``, ``sweep``, ``bench`` and ``paper`` look in.
A design stopped by a cap (``max_iterations``, ``max_time``) or a failed line search has not converged: it is written
only with ``--accept-unconverged``, and its ``design.json`` says ``"converged": false``.
Exit status: 0 done, 1 the design failed or did not converge (nothing written) or the files could not be written,
2 bad arguments or configuration, 130 interrupted (nothing written).

The design cache (``<cache>/<hash[:12]>/design.npz`` and ``design.json``, by configuration hash) is, first found:
``$COOPSIM_DESIGN_CACHE`` when set; else ``results/designs`` in the current folder when it is (or can be made)
writable — this is the ``results/`` folder that appears in the current folder even when a command writes its
results elsewhere (``--out``); else ``$XDG_CACHE_HOME/coopsim/designs`` (``~/.cache/coopsim/designs`` without
``XDG_CACHE_HOME``), said in one line on stderr. When none is writable the command stops before any work (exit 2),
naming them. ``coopsim sweep`` and ``coopsim bench`` take ``--design-cache DIR`` instead.

:func:`check_design_matches` refuses a design (``--design``) made for another problem than the scenario it is run
in: another number of robots, other rigid edges, another start formation or another goal.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shutil
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from controller.config import PRESETS, DesignConfig, hash_config, load_config, preset
from controller.design import estimate_gain_design_memory
from controller.io import Design, load_design, save_design
from controller.pipeline import TeamDesign, run_design
from coopsim.atomic import atomic_path
from coopsim.errors import ConfigError, DesignError, describe_interrupt, interrupt_exit_status
from experiments.arguments import (
    check_output_dir,
    describe,
    describe_os_error,
    find_write_problem,
    naming_flag,
    positive_int,
)
from experiments.provenance import build_provenance, hash_file
from experiments.threads import limit_blas_threads

DESIGN_CACHE = Path("results") / "designs"
"""The default design cache, relative to the working directory (:func:`design_cache_dir` says which folder is used:
the environment variable ``COOPSIM_DESIGN_CACHE`` names another; a fallback is used where this one is not writable).
Passed as the ``cache`` of :func:`find_cached_design_dir`, this very object means "the default": it is resolved by
:func:`design_cache_dir`."""
NPZ_SHA256_KEY = "design_npz_sha256"
"""The key of ``design.json`` holding the SHA-256 of the ``design.npz`` written with it: what makes them a pair."""
_ANNOUNCED: set[Path] = set()  # the fallback caches already said on stderr (once per process)


def _user_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/coopsim/designs``, or ``~/.cache/coopsim/designs`` without ``XDG_CACHE_HOME``."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path("~/.cache").expanduser())
    return Path(base) / "coopsim" / "designs"


def design_cache_dir() -> Path:
    """The design cache folder: ``$COOPSIM_DESIGN_CACHE`` if set; else :data:`DESIGN_CACHE` if it is, or can be
    made, writable; else :func:`_user_cache_dir` (said once on stderr). ConfigError naming both when neither can be
    written (the design would be lost after it is made)."""
    explicit = os.environ.get("COOPSIM_DESIGN_CACHE")
    if explicit:
        return Path(explicit)
    default = Path.cwd() / DESIGN_CACHE
    problem = find_write_problem(default)
    if problem is None:
        return DESIGN_CACHE
    fallback = _user_cache_dir()
    fallback_problem = find_write_problem(fallback)
    if fallback_problem is not None:
        raise ConfigError(f"no writable design cache: {default}: {problem}; {fallback}: {fallback_problem}; set "
                          "COOPSIM_DESIGN_CACHE to a writable folder (or give --design-cache DIR where the command "
                          "has it)")
    if fallback not in _ANNOUNCED:
        _ANNOUNCED.add(fallback)
        print(f"coopsim: the design cache is {fallback} ({default}: {problem}; COOPSIM_DESIGN_CACHE names "
              "another)", file=sys.stderr, flush=True)
    return fallback


def find_cached_design_dir(config: DesignConfig, cache: Path | None = None) -> Path:
    """The cache folder of ``config``'s design (in ``cache``; None or :data:`DESIGN_CACHE` itself: the folder of
    :func:`design_cache_dir`)."""
    if cache is None or cache is DESIGN_CACHE:
        cache = design_cache_dir()
    return Path(cache) / hash_config(config)[:12]


def write_design_pair(out_dir: Path, write_npz: Callable[[Path], object], meta: dict) -> dict:
    """Write ``design.npz`` (by ``write_npz(path)``) and ``design.json`` (``meta`` plus the npz's SHA-256) into
    ``out_dir`` as one unit; return the JSON content.

    Both are written to temporary files first; only then is the old ``design.json`` removed, the npz moved into place
    and the json after it. A failure at any point leaves the old pair, or an npz without a json — never a json beside
    an npz it was not written with (:func:`read_design_pair` trusts neither a lone npz nor a mismatched pair).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path = out_dir / "design.json"
    with atomic_path(json_path) as tmp_json:
        with atomic_path(out_dir / "design.npz") as tmp_npz:
            write_npz(tmp_npz)
            meta = {**meta, NPZ_SHA256_KEY: hash_file(tmp_npz)}
            tmp_json.write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
            json_path.unlink(missing_ok=True)
    return meta


def write_design_files(out_dir: Path, team: TeamDesign, extra: dict | None = None,
                       provenance: dict | None = None) -> dict:
    """Write ``team``'s ``design.npz`` (carrying the configuration hash) and ``design.json`` (configuration, its
    hash, whether it converged, the run's figures, provenance) into ``out_dir`` as one unit (:func:`write_design_pair`);
    return the JSON content. ``extra`` adds keys at the front (e.g. the preset's name)."""
    digest = hash_config(team.config)
    meta = {**(extra or {}), "config_hash": digest, "config": team.config.to_dict(), **team.summary(),
            "provenance": provenance if provenance is not None else build_provenance()}
    design = dataclasses.replace(team.to_design(), config_hash=digest)
    return write_design_pair(out_dir, lambda path: save_design(path, design), meta)


def read_design_pair(directory: Path, digest: str) -> tuple[Design, dict] | None:
    """The design in ``directory`` if ``design.npz`` and ``design.json`` are both there, readable, carry the
    configuration hash ``digest``, and the json names the npz's SHA-256 (when it records one); else None."""
    npz, meta_path = Path(directory) / "design.npz", Path(directory) / "design.json"
    if not (npz.is_file() and meta_path.is_file()):
        return None
    try:
        design = load_design(npz)
        meta = json.loads(meta_path.read_text())
        sha_ok = NPZ_SHA256_KEY not in meta or meta[NPZ_SHA256_KEY] == hash_file(npz)
    except (ConfigError, ValueError, OSError):
        return None
    if design.config_hash != digest or meta.get("config_hash") != digest or not sha_ok:
        return None
    return design, meta


def _copy_pair(source: Path, target: Path, meta: dict) -> None:
    """Copy the trusted pair of ``source`` (its json content ``meta``) into ``target``, as one unit."""
    body = {k: v for k, v in meta.items() if k != NPZ_SHA256_KEY}
    write_design_pair(target, lambda path: shutil.copyfile(Path(source) / "design.npz", path), body)


def _store_in_cache(config: DesignConfig, directory: Path, meta: dict, log) -> None:
    """Put the pair of ``directory`` into the design cache too (a failure there only costs a later re-design)."""
    try:
        cache_dir = find_cached_design_dir(config)
    except ConfigError as exc:  # no writable cache: the design stays where it was written
        log(f"note: the design is not cached: {exc}")
        return
    if Path(cache_dir).resolve() == Path(directory).resolve() or read_design_pair(cache_dir, meta["config_hash"]):
        return
    try:
        _copy_pair(directory, cache_dir, meta)
    except OSError as exc:
        log(f"note: could not store the design in the cache {cache_dir}: {describe_os_error(exc)}")


def obtain_design(config: DesignConfig, directory: Path, log=lambda _msg: None,
                  extra: dict | None = None) -> tuple[Design, dict]:
    """The design of ``config`` in ``directory``: reused when the pair there carries ``config``'s hash
    (:func:`read_design_pair`), else copied from the design cache when the cache holds it, else designed; a design
    made here is written into ``directory`` and into the cache. A design that did not converge is used, with a
    warning in the log. ConfigError, before any work, when ``directory`` cannot be written."""
    directory = Path(directory)
    digest = hash_config(config)
    found = read_design_pair(directory, digest)
    if found is not None:
        log(f"reusing the design {directory / 'design.npz'} (configuration hash {digest[:12]})")
        return found
    # before anything is designed or copied: a folder that cannot be written would lose the design made for it
    check_output_dir(directory, "the design folder")
    try:
        cache_dir = find_cached_design_dir(config)
    except ConfigError:  # no writable cache (said when the design is stored): design into ``directory`` alone
        cache_dir = None
    cached = None if cache_dir is None else read_design_pair(cache_dir, digest)
    if cached is not None:
        _copy_pair(cache_dir, directory, cached[1])
        log(f"reusing the cached design {cache_dir / 'design.npz'} (configuration hash {digest[:12]}) "
            f"-> {directory / 'design.npz'}")
        return read_design_pair(directory, digest) or cached
    log(f"designing the relaxed gain and the LQR baseline ({config.name}, N = {config.n_robots}) ...")
    team = run_design(config)
    meta = write_design_files(directory, team, extra)
    r = team.result
    log(f"design: J {r.cost:.6g} after {r.iterations} iterations ({r.stop_reason}"
        f"{'' if team.converged else ': NOT CONVERGED'}), {team.wall_time:.1f} s -> {directory / 'design.npz'}")
    _store_in_cache(config, directory, meta, log)
    return load_design(directory / "design.npz"), meta


MATCH_TOLERANCE = 1e-3
"""[m] how far a design's start formation and goal may lie from a scenario's (after the yaw and translation that
carry one start onto the other, as ``sim.frame_map`` does) for the design to be the scenario's: the frame map's own
tolerance."""


def _describe_points(points) -> str:
    return str(np.round(np.asarray(points, float), 3).tolist())


def check_design_matches(design, scenario, path, *, preset: str | None = None, scenario_arg: str | None = None,
                         warn: Callable[[str], None] | None = None) -> None:
    """Refuse (ConfigError naming the design file ``path`` and the scenario) a design made for another problem than
    ``scenario``'s: another number of robots, other rigid edges, a start formation not congruent to the scenario's,
    or a goal elsewhere than the scenario's once the design's start is carried onto the scenario's by a yaw and a
    translation (the map ``sim.frame_map`` applies when it runs a design in a scene; a design made in another frame
    is accepted). The scenario's problem is ``scenario.design_config(preset)``'s (its start, goal and edges do not
    depend on the preset). ``scenario_arg``: how the user named the scenario (its TOML file), for the hint. A design
    object without ``x_e``, ``x0`` or ``edges`` cannot be checked: ``warn`` (default: stderr) says so loudly."""
    from sim.frame_map import fit_frame_map, positions

    where = f"--design {path}"
    if any(getattr(design, key, None) is None for key in ("x_e", "x0", "edges", "n_robots")):
        message = (f"WARNING: {where}: the design carries no goal, start or edges to compare with scenario "
                   f"{scenario.name}'s; it is run as it is, and drives the team to its own goal")
        (warn or (lambda m: print(m, file=sys.stderr, flush=True)))(message)
        return
    config = scenario.design_config(preset)
    reasons = []
    if int(design.n_robots) != config.n_robots:
        reasons.append(f"the design is for {int(design.n_robots)} robots; the scene has {config.n_robots} arms")
    else:
        mine = sorted(tuple(sorted(map(int, e))) for e in np.asarray(design.edges).reshape(-1, 2))
        theirs = sorted(tuple(sorted(map(int, e))) for e in config.edges)
        if mine != theirs:
            reasons.append(f"its rigid edges are {mine}, the scenario's {theirs}")
        start = positions(config.initial_conditions()[0])
        try:
            fmap = fit_frame_map(np.asarray(design.x0)[0], start, tol=MATCH_TOLERANCE)
        except ConfigError:
            reasons.append(f"its start formation {_describe_points(positions(np.asarray(design.x0)[0]))} m is not "
                           f"the scenario's {_describe_points(start)} m under any yaw and translation")
        else:
            goal, expected = positions(fmap.state_to_sim(design.x_e)), positions(config.goal)
            gap = float(np.abs(goal - expected).max())
            if gap > MATCH_TOLERANCE:
                reasons.append(f"it drives the grip points to {_describe_points(goal)} m (in the scenario's frame), "
                               f"the scenario's goal is {_describe_points(expected)} m ({gap:.3f} m apart)")
    if not reasons:
        return
    origin = ""
    try:  # the design.json written with it, when there is one: it names the scenario it was made for
        meta = json.loads((Path(path).parent / "design.json").read_text())
        made_for = meta.get("scenario") if meta.get("config_hash") == design.config_hash else None
    except (OSError, ValueError, AttributeError):
        made_for = None
    if made_for and made_for != scenario.name:
        origin = f" (its design.json says it was made for scenario {made_for})"
    named = scenario_arg or scenario.name
    raise ConfigError(f"{where}: a design for another problem than scenario {scenario.name}'s{origin}: "
                      f"{'; '.join(reasons)}. Run without --design (the scenario's design is made and cached), or "
                      f"make one with `coopsim design --scenario {named} --out DIR` and give --design DIR/design.npz")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="coopsim design", description=describe(__doc__))
    p.add_argument("--scenario", help="design for this scenario (a built-in name or a .toml file; "
                                      "`coopsim scenarios` lists them); default: the paper's two robots")
    p.add_argument("--preset", default=None,
                   help=f"base configuration: {' | '.join(PRESETS)} (default fast, or the scenario's)")
    p.add_argument("--config", type=Path, help="TOML file of DesignConfig fields overriding the preset")
    p.add_argument("--structure", default=None,
                   help="also design the decentralised gain K_decentralised with this communication structure: "
                        "local | formation | full (controller.structure)")
    p.add_argument("--out", type=Path, help="output directory (default results/design/<preset>)")
    p.add_argument("--every", type=positive_int, default=10,
                   help="print progress every this many iterations (default 10)")
    p.add_argument("--accept-unconverged", action="store_true",
                   help="write a design that stopped on a cap (max_iterations, max_time) or a failed line search, "
                        "and exit 0 (default: write nothing and exit 1)")
    return p


def _read_config(args) -> tuple[object, DesignConfig, str]:
    """The scenario (or None), the design configuration and the preset's name; ConfigError naming the flag."""
    scenario = None
    if args.scenario is not None:
        from coopsim.scenario import load_scenario

        with naming_flag(f"--scenario {args.scenario}"):
            scenario = load_scenario(args.scenario)
        with naming_flag(f"--preset {args.preset}"):
            config = scenario.design_config(args.preset)
    else:
        with naming_flag(f"--preset {args.preset}"):
            config = preset(args.preset or "fast")
    if args.config is not None:
        with naming_flag(f"--config {args.config}"):
            config = load_config(args.config, base=config)
    if args.structure is not None:
        with naming_flag(f"--structure {args.structure}"):
            config = dataclasses.replace(config, structure=args.structure)
    return scenario, config, args.preset or (scenario.preset if scenario is not None else "fast")


def _report_demand(team, scenario) -> dict:
    """Print what each gain asks of the hardware along its nominal trajectory from the first initial condition
    (:mod:`controller.demand`), against the scenario's limits (a warning per limit exceeded, and the least time the
    goal needs under them); return it for design.json."""
    from controller.demand import compute_design_demand, compute_least_time, state_positions
    from controller.formation import compute_heading_weights
    from controller.limits import Limits

    design = team.to_design()
    limits = scenario.limits if scenario is not None else Limits()
    n = design.n_robots
    start = state_positions(np.asarray(design.x0)[0], n)
    edge = tuple(int(v) for v in np.asarray(design.edges).reshape(-1, 2)[0]) if len(design.edges) else (0, 1)
    weights = compute_heading_weights(start, edge)
    horizon = max(4.0 * design.T, 60.0)
    out = {}
    print(f"what the gains ask along their nominal trajectories (linear model, from IC 0, {horizon:g} s); "
          f"limits: {limits.describe()}", file=sys.stderr)
    for name, K in design.gains.items():
        demand = compute_design_demand(design.A, design.B, np.asarray(K), np.asarray(design.x0)[0], design.x_e,
                                       weights, design.imp_K, horizon)
        out[name] = dataclasses.asdict(demand)
        print(f"  {name}: " + demand.describe().replace("\n", f"\n  {' ' * len(name)}  "), file=sys.stderr)
        for line in demand.find_exceeded(limits):
            print(f"  warning: {name} exceeds {line}", file=sys.stderr)
    if limits.any:
        least = compute_least_time(start, state_positions(design.x_e, n), weights, limits)
        out["least_time"] = least
        duration = scenario.run.duration if scenario is not None else math.inf
        note = "" if least <= duration else f" — longer than run.duration {duration:g} s: the goal cannot be reached"
        print(f"  under these limits the goal needs at least {least:.3g} s{note}", file=sys.stderr)
    return out


def _describe_stop(name: str, result) -> str:
    return f"{name} stopped on {result.stop_reason} after {result.iterations} iterations (|grad| {result.grad_norm:.3e})"


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    command = ["coopsim", "design", *(sys.argv[1:] if argv is None else argv)]
    try:
        scenario, config, preset_name = _read_config(args)
        if args.out is not None:
            out = args.out
        elif scenario is not None:
            out = find_cached_design_dir(config)
        else:
            out = Path("results") / "design" / preset_name
        check_output_dir(out, "--out" if args.out is not None else "the output directory")
    except ConfigError as exc:
        print(f"coopsim design: {exc}", file=sys.stderr)
        return 2
    limit_blas_threads(1)  # small matrices: one BLAS thread is several times faster (experiments/threads.py)
    every = args.every

    def progress(rec) -> None:
        if rec.iteration % every == 0:
            print(f"iter {rec.iteration:4d}  J {rec.cost:.8g}  |grad| {rec.grad_norm:.3e}  step {rec.step:.2e}  "
                  f"t {rec.time:.2f}s", file=sys.stderr, flush=True)

    print(f"coopsim design: {'scenario ' + scenario.name + ', ' if scenario else ''}preset {preset_name} "
          f"({config.name}), N = {config.n_robots}, T = {config.T} s, σ = {config.margin} 1/s", file=sys.stderr)
    print(f"coopsim design: memory need "
          f"{estimate_gain_design_memory(config.build_cost_problem(), config.bfgs_settings()).describe()}",
          file=sys.stderr)
    try:
        team = run_design(config, progress=progress)
    except DesignError as exc:
        print(f"coopsim design: design failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        print(f"\ncoopsim design: {describe_interrupt(exc)}; nothing written", file=sys.stderr)
        return interrupt_exit_status(exc)
    r = team.result
    print(f"iter {r.iterations:4d}  J {r.cost:.8g}  |grad| {r.grad_norm:.3e}  stop: {r.stop_reason}"
          f"{'' if r.converged else ' (NOT CONVERGED)'}  (baseline J {team.baseline_cost:.6g}, "
          f"{team.wall_time:.2f} s)", file=sys.stderr)
    if team.structured is not None:
        sd = team.structured
        print(f"decentralised ({sd.structure}, {int(sd.mask.sum())} free entries, start: {sd.start.method}): "
              f"J {sd.result.cost:.8g} after {sd.result.iterations} iterations, stop: {sd.result.stop_reason}"
              f"{'' if sd.result.converged else ' (NOT CONVERGED)'}, slowest eigenvalue "
              f"{sd.result.spectral_abscissa:.4g} 1/s", file=sys.stderr)
    if not team.converged:
        stops = [_describe_stop("the relaxed design", r)] if not r.converged else []
        if team.structured is not None and not team.structured.result.converged:
            stops.append(_describe_stop("the decentralised design", team.structured.result))
        verdict = "written anyway (--accept-unconverged)" if args.accept_unconverged else \
            "nothing written; raise max_iterations / max_time (--config), or pass --accept-unconverged to write it"
        print(f"coopsim design: not converged: {' and '.join(stops)}; {verdict}", file=sys.stderr)
        if not args.accept_unconverged:
            return 1
    from coopsim.scenario import locate_scenario_file

    demand = _report_demand(team, scenario)

    provenance = build_provenance(scenario=scenario.name if scenario else None,
                                  scenario_file=locate_scenario_file(args.scenario) if scenario else None,
                                  argv=command)
    extra = {"preset": preset_name, "scenario": scenario.name if scenario else None,
             "config_file": str(args.config) if args.config is not None else None, "demand": demand}
    try:
        meta = write_design_files(out, team, extra, provenance)
    except OSError as exc:
        print(f"coopsim design: cannot write the design into {out}: {describe_os_error(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt as exc:
        print(f"\ncoopsim design: {describe_interrupt(exc)} while writing {out}; it holds the earlier design or none",
              file=sys.stderr)
        return interrupt_exit_status(exc)
    _store_in_cache(config, out, meta, log=lambda msg: print(msg, file=sys.stderr))
    print(f"wrote {out / 'design.npz'} and {out / 'design.json'}{'' if team.converged else ' (NOT CONVERGED)'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
