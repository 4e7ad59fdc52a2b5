"""Checks that a design fits a scene and an initial condition, with messages that name what was expected."""

from __future__ import annotations

from typing import Any

import numpy as np

from controller.errors import ConfigError, ShapeError

#: design field -> shape in terms of N robots, E edges, S initial conditions
DESIGN_FIELDS: dict[str, tuple[str, ...]] = {
    "K": ("6N", "9N"),
    "K_lqr": ("6N", "9N"),
    "x_e": ("9N",),
    "x0": ("S", "9N"),
    "edges": ("E", "2"),
    "imp_M": ("3", "3"),
    "imp_D": ("3", "3"),
    "imp_K": ("3", "3"),
}


def check_design(design: Any, n_robots: int, ic: int) -> None:
    """Raise :class:`ConfigError`/:class:`ShapeError` unless ``design`` is for ``n_robots`` and has row ``ic``."""
    missing = [name for name in (*DESIGN_FIELDS, "n_robots") if not hasattr(design, name)]
    if missing:
        raise ConfigError(f"the design lacks {missing}; a design has {sorted((*DESIGN_FIELDS, 'n_robots'))}")
    if int(design.n_robots) != n_robots:
        raise ConfigError(f"the design is for {int(design.n_robots)} robots; the scene has {n_robots} arms")
    x0 = np.asarray(design.x0)
    sizes = {"6N": 6 * n_robots, "9N": 9 * n_robots, "S": x0.shape[0] if x0.ndim else -1,
             "E": np.shape(design.edges)[0] if np.ndim(design.edges) else -1, "2": 2, "3": 3}
    for name, dims in DESIGN_FIELDS.items():
        value = np.asarray(getattr(design, name))
        expected = tuple(sizes[d] for d in dims)
        if value.shape != expected:
            raise ShapeError(f"design.{name} must have shape {expected} {dims} for N={n_robots}; "
                             f"received {value.shape}")
        if not np.all(np.isfinite(value)):
            raise ConfigError(f"design.{name} holds NaN or Inf")
    edges = np.asarray(design.edges)
    if sizes["E"] < 1 or np.any(edges < 0) or np.any(edges >= n_robots) or np.any(edges[:, 0] == edges[:, 1]):
        raise ConfigError(f"design.edges must be pairs of distinct robots among 0..{n_robots - 1}; "
                          f"received {edges.tolist()}")
    if not 0 <= ic < sizes["S"]:
        raise ConfigError(f"initial condition {ic} out of range; the design has {sizes['S']} (0..{sizes['S'] - 1})")


def initial_offset(design: Any, ic: int, tol: float = 1e-6) -> np.ndarray:
    """The rigid translation δ (3,) [m] from ``x0[0]`` to ``x0[ic]`` (design coordinates).

    The loop starts every run at rest with ξ_d = ξ (Assumption 2) from the scene's home pose moved by δ, so each row of
    x0 must be at rest, satisfy ξ_d = ξ, and be a translation of row 0; otherwise :class:`ConfigError`.
    """
    x0 = np.asarray(design.x0, float)
    rows = x0.reshape(x0.shape[0], -1, 3, 3)
    r = rows[ic]
    if np.abs(r[:, 0] - r[:, 1]).max() > tol or np.abs(r[:, 2]).max() > tol:
        raise ConfigError(f"x0[{ic}] must start at rest with ξ_d = ξ (Assumption 2); received {x0[ic].tolist()}")
    delta = r[:, 1] - rows[0][:, 1]
    if np.abs(delta - delta[0]).max() > tol:
        raise ConfigError(f"x0[{ic}] is not a rigid translation of x0[0]: robot offsets {delta.tolist()}")
    return delta[0].copy()
