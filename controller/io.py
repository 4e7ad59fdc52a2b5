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

from controller.atomic import atomic_path
from controller.errors import ConfigError, ShapeError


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
        T = float(np.asarray(self.T))
        if not np.isfinite(T) or T <= 0:
            raise ConfigError(f"design: T must be > 0 [s]; received {self.T!r}")
        object.__setattr__(self, "T", T)
        nx, nu = 9 * N, 6 * N
        x0 = np.asarray(self.x0)
        edges = np.asarray(self.edges)
        expected = {
            "K": (nu, nx),
            "K_lqr": (nu, nx),
            "A": (nx, nx),
            "B": (nx, nu),
            "x_e": (nx,),
            "x0": (x0.shape[0] if x0.ndim == 2 else -1, nx),
            "edges": (edges.shape[0] if edges.ndim == 2 else -1, 2),
            "cost_history": (np.size(self.cost_history),),
            "imp_M": (3, 3),
            "imp_D": (3, 3),
            "imp_K": (3, 3),
        }
        for key, shape in expected.items():
            value = np.asarray(getattr(self, key))
            if value.shape != shape or (key in ("x0", "edges") and value.shape[0] < 1):
                dims = [str(v) for v in shape]
                if key in ("x0", "edges"):
                    dims[0] = "S" if key == "x0" else "E"
                shown = "(" + ", ".join(dims) + ("," if len(dims) == 1 else "") + ")"
                raise ShapeError(f"design: {key} expected shape {shown} (N = {N}) but received {value.shape}")
            if key == "edges":
                if not np.issubdtype(value.dtype, np.integer) or value.min() < 0 or value.max() >= N:
                    raise ConfigError(
                        f"design: edges must be integer robot indices in 0..{N - 1}; received "
                        f"{value.tolist()}"
                    )
                value = value.astype(np.int64)
            else:
                value = value.astype(float)
                if not np.all(np.isfinite(value)):
                    raise ConfigError(f"design: {key} has non-finite entries")
            value.setflags(write=False)
            object.__setattr__(self, key, value)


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
