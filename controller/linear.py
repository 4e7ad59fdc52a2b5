"""The linear-model prediction: the closed loop ẋ = (A − BK)(x − x_e) on a time grid, and formation read-outs.

:func:`simulate_linear` propagates exactly (matrix exponential on a uniform grid, no integration error beyond round-off)
and returns absolute states. :func:`formation_error` is the figure the tests and experiments quote: the largest
deviation of the edge lengths ‖ξ_i − ξ_j‖ from their goal values over the grid and over the initial conditions [m].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from controller.model import DIM, STATE_PER_ROBOT
from controller.rigidity import validate_edges
from coopsim.checks import check_positive, check_shape

#: steps propagated per matmul by :func:`propagate` (the powers Φ¹…Φ^m are formed once per call)
PROPAGATION_BLOCK = 16


def propagate(Phi: np.ndarray, X0: np.ndarray, n: int) -> np.ndarray:
    """x_k = Φ^k x_0, k = 0…n, for every row of X0 (S × n_x), as an (n+1, S, n_x) array.

    x_{a+j} = Φ^j x_a for j = 1…m in one matmul with [Φᵀ, (Φ²)ᵀ, …, (Φ^m)ᵀ], m = :data:`PROPAGATION_BLOCK`: one
    Python step per m grid steps (the cost's forward pass and :func:`simulate_linear`).
    """
    S, nx = X0.shape
    m = PROPAGATION_BLOCK
    powers = np.empty((m, nx, nx))
    powers[0] = Phi.T
    for i in range(1, m):
        powers[i] = powers[i - 1] @ Phi.T
    P = powers.transpose(1, 0, 2).reshape(nx, m * nx)  # [Φᵀ, (Φ²)ᵀ, …]
    X = np.empty((n + 1 + m, S, nx))
    X[0] = X0
    for a in range(0, n, m):
        X[a + 1 : a + 1 + m] = (X[a] @ P).reshape(S, m, nx).transpose(1, 0, 2)
    return X[: n + 1]


@dataclass(frozen=True, eq=False)
class LinearTrajectory:
    """Absolute states ``x`` (S × n_t × 9N) at ``times`` (n_t,) [s] of the closed loop from each initial condition."""

    times: np.ndarray
    x: np.ndarray

    def positions(self) -> np.ndarray:
        """ξ (S × n_t × N × 3) [m]."""
        S, nt, nx = self.x.shape
        return self.x.reshape(S, nt, nx // STATE_PER_ROBOT, STATE_PER_ROBOT)[..., DIM : 2 * DIM]

    def desired_positions(self) -> np.ndarray:
        """ξ_d (S × n_t × N × 3) [m]."""
        S, nt, nx = self.x.shape
        return self.x.reshape(S, nt, nx // STATE_PER_ROBOT, STATE_PER_ROBOT)[..., :DIM]


def simulate_linear(A, B, K, x_e, x0, duration: float, dt: float = 0.01) -> LinearTrajectory:
    """Closed loop ẋ = A x + B u, u = −K (x − x_e), from each row of x0 (S × 9N) over [0, duration] every dt [s]."""
    nx = check_shape(A, ("n", "n"), "A").shape[0]
    A = check_shape(A, (nx, nx), "A")
    B = check_shape(B, (nx, "m"), "B")
    K = check_shape(K, (B.shape[1], nx), "gain K")
    x_e = check_shape(x_e, (nx,), "goal x_e")
    x0 = check_shape(np.atleast_2d(x0), ("S", nx), "initial conditions x0")
    duration, dt = check_positive(duration, "duration [s]"), check_positive(dt, "dt [s]")
    n = int(np.ceil(duration / dt - 1e-9))
    times = dt * np.arange(n + 1)
    xt = propagate(scipy.linalg.expm((A - B @ K) * dt), x0 - x_e, n)
    return LinearTrajectory(times, xt.transpose(1, 0, 2) + x_e)


def compute_edge_lengths(positions: np.ndarray, edges) -> np.ndarray:
    """‖ξ_i − ξ_j‖ for each edge: positions (… × N × 3) -> (… × E) [m]."""
    edges = validate_edges(edges, positions.shape[-2])
    i = np.array([e[0] for e in edges])
    j = np.array([e[1] for e in edges])
    return np.linalg.norm(positions[..., i, :] - positions[..., j, :], axis=-1)


def formation_error(traj: LinearTrajectory, edges, x_e, desired: bool = False) -> float:
    """max over time, initial conditions and edges of |‖ξ_i − ξ_j‖ − p_ij| [m], p_ij the goal's edge lengths.

    ``desired=True`` measures the desired positions ξ_d instead (what drives the internal force:
    about (K/N) × the error of the desired formation, docs/presets.md).
    """
    pos = traj.desired_positions() if desired else traj.positions()
    n_robots = pos.shape[-2]
    goal = np.asarray(x_e, dtype=float).reshape(n_robots, STATE_PER_ROBOT)[:, DIM : 2 * DIM]
    return float(np.max(np.abs(compute_edge_lengths(pos, edges) - compute_edge_lengths(goal, edges))))


def time_to_goal(traj: LinearTrajectory, x_e, tol: float = 0.01) -> float:
    """First time [s] after which every robot of every initial condition stays within ``tol`` [m] of its goal ξ;
    ``inf`` if that does not happen on the grid."""
    pos = traj.positions()
    n_robots = pos.shape[-2]
    goal = np.asarray(x_e, dtype=float).reshape(n_robots, STATE_PER_ROBOT)[:, DIM : 2 * DIM]
    dist = np.max(np.linalg.norm(pos - goal, axis=-1), axis=(0, 2))  # worst robot, worst IC, per time
    outside = np.nonzero(dist > tol)[0]
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    return float(traj.times[last + 1]) if last + 1 < traj.times.size else float("inf")
