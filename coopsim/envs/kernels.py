"""An env step's own arithmetic in two compiled calls (the action in, the step's measures out): a dozen small
numpy calls per step cost more than the ten physics steps of a 100 Hz update are worth (benchmarks/env.py)."""

from __future__ import annotations

import math

import numba
import numpy as np

M_GOAL_DISTANCE, M_FORCE_SQ, M_FORCE_PEAK, M_FORMATION_SQ, M_FORMATION_MAX, M_ACTION_SQ = range(6)
"""The entries of :func:`measure_step`'s output."""
N_MEASURES = 6


@numba.njit(cache=True, nogil=True)
def apply_action(a, scale, u_in, held, clipped) -> int:
    """u_in ← held ← clip(a, −1, 1) · scale (a (N, 6), scale (6,)) and ``clipped`` ← the clipped action; the number
    of entries clipped, or −1 (nothing written) if an entry of ``a`` is not finite."""
    n, m = a.shape
    for i in range(n):
        for j in range(m):
            if not math.isfinite(a[i, j]):
                return -1
    count = 0
    for i in range(n):
        for j in range(m):
            v = a[i, j]
            if v > 1.0:
                v, count = 1.0, count + 1
            elif v < -1.0:
                v, count = -1.0, count + 1
            clipped[i, j] = v
            u = v * scale[j]
            u_in[i, j] = u
            held[i, j] = u
    return count


@numba.njit(cache=True, nogil=True)
def measure_step(x, goal, f_edge, edges, rest, clipped, out) -> None:
    """``out`` (:data:`N_MEASURES`,): e = mean_i ‖ξ_i − goal_i‖ [m], mean_e f_e² [N²], max_e |f_e| [N],
    mean_e (ℓ_e − ℓ_e,0)² [m²], max_e |ℓ_e − ℓ_e,0| [m], mean a² (x (N, 9) with ξ = x[:, 3:6], edges (E, 2),
    rest (E,) the edges' lengths at t = 0)."""
    n = x.shape[0]
    e = 0.0
    for i in range(n):
        s = 0.0
        for c in range(3):
            d = x[i, 3 + c] - goal[i, c]
            s += d * d
        e += math.sqrt(s)
    out[M_GOAL_DISTANCE] = e / n
    f_sq, f_peak, l_sq, l_max = 0.0, 0.0, 0.0, 0.0
    n_edges = edges.shape[0]
    for k in range(n_edges):
        f = f_edge[k]
        f_sq += f * f
        f_peak = max(f_peak, abs(f))
        s = 0.0
        for c in range(3):
            d = x[edges[k, 1], 3 + c] - x[edges[k, 0], 3 + c]
            s += d * d
        dl = math.sqrt(s) - rest[k]
        l_sq += dl * dl
        l_max = max(l_max, abs(dl))
    out[M_FORCE_SQ] = f_sq / n_edges if n_edges else 0.0
    out[M_FORCE_PEAK] = f_peak
    out[M_FORMATION_SQ] = l_sq / n_edges if n_edges else 0.0
    out[M_FORMATION_MAX] = l_max
    a_sq = 0.0
    for i in range(clipped.shape[0]):
        for j in range(clipped.shape[1]):
            a_sq += clipped[i, j] * clipped[i, j]
    out[M_ACTION_SQ] = a_sq / clipped.size


def bind_kernels(a: np.ndarray, scale: np.ndarray, u_in: np.ndarray, held: np.ndarray, clipped: np.ndarray,
                 x: np.ndarray, goal: np.ndarray, f_edge: np.ndarray, edges: np.ndarray, rest: np.ndarray,
                 out: np.ndarray):
    """The two kernels' compiled entry points for these arrays' types (compiled, or loaded from numba's cache, now)."""
    from sim.entry import entry_point

    return (entry_point(apply_action, a, scale, u_in, held, clipped),
            entry_point(measure_step, x, goal, f_edge, edges, rest, clipped, out))
