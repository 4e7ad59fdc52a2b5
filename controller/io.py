"""``design.npz``: the interface between the design and everything downstream (the simulator, the experiments).

Keys (N robots, S initial conditions, E edges; all float64 unless stated):

    K (6N × 9N)        the relaxed gain, u = −K (x − x_e)
    K_lqr (6N × 9N)    the baseline LQR gain (Q = I, R = 1000 I by default)
    A (9N × 9N), B (9N × 6N)   the team model of :mod:`controller.model`
    x_e (9N,)          the goal;  x0 (S × 9N) the initial conditions
    edges (E × 2, int64)       rigid edges, 0-based robots
    cost_history (n,)  J after each BFGS iteration (entry 0: the start)
    imp_M, imp_D, imp_K (3 × 3)  impedance inertia [kg], damping [N·s/m], stiffness [N/m]
    T ()               design horizon [s];  n_robots () int64

:class:`Design` validates keys and shapes whether it is built in memory or read by :func:`load_design`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from controller.rigidity import validate_edges
from coopsim.atomic import atomic_path
from coopsim.checks import check_positive, check_shape
from coopsim.errors import ConfigError, ShapeError


@dataclass(frozen=True, eq=False)
class Design:
    """The content of ``design.npz`` (see the module docstring for units and shapes)."""

    K: np.ndarray
    K_lqr: np.ndarray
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

    def __post_init__(self) -> None:
        n = np.asarray(self.n_robots)
        if n.shape != () or not np.issubdtype(n.dtype, np.integer) or int(n) < 2:
            raise ConfigError(f"design: n_robots must be an integer >= 2; received {self.n_robots!r}")
        N = int(n)
        object.__setattr__(self, "n_robots", N)
        object.__setattr__(self, "T", check_positive(self.T, "design: T [s]"))
        nx, nu = 9 * N, 6 * N
        shapes = {
            "K": (nu, nx),
            "K_lqr": (nu, nx),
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


DESIGN_KEYS = tuple(f.name for f in fields(Design))


def save_design(path: str | os.PathLike[str], design: Design) -> Path:
    """Write ``design`` to ``path`` (a ``.npz``) atomically; return the path."""
    path = Path(path)
    arrays = {k: np.asarray(getattr(design, k)) for k in DESIGN_KEYS}
    arrays["n_robots"] = np.asarray(design.n_robots, dtype=np.int64)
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
    with np.load(path, allow_pickle=False) as data:
        missing = [k for k in DESIGN_KEYS if k not in data.files]
        if missing:
            raise ConfigError(
                f"design file {str(path)!r} lacks key(s) {', '.join(missing)}; "
                f"expected keys: {', '.join(DESIGN_KEYS)}"
            )
        values = {k: data[k] for k in DESIGN_KEYS}
    values["T"] = float(values["T"])
    return Design(**values)
