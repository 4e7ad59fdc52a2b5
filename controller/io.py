"""``design.npz``: the interface between the design and everything downstream (the simulator, the experiments).

Keys (N robots, S initial conditions, E edges; all float64 unless stated):

    K_<name> (6N × 9N) one entry per named gain, u = −K (x − x_e): ``K_relaxed`` (the rigidity-relaxed design),
                       ``K_lqr`` (the standard LQR baseline, Q = I, R = 1000 I by default), and any other
                       (``K_decentralised``, ...). Files written before gains had names hold ``K`` (read as
                       ``relaxed``) and ``K_lqr``; both still load.
    A (9N × 9N), B (9N × 6N)   the team model of :mod:`controller.model`
    x_e (9N,)          the goal;  x0 (S × 9N) the initial conditions
    edges (E × 2, int64)       rigid edges, 0-based robots
    cost_history (n,)  J after each BFGS iteration (entry 0: the start)
    imp_M, imp_D, imp_K (3 × 3)  impedance inertia [kg], damping [N·s/m], stiffness [N/m]
    T ()               design horizon [s];  n_robots () int64
    config_hash ()     str: the SHA-256 of the design configuration (empty if unknown); reuse checks it

:class:`Design` validates keys and shapes whether it is built in memory or read by :func:`load_design`;
:func:`select_gain` picks a gain by name for the simulator and the experiments.
"""

from __future__ import annotations

import os
import re
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from types import MappingProxyType

import numpy as np

from controller.rigidity import validate_edges
from coopsim.atomic import atomic_path
from coopsim.checks import check_positive, check_shape
from coopsim.errors import ConfigError, ShapeError


@dataclass(frozen=True, eq=False)
class Design:
    """The content of ``design.npz`` (see the module docstring for units and shapes)."""

    gains: Mapping[str, np.ndarray]
    """name → gain (6N × 9N), in insertion order (``relaxed``, ``lqr``, then others)."""
    A: np.ndarray
    B: np.ndarray
    x_e: np.ndarray
    x0: np.ndarray
    edges: np.ndarray
    cost_history: np.ndarray
    imp_M: np.ndarray
    imp_D: np.ndarray
    imp_K: np.ndarray
    T: float
    n_robots: int
    config_hash: str = ""

    def __post_init__(self) -> None:
        n = np.asarray(self.n_robots)
        if n.shape != () or not np.issubdtype(n.dtype, np.integer) or int(n) < 2:
            raise ConfigError(f"design: n_robots must be an integer >= 2; received {self.n_robots!r}")
        N = int(n)
        object.__setattr__(self, "n_robots", N)
        object.__setattr__(self, "T", check_positive(self.T, "design: T [s]"))
        nx, nu = 9 * N, 6 * N
        if not isinstance(self.gains, Mapping) or not self.gains:
            raise ConfigError(f"design: gains must be a non-empty mapping name -> K; received {self.gains!r}")
        gains = {}
        for name, K in self.gains.items():
            if not isinstance(name, str) or not GAIN_NAME.fullmatch(name):
                raise ConfigError(f"design: gain name {name!r} must match {GAIN_NAME.pattern} (lower-case, digits, _)")
            value = check_shape(K, (nu, nx), f"design (N = {N}): gain {name!r} (K_{name})")
            value.setflags(write=False)
            gains[name] = value
        object.__setattr__(self, "gains", MappingProxyType(gains))
        object.__setattr__(self, "config_hash", str(self.config_hash))
        shapes = {
            "A": (nx, nx),
            "B": (nx, nu),
            "x_e": (nx,),
            "x0": ("S", nx),
            "cost_history": ("n",),
            "imp_M": (3, 3),
            "imp_D": (3, 3),
            "imp_K": (3, 3),
        }
        for key, shape in shapes.items():
            value = check_shape(getattr(self, key), shape, f"design (N = {N}): {key}")
            value.setflags(write=False)
            object.__setattr__(self, key, value)
        if self.x0.shape[0] < 1:
            raise ShapeError("design: x0 expected at least one initial condition (S >= 1) but received none")
        edges = np.asarray(self.edges)
        if edges.ndim != 2 or edges.shape[1] != 2:
            raise ShapeError(f"design (N = {N}): edges: expected shape (E, 2) but received {edges.shape}")
        edges = np.array(validate_edges(edges.tolist(), N), dtype=np.int64)
        edges.setflags(write=False)
        object.__setattr__(self, "edges", edges)


GAIN_NAME = re.compile(r"[a-z][a-z0-9_]*")
DESIGN_KEYS = tuple(f.name for f in fields(Design) if f.name not in ("gains", "config_hash"))
"""The keys every design file holds besides its gains ``K_<name>`` (and the optional ``config_hash``)."""


def select_gain(design, name: str) -> np.ndarray:
    """The gain named ``name`` of ``design`` (a :class:`Design`, or any object with a ``gains`` mapping);
    ConfigError listing the design's gains if it has none of that name."""
    gains = design.gains
    if name not in gains:
        raise ConfigError(f"unknown gain {name!r}: this design holds {', '.join(gains)} "
                          f"(design.npz keys {', '.join('K_' + g for g in gains)})")
    return np.asarray(gains[name])


def save_design(path: str | os.PathLike[str], design: Design) -> Path:
    """Write ``design`` to ``path`` (a ``.npz``) atomically; return the path."""
    path = Path(path)
    arrays = {k: np.asarray(getattr(design, k)) for k in DESIGN_KEYS}
    arrays["n_robots"] = np.asarray(design.n_robots, dtype=np.int64)
    arrays.update({f"K_{name}": np.asarray(K) for name, K in design.gains.items()})
    arrays["config_hash"] = np.asarray(design.config_hash)
    with atomic_path(path) as tmp:
        np.savez(tmp, **arrays)
    return path


def load_design(path: str | os.PathLike[str]) -> Design:
    """Read and validate a ``design.npz`` (or the directory holding one).

    Raises ConfigError if the file is missing or lacks keys (all missing names listed), ShapeError on a wrong shape.
    """
    path = Path(path)
    if path.is_dir():
        path = path / "design.npz"
    if not path.is_file():
        raise ConfigError(f"design file {str(path)!r} does not exist; `coopsim design` writes one")
    if not zipfile.is_zipfile(path):  # np.load would try it as a pickle and say so: misleading for a text file
        with path.open("rb") as fh:
            head = fh.read(8)
        kind = "is truncated or damaged" if head.startswith(b"PK") else f"starts with {head!r}, not a zip header"
        raise ConfigError(f"design file {str(path)!r} is not a readable design.npz (a NumPy .npz archive, a zip "
                          f"file): it {kind}; `coopsim design` writes one")
    try:
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in DESIGN_KEYS if k not in data.files]
            gain_keys = [k for k in data.files if k.startswith("K_")]
            if "K" in data.files:  # a file written before gains had names: K is the relaxed design
                gain_keys = ["K", *gain_keys]
            if missing or not gain_keys:
                raise ConfigError(
                    f"design file {str(path)!r} lacks key(s) {', '.join(missing or ['K_<name>'])}; "
                    f"expected keys: {', '.join(DESIGN_KEYS)} and at least one gain K_<name>"
                )
            values = {k: data[k] for k in DESIGN_KEYS}
            gains = {("relaxed" if k == "K" else k[2:]): data[k] for k in gain_keys}
            config_hash = str(data["config_hash"]) if "config_hash" in data.files else ""
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"design file {str(path)!r} is not a readable design.npz (a NumPy .npz archive): "
                          f"{type(exc).__name__}: {exc}") from exc
    values["T"] = float(values["T"])
    return Design(gains=gains, config_hash=config_hash, **values)
