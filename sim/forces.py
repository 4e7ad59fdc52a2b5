"""Internal forces of a team holding one object (paper eqs. 4–8).

The stacked wrist forces f° = (f°_1, …, f°_N) [N], each the force robot i exerts on the object expressed in the world
frame, split into the part the object's motion needs (in the range of the grasp matrix G = (I3, …, I3)) and the part
that only squeezes or stretches it (its null space, eq. 6):

    f_int = (I − G⁺G) f°,   G⁺ = (I3/N, …, I3/N)ᵀ   →   f_int,i = f°_i − (1/N) Σ_j f°_j

For an edge (i, j) of the formation, the component along the edge, + = stretch, is

    f_axial,ij = ½ (f_int,j − f_int,i) · e_ij,   e_ij = (ξ_j − ξ_i) / ‖ξ_j − ξ_i‖

(a bar in tension T pulls robot i towards j, so robot i pushes the bar with −T e_ij and robot j with +T e_ij).
All functions are vectorised over a leading time axis.
"""

from __future__ import annotations

import numpy as np

from coopsim.errors import ShapeError


def _check_forces(f: np.ndarray, name: str) -> np.ndarray:
    f = np.asarray(f, dtype=float)
    if f.ndim < 2 or f.shape[-1] != 3 or f.shape[-2] < 2:
        raise ShapeError(f"{name} must have shape (..., N, 3) with N >= 2 robots; received shape {f.shape}")
    return f


def compute_internal_forces(f_world: np.ndarray) -> np.ndarray:
    """Internal forces f_int,i = f°_i − mean_j f°_j [N] (eq. 6) of wrist forces ``f_world`` (..., N, 3) [N]."""
    f = _check_forces(f_world, "f_world")
    return f - f.mean(axis=-2, keepdims=True)


def compute_axial_force(f_int: np.ndarray, xi: np.ndarray, edge: tuple[int, int] = (0, 1)) -> np.ndarray:
    """Component of the internal force along the edge (i, j) [N], + = stretch, − = squeeze.

    ``f_int`` and ``xi`` (grip-point positions [m]) have shape (..., N, 3); returns shape (...).
    """
    f = _check_forces(f_int, "f_int")
    x = np.asarray(xi, dtype=float)
    if x.shape != f.shape:
        raise ShapeError(f"xi must have the shape of f_int {f.shape}; received {x.shape}")
    i, j = edge
    n = f.shape[-2]
    if not (0 <= i < n and 0 <= j < n and i != j):
        raise ShapeError(f"edge {edge} is not a pair of distinct robots among 0..{n - 1}")
    return compute_edge_axial_force(f[..., j, :] - f[..., i, :], x[..., j, :] - x[..., i, :])


def compute_edge_axial_force(f_diff: np.ndarray, d: np.ndarray) -> np.ndarray:
    """½ (f_j − f_i) · d / ‖d‖ [N], + = stretch, from an edge's force difference ``f_diff`` [N] and vector
    ``d`` = ξ_j − ξ_i [m], both (..., 3); returns shape (...). The mean force cancels in the difference, so f_j − f_i
    may be taken of the wrist forces f° or of the internal forces f_int alike (the loop's per-step form)."""
    return 0.5 * np.einsum("...k,...k->...", f_diff, d) / np.linalg.norm(d, axis=-1)


def predict_quasistatic_forces(stiffness: np.ndarray, xi_d: np.ndarray, xi: np.ndarray) -> np.ndarray:
    """Quasi-static impedance force f°_i ≈ K (ξ_d,i − ξ_i) [N] (eq. 7) for ``xi_d``, ``xi`` of shape (..., N, 3) [m]."""
    k = np.asarray(stiffness, dtype=float)
    if k.shape != (3, 3):
        raise ShapeError(f"stiffness must be 3x3 [N/m]; received shape {k.shape}")
    return np.einsum("ab,...b->...a", k, np.asarray(xi_d, float) - np.asarray(xi, float))
