"""Placing a designed problem in a scene: the rigid map from the design's coordinates to the scene's world frame.

A design (``design.npz``) is stated in the paper's coordinates (its x0 puts the team at (1.769, 2.08, 1) m, ...); a scene
has its own home pose. The map is the yaw rotation R and translation t with ξ_sim = R ξ_design + t that carries the
design's first initial formation onto the scene's home grip points (it must be congruent to within ``tol``). Under it
the feedback u = −K (x − x_e) becomes u_sim = −K_sim (x_sim − x_e,sim), K_sim = R_u K R_xᵀ, since velocities and
forces rotate with R and positions also shift by t.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coopsim.errors import ConfigError, ShapeError

STATE, INPUT = 9, 6  # per robot: [ξ_d, ξ, ξ̇], [ξ̇_d, f_d]


@dataclass(frozen=True)
class FrameMap:
    """ξ_sim = R ξ_design + t; ``R`` (3, 3) a rotation about z, ``t`` (3,) [m]."""

    R: np.ndarray
    t: np.ndarray

    def state_to_sim(self, x: np.ndarray) -> np.ndarray:
        """A design state (..., 9N) in scene coordinates."""
        x = np.asarray(x, float)
        blocks = x.reshape(*x.shape[:-1], -1, 3, 3) @ self.R.T
        blocks[..., 0:2, :] += self.t
        return blocks.reshape(x.shape)

    def gain_to_sim(self, K: np.ndarray) -> np.ndarray:
        """K_sim = R_u K R_xᵀ for a gain K (6N × 9N)."""
        n = K.shape[1] // STATE
        r_x = np.kron(np.eye(3 * n), self.R)
        r_u = np.kron(np.eye(2 * n), self.R)
        return r_u @ K @ r_x.T

    def gains_to_sim(self, gains) -> dict[str, np.ndarray]:
        """Each named gain of ``gains`` (name → K) in scene coordinates (:meth:`gain_to_sim`)."""
        return {name: self.gain_to_sim(np.asarray(K, float)) for name, K in gains.items()}


def positions(x: np.ndarray) -> np.ndarray:
    """ξ_i (N, 3) of a state (9N,)."""
    return np.asarray(x, float).reshape(-1, 3, 3)[:, 1, :]


def fit_frame_map(x0: np.ndarray, xi_home: np.ndarray, tol: float = 1e-3) -> FrameMap:
    """The yaw + translation carrying the formation ξ of ``x0`` (9N,) onto ``xi_home`` (N, 3) [m].

    Raises :class:`ConfigError` if the two formations are not congruent under such a map within ``tol`` [m].
    """
    p = positions(x0)
    if p.shape != xi_home.shape:
        raise ShapeError(f"the design's x0 holds {p.shape[0]} robots; the scene has {xi_home.shape[0]} grip points")
    pc, hc = p - p.mean(axis=0), xi_home - xi_home.mean(axis=0)
    # yaw by Procrustes in the horizontal plane
    h = pc[:, :2].T @ hc[:, :2]
    yaw = np.arctan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    t = xi_home.mean(axis=0) - R @ p.mean(axis=0)
    residual = float(np.abs(p @ R.T + t - xi_home).max())
    if residual > tol:
        raise ConfigError(
            f"the design's initial formation {p.round(3).tolist()} does not fit the scene's home grip points "
            f"{xi_home.round(3).tolist()} by a yaw and a translation (residual {residual:.4f} m > {tol} m)"
        )
    return FrameMap(R=R, t=t)
