"""What only the simulator can check about a design: that it fits the scene and has the initial condition asked for.

A design's own keys, shapes, finiteness and edges are validated once, by ``controller.io.Design`` (built in memory or
read by ``controller.io.load_design``). Other objects with the same fields (the tests' small designs) are checked
where the simulator uses them: the impedance layer checks the shapes of K, x_e and the impedance and the edges (with
``controller.rigidity.validate_edges``, the design's own checker), :func:`sim.frame_map.fit_frame_map` the formation
of x0.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from coopsim.errors import ConfigError


def check_design(design: Any, n_robots: int, ic: int) -> None:
    """Raise :class:`ConfigError` unless ``design`` is for the scene's ``n_robots`` arms and has initial condition ``ic``."""
    if int(design.n_robots) != n_robots:
        raise ConfigError(f"the design is for {int(design.n_robots)} robots; the scene has {n_robots} arms "
                          f"(expected a design with n_robots = {n_robots})")
    n_ic = int(np.shape(design.x0)[0]) if np.ndim(design.x0) == 2 else 0
    if not 0 <= ic < n_ic:
        raise ConfigError(f"initial condition {ic} out of range; the design has {n_ic} (0..{n_ic - 1})")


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
