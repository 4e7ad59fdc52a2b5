"""The designed linear gain run per robot, compiled: u_i = −K_i (x̂⁽ⁱ⁾ − x_e) for every robot i, x̂⁽ⁱ⁾ robot i's
belief of the team state (its own fresh x_i; robot j's from the network's link j → i, :mod:`sim.network`).

The belief of robot j at robot i is the last packet received on link j → i (``hold``), or with ``extrapolate``
that packet's ξ_d and ξ (entries 0–5 of x_j) advanced by its ξ̇ (entries 6–8) times its age (k − send step) Δt;
ξ̇ itself is held. Only the blocks K_ij robot i uses are summed (:func:`build_pairs`), robot-major:

    u_i = −Σ_j Σ_c K[6i + r, 9j + c] (x̂_j⁽ⁱ⁾[c] − x_e[9j + c])    r = 0…5

(the compiled team gain sums the same products in another order: the same u up to rounding). The readable
reference is :meth:`controller.per_robot.PerRobotGain.compute_input` (tests/test_per_robot.py compares them).
"""

from __future__ import annotations

import numba
import numpy as np
from numba.core import types
from numba.experimental import structref

from sim.network import step_network


@structref.register
class GainArraysType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(t)) for name, t in fields)


class GainArrays(structref.StructRefProxy):
    """The named arrays of the per-robot gain (the fields of :data:`FIELDS`)."""


structref.define_boxing(GainArraysType, GainArrays)
#: pairs (P, 3) (i, j, link j → i or −1 for j = i); K (6N, 9N) and x_e (9N,) in the world frame; x_b (9,) scratch;
#: u_in (N, 6) the layer's external input; dt [s]; extrapolate (the belief)
FIELDS = {
    "pairs": types.int64[:, ::1],
    "K": types.float64[:, ::1],
    "x_e": types.float64[::1],
    "x_b": types.float64[::1],
    "u_in": types.Array(types.float64, 2, "A"),
    "dt": types.float64,
    "extrapolate": types.boolean,
}
GAIN_ARRAYS = GainArraysType(list(FIELDS.items()))


@numba.njit(cache=True)
def _new_gain_arrays(pairs, K, x_e, x_b, u_in, dt, extrapolate):
    g = structref.new(GAIN_ARRAYS)
    g.pairs, g.K, g.x_e, g.x_b, g.u_in, g.dt, g.extrapolate = pairs, K, x_e, x_b, u_in, dt, extrapolate
    return g


def build_pairs(uses: np.ndarray, link_int: np.ndarray) -> np.ndarray:
    """(P, 3) (i, j, link j → i, −1 for i = j) for every block robot i uses (``uses`` (N, N) bool), robot-major;
    KeyError if a used robot has no link (sim.network.build_links refuses that first)."""
    link_of = {(int(s), int(d)): lk for lk, (s, d) in enumerate(link_int[:, :2])}
    n = len(uses)
    rows = [
        (i, j, -1 if i == j else link_of[(j, i)]) for i in range(n) for j in range(n) if uses[i, j] or i == j
    ]
    return np.array(rows, np.int64).reshape(-1, 3)


def new_gain_arrays(uses, link_int, K, x_e, u_in, dt: float, extrapolate: bool) -> GainArrays:
    """The :class:`GainArrays` of a gain ``K`` whose robots use ``uses`` (N, N), over the links ``link_int``."""
    return _new_gain_arrays(build_pairs(uses, link_int), np.ascontiguousarray(K, float),
                            np.ascontiguousarray(x_e, float), np.zeros(9), u_in, float(dt), bool(extrapolate))  # fmt: skip


@numba.njit(cache=True, nogil=True)
def compute_robot_inputs(k, s, g):
    """u_in[i] = −Σ_j K_ij (x̂_j⁽ⁱ⁾ − x_e,j) at step k (the module docstring): ``s`` the network's
    :class:`~sim.network.NetworkArrays` (the beliefs, the fresh state), ``g`` the :class:`GainArrays`."""
    pairs, K, x_e, x_b, u_in = g.pairs, g.K, g.x_e, g.x_b, g.u_in
    xi_d, xi, xi_dot, belief_x, belief_stamp = s.xi_d, s.xi, s.xi_dot, s.belief_x, s.belief_stamp
    u_in[:, :] = 0.0
    for p in range(pairs.shape[0]):
        i, j, lk = pairs[p, 0], pairs[p, 1], pairs[p, 2]
        if lk < 0:
            for a in range(3):
                x_b[a], x_b[3 + a], x_b[6 + a] = xi_d[i, a], xi[i, a], xi_dot[i, a]
        else:
            for c in range(9):
                x_b[c] = belief_x[lk, c]
            if g.extrapolate:
                age = (k - belief_stamp[lk]) * g.dt
                for a in range(3):
                    x_b[a] += age * x_b[6 + a]
                    x_b[3 + a] += age * x_b[6 + a]
        for c in range(9):
            x_b[c] -= x_e[9 * j + c]
        for r in range(6):
            acc = 0.0
            for c in range(9):
                acc += K[6 * i + r, 9 * j + c] * x_b[c]
            u_in[i, r] -= acc


@numba.njit(cache=True, nogil=True)
def step_networked_gain(k, s, g):
    """The network's step k (:func:`sim.network.step_network`), then every robot's gain input: one call."""
    step_network(k, s)
    compute_robot_inputs(k, s, g)


__all__ = [
    "FIELDS",
    "GainArrays",
    "build_pairs",
    "compute_robot_inputs",
    "new_gain_arrays",
    "step_networked_gain",
]
