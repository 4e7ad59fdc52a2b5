"""The rigidity terms of the cost (paper eqs. 15–21).

A rigid edge (i, j) (0-based robots) keeps ‖ξ_i − ξ_j‖ constant, i.e.

    g_ij(x) = (ξ_i − ξ_j)ᵀ (ξ̇_i − ξ̇_j) = ½ d/dt ‖ξ_i − ξ_j‖² = xᵀ Q_k x = 0,

with Q_k symmetric and indefinite: ½ I between ξ_i and ξ̇_i and between ξ_j and ξ̇_j, −½ I between ξ_i and ξ̇_j and
between ξ_j and ξ̇_i. The cost regulates x̃ = x − x_e but g must see the absolute state; with x̄ = [x̃ ; 1],

    Q̄_k = [[Q_k, Q_k x_e], [x_eᵀ Q_k, x_eᵀ Q_k x_e]]   so that   x̄ᵀ Q̄_k x̄ = xᵀ Q_k x.

:func:`build_rigidity_matrix` and :func:`build_extended_rigidity_matrix` build these dense matrices (readable reference, tests);
:class:`EdgeOperator` holds the edge set and the difference operator with which the cost evaluates every edge on
many states at once without forming them.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np

from controller.model import DIM, STATE_PER_ROBOT, position_indices
from coopsim.errors import ConfigError

Edges = tuple[tuple[int, int], ...]


def list_all_pairs(n_robots: int) -> Edges:
    """Every pair (i, j), i < j: the complete graph, rigid for any N ≥ 2."""
    return tuple(combinations(range(n_robots), 2))


def validate_edges(edges, n_robots: int) -> Edges:
    """Return ``edges`` as a tuple of (i, j) int pairs, 0 ≤ i ≠ j < N, without duplicates; ConfigError otherwise."""
    try:
        pairs = [tuple(e) for e in edges]
    except TypeError as exc:
        raise ConfigError(f"edges: expected a list of pairs (i, j) but received {edges!r}") from exc
    if not pairs:
        raise ConfigError("edges: expected at least one pair (i, j); received an empty edge set")
    out: list[tuple[int, int]] = []
    seen: set[frozenset[int]] = set()
    for e in pairs:
        if len(e) != 2 or not all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in e):
            raise ConfigError(f"edges: each edge must be a pair of integer robot indices; received {e!r}")
        i, j = int(e[0]), int(e[1])
        for v in (i, j):
            if not 0 <= v < n_robots:
                raise ConfigError(
                    f"edges: edge ({i}, {j}) refers to robot {v}, which does not exist; "
                    f"robots are numbered 0..{n_robots - 1}"
                )
        if i == j:
            raise ConfigError(f"edges: edge ({i}, {j}) joins a robot to itself")
        key = frozenset((i, j))
        if key in seen:
            raise ConfigError(f"edges: edge ({i}, {j}) appears twice")
        seen.add(key)
        out.append((i, j))
    return tuple(out)


def build_rigidity_matrix(edge: tuple[int, int], n_robots: int) -> np.ndarray:
    """Q_k (9N × 9N, symmetric) with xᵀ Q_k x = (ξ_i − ξ_j)ᵀ(ξ̇_i − ξ̇_j) for edge (i, j)."""
    i, j = validate_edges([edge], n_robots)[0]
    n = STATE_PER_ROBOT * n_robots
    Q = np.zeros((n, n))
    eye = 0.5 * np.eye(DIM)
    pos = {r: STATE_PER_ROBOT * r + DIM for r in (i, j)}
    vel = {r: STATE_PER_ROBOT * r + 2 * DIM for r in (i, j)}
    for a, b, sign in ((i, i, 1.0), (j, j, 1.0), (i, j, -1.0), (j, i, -1.0)):
        Q[pos[a] : pos[a] + DIM, vel[b] : vel[b] + DIM] += sign * eye
        Q[vel[b] : vel[b] + DIM, pos[a] : pos[a] + DIM] += sign * eye
    return Q


def build_extended_rigidity_matrix(edge: tuple[int, int], x_e: np.ndarray, n_robots: int) -> np.ndarray:
    """Q̄_k ((9N+1) × (9N+1)) for the goal x_e, so that [x̃; 1]ᵀ Q̄_k [x̃; 1] = (x̃ + x_e)ᵀ Q_k (x̃ + x_e)."""
    Q = build_rigidity_matrix(edge, n_robots)
    x_e = np.asarray(x_e, dtype=float)
    Qx = Q @ x_e
    return np.block([[Q, Qx[:, None]], [Qx[None, :], np.array([[x_e @ Qx]])]])


@dataclass(frozen=True, eq=False)
class EdgeOperator:
    """A validated edge set and its difference operator.

    ``diff`` (3E × 3N) maps the stacked positions (ξ_0, …, ξ_{N−1}) to the stacked differences ξ_i − ξ_j, three rows
    per edge; ``pos_idx`` (3N) are the state indices of those positions. With dξ = diff ξ and dξ̇ = diff ξ̇, the
    rigidity term of edge k is g_k = dξ_kᵀ dξ̇_k = xᵀ Q_k x (the cost's hot path works this way; tests compare it
    with the dense Q_k to 1e-12).
    """

    edges: Edges
    n_robots: int
    diff: np.ndarray
    pos_idx: np.ndarray

    @classmethod
    def build(cls, edges, n_robots: int) -> EdgeOperator:
        """Validate ``edges`` (:func:`validate_edges`) and build ``diff`` and ``pos_idx``."""
        edges = validate_edges(edges, n_robots)
        diff = np.zeros((DIM * len(edges), DIM * n_robots))
        eye = np.eye(DIM)
        for k, (i, j) in enumerate(edges):
            diff[DIM * k : DIM * k + DIM, DIM * i : DIM * i + DIM] = eye
            diff[DIM * k : DIM * k + DIM, DIM * j : DIM * j + DIM] = -eye
        diff.setflags(write=False)
        return cls(edges, n_robots, diff, position_indices(n_robots, DIM))
