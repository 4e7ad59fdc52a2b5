"""Provenance: what made a result, written into every ``design.json``, ``summary.json`` and run folder.

:func:`build_provenance` gives one JSON-ready mapping::

    design      {"path", "config_hash", "sha256"}   the design file (``config_hash``: the configuration's SHA-256
                                                    the file carries, "" if it has none; ``sha256``: of the file)
    scenario    {"name", "file"}                    the scenario, and its TOML file when it came from one (else null)
    seed        the run's random generator's seed
    command     the command line (``sys.argv``) that made the result
    versions    python and the packages the results depend on ("not installed" when absent)
    git         {"commit", "dirty"} of the checkout coopsim runs from; null outside a git checkout

Keys whose value is not known to the caller (a design has no seed) are left out. Nothing here is random or timed, so
two identical runs carry identical provenance.
"""

from __future__ import annotations

import functools
import hashlib
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

#: the distributions whose versions are recorded (their import names differ: ``pin`` is ``pinocchio``)
PACKAGES = ("coopsim", "numpy", "scipy", "mujoco", "pin", "numba", "rerun-sdk")
_SOURCE_DIR = Path(__file__).resolve().parent.parent


@functools.cache
def list_versions() -> dict[str, str]:
    """``python`` and each of :data:`PACKAGES` → its installed version."""
    out = {"python": platform.python_version()}
    for pkg in PACKAGES:
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


@functools.cache
def read_git_state(directory: Path = _SOURCE_DIR) -> dict[str, Any] | None:
    """``{"commit": <sha>, "dirty": <uncommitted changes to tracked files>}`` of the git checkout holding
    ``directory`` (coopsim's own sources by default); None when it is not one or git is not installed."""
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(directory), *args], capture_output=True, text=True, check=True,
                              timeout=10).stdout.strip()

    try:
        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "dirty": dirty}


def hash_file(path: str | Path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def build_provenance(*, design_path: str | Path | None = None, design_hash: str | None = None,
                     scenario: str | None = None, scenario_file: str | Path | None = None,
                     seed: int | None = None, argv: list[str] | None = None) -> dict[str, Any]:
    """The provenance mapping of the module docstring for what the caller knows (``design_hash``: the
    configuration hash the design carries; ``argv`` defaults to ``sys.argv``)."""
    out: dict[str, Any] = {}
    if design_path is not None or design_hash is not None:
        path = None if design_path is None else Path(design_path)
        out["design"] = {
            "path": None if path is None else str(path.resolve()),
            "config_hash": design_hash or "",
            "sha256": hash_file(path) if path is not None and path.is_file() else None,
        }
    if scenario is not None or scenario_file is not None:
        out["scenario"] = {"name": scenario,
                           "file": None if scenario_file is None else str(Path(scenario_file).resolve())}
    if seed is not None:
        out["seed"] = int(seed)
    out["command"] = list(sys.argv if argv is None else argv)
    out["versions"] = list_versions()
    out["git"] = read_git_state()
    return out
