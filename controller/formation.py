"""Planar geometry of a formation of grip points: its pose (centroid and heading) and rigid motions of its shape.

A formation's pose relative to a reference shape s (N, 3) [m] is the yaw ψ [rad] about the vertical and the centroid
c (3,) [m] with points ≈ c + R_z(ψ) (s − s̄) (s̄ the shape's centroid): ψ by Procrustes in the horizontal plane,
c the points' centroid. The baselines and the example controller drive formations with it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from coopsim.errors import ConfigError


def rotation_z(yaw: float) -> np.ndarray:
    """R_z(ψ) (3, 3), a rotation by ``yaw`` [rad] about the vertical."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def wrap_angle(angle: float) -> float:
    """``angle`` [rad] wrapped into [−π, π)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def compute_heading_weights(xi_home: np.ndarray, edge: tuple[int, int] = (0, 1)) -> np.ndarray:
    """(N, 2) complex weights w_i = (Re, Im) of the formation's heading h = Σ w_i ξ_i (module docstring), from the
    home grip points ``xi_home`` (N, 3) [m]. For N = 2: −1 on ``edge``'s first robot, +1 on its second (h = ξ_j − ξ_i).
    """
    xi = np.asarray(xi_home, float)
    n = len(xi)
    if n == 2:
        return compute_edge_heading_weights(n, edge)
    w = np.zeros((n, 2))
    r = xi[:, :2] - xi[:, :2].mean(axis=0)
    norm = float(np.sum(r * r))
    if norm <= 0:
        raise ConfigError("the home grip points coincide in the horizontal plane: the formation has no heading")
    w[:, 0], w[:, 1] = r[:, 0] / norm, -r[:, 1] / norm  # conj(r_i) / Σ |r_j|²
    return w


@dataclass(frozen=True, eq=False)
class BaseOffsets:
    """Where each base sits under the desired formation, as the platform law (:mod:`sim.platform`) places it:
    ``arm_base`` (N,) int the base (0..B−1) of each robot's arm, ``offsets`` (B, 2) [m] k_b = e^{−iψ_0,b} r_c,b
    (Re, Im; r_c,b the base's home centroid offset in its frame, ψ_0,b its heading offset), so that base b's desired
    centroid lies at o_b = (h / |h|) k_b from the base (h the formation's heading vector, complex) and the law's
    feed-forward velocity is b_b = ċ_b − ψ̇ e_z × o_b (ċ_b the centroid velocity of its arms' ξ̇_d, ψ̇ the heading
    rate). :meth:`at_centroid`: one base under the centroid (o = 0, b = ċ)."""

    arm_base: np.ndarray
    offsets: np.ndarray

    def __post_init__(self) -> None:
        bases = np.asarray(self.arm_base)
        if bases.ndim != 1 or not np.issubdtype(bases.dtype, np.integer) or len(bases) < 1 or bases.min() < 0 or \
                set(bases.tolist()) != set(range(int(bases.max()) + 1)):
            raise ConfigError(f"BaseOffsets.arm_base: expected one base index 0..B−1 per robot, every base "
                              f"carrying an arm; received {bases.tolist()}")
        offsets = np.asarray(self.offsets, float)
        if offsets.shape != (int(bases.max()) + 1, 2) or not np.all(np.isfinite(offsets)):
            raise ConfigError(f"BaseOffsets.offsets: expected ({int(bases.max()) + 1}, 2) finite values [m] (one per "
                              f"base); received shape {offsets.shape}")
        for name, value in (("arm_base", bases.astype(np.int64)), ("offsets", offsets)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    @classmethod
    def at_centroid(cls, n: int) -> BaseOffsets:
        """One base under the centroid of all ``n`` arms."""
        return cls(arm_base=np.zeros(n, np.int64), offsets=np.zeros((1, 2)))

    @property
    def n_bases(self) -> int:
        """B."""
        return len(self.offsets)


def compute_base_feed_forward(xi_d: np.ndarray, xi_d_rate: np.ndarray, base_xy: np.ndarray,
                              heading_weights: np.ndarray) -> np.ndarray:
    """(T, 2) [m/s] the platform law's feed-forward velocity ṗ* = ċ_d − ψ̇_d e_z × o (:mod:`sim.platform`) of one base
    carrying every arm, from the desired points ``xi_d`` (T, N, 3) [m], their rates ``xi_d_rate`` (T, N, 3) [m/s]
    (u's ξ̇_d), the base's position ``base_xy`` (T, 2) [m] (o = c_d − p, the desired centroid's offset from the base
    as it is) and the ``heading_weights`` (N, 2) of h = Σ w_i ξ_d,i (ψ̇_d = (h × ḣ)_z / |h|²)."""
    w = np.asarray(heading_weights, float)
    z, z_dot = xi_d[..., 0] + 1j * xi_d[..., 1], xi_d_rate[..., 0] + 1j * xi_d_rate[..., 1]
    weights = w[:, 0] + 1j * w[:, 1]
    h, h_dot = z @ weights, z_dot @ weights
    yaw_rate = (np.conj(h) * h_dot).imag / np.abs(h) ** 2
    c_rate = np.asarray(xi_d_rate, float)[..., :2].mean(axis=-2)
    o = np.asarray(xi_d, float)[..., :2].mean(axis=-2) - np.asarray(base_xy, float)
    return np.stack([c_rate[:, 0] + yaw_rate * o[:, 1], c_rate[:, 1] - yaw_rate * o[:, 0]], axis=1)


def compute_edge_heading_weights(n: int, edge: tuple[int, int]) -> np.ndarray:
    """(N, 2) weights whose heading is the direction of ``edge`` (i, j): −1 on i, +1 on j (h = ξ_j − ξ_i)."""
    w = np.zeros((n, 2))
    i, j = edge
    w[i, 0], w[j, 0] = -1.0, 1.0
    return w


@dataclass(frozen=True)
class PlanarPose:
    """A formation's ``centroid`` (3,) [m], ``yaw`` ψ [rad] relative to its reference shape, and the fit's largest
    ``residual`` [m] (0 for a rigid image of the shape)."""

    centroid: np.ndarray
    yaw: float
    residual: float


def fit_planar_pose(points: np.ndarray, shape: np.ndarray) -> PlanarPose:
    """The pose of ``points`` (N, 3) [m] relative to ``shape`` (N, 3) [m] (see the module docstring)."""
    p, s = np.asarray(points, float), np.asarray(shape, float)
    pc, sc = p - p.mean(axis=0), s - s.mean(axis=0)
    h = sc[:, :2].T @ pc[:, :2]
    yaw = math.atan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
    residual = float(np.abs(sc @ rotation_z(yaw).T - pc).max())
    return PlanarPose(centroid=p.mean(axis=0), yaw=yaw, residual=residual)


def compute_heading(points: np.ndarray, centred_shape: np.ndarray) -> float:
    """The yaw ψ [rad] of ``points`` (N, 3) relative to a shape already centred on its centroid (N, 3): the
    Procrustes angle of :func:`fit_planar_pose` without the fit's residual (for a controller's every update)."""
    h = centred_shape[:, :2].T @ points[:, :2]  # = sᵀ (p − p̄): the shape's rows sum to zero
    return math.atan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])


def fit_rigid_goal(home: np.ndarray, goal: np.ndarray, tol: float, who: str) -> PlanarPose:
    """The pose of ``goal`` relative to ``home`` (both (N, 3) [m]); ConfigError naming ``who`` if the goal is not a
    planar rigid motion of the home formation to within ``tol`` [m] (a rigid formation cannot reach it)."""
    pose = fit_planar_pose(goal, home)
    if pose.residual > tol:
        raise ConfigError(f"{who}: the goal {np.round(goal, 3).tolist()} is not a rigid motion (a yaw and a "
                          f"translation) of the home formation {np.round(home, 3).tolist()}: residual "
                          f"{pose.residual:.4f} m > {tol} m")
    return pose


def compute_edge_lengths(xi: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """‖ξ_j − ξ_i‖ [m] per edge for positions ``xi`` (..., N, 3) and ``edges`` (E, 2); shape (..., E)."""
    xi = np.asarray(xi, float)
    e = np.asarray(edges, int)
    return np.linalg.norm(xi[..., e[:, 1], :] - xi[..., e[:, 0], :], axis=-1)


def compute_formation_error(xi: np.ndarray, edges: np.ndarray, rest: np.ndarray | None = None) -> float:
    """max over time and edges of |‖ξ_i − ξ_j‖ − rest length| [m] for ``xi`` (T, N, 3); ``rest`` (E,) defaults to the
    lengths at the first sample."""
    lengths = compute_edge_lengths(xi, edges)
    rest = lengths[0] if rest is None else np.asarray(rest, float)
    return float(np.abs(lengths - rest).max())
