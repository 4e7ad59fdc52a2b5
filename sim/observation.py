"""The team controller's observation, computed in one compiled call (:func:`fill_observation`): what
:class:`sim.stages.Control` hands a :class:`controller.team.TeamController` at each update.

Per robot i, from the impedance layer's state of this step and the wrist reading s_i (N, 6) the controller reads:

    x_i = [ξ_d,i ; ξ_i ; ξ̇_i]                       [m, m, m/s]
    W_i = diag(R_i, R_i) T_i s_i                      the reading at the grip point, world frame [N, N·m]
    f*_i = W_f,i + m_c,i (g − a_i)                     the force on the object (tool and grip bodies taken off) [N]
    f_int,i = f*_i − (1/N) Σ_j f*_j                    the internal force (eq. 6) [N]
    f_e = ½ (f_int,j − f_int,i) · (ξ_j − ξ_i)/‖ξ_j − ξ_i‖   along each rigid edge e = (i, j), + = stretch [N]

(the same arithmetic as :func:`sim.forces.compute_internal_forces` and :func:`sim.forces.compute_edge_axial_force`,
in loops: one call instead of some twenty numpy calls of a few small arrays each).
"""

from __future__ import annotations

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, error_model="numpy")  # a zero-length edge gives inf/nan, not an exception
def fill_observation(xi_d, xi, xi_dot, R, acc, wrench_map, sens, carried, gravity, edges, qpos, qvel, pose_idx,
                     vel_idx, x, wrench, f_int, f_edge, pose, vel):
    """Write x (N, 9), wrench (N, 6), f_int (N, 3), f_edge (E,) (see the module docstring) and the bases' poses
    and velocities (3B,) (``qpos[pose_idx]``, ``qvel[vel_idx]``: x, y, yaw per base, base-major); ``gravity`` (3,)
    [m/s²] is the scene's."""
    n = xi.shape[0]
    for a in range(pose_idx.shape[0]):
        pose[a] = qpos[pose_idx[a]]
        vel[a] = qvel[vel_idx[a]]
    loc = np.empty(6)
    mean = np.zeros(3)
    for i in range(n):
        for a in range(3):
            x[i, a] = xi_d[i, a]
            x[i, 3 + a] = xi[i, a]
            x[i, 6 + a] = xi_dot[i, a]
        for r in range(6):
            s = 0.0
            for c in range(6):
                s += wrench_map[i, r, c] * sens[i, c]
            loc[r] = s
        for a in range(3):
            f = 0.0
            m = 0.0
            for b in range(3):
                f += R[i, a, b] * loc[b]
                m += R[i, a, b] * loc[3 + b]
            wrench[i, a] = f
            wrench[i, 3 + a] = m
        for a in range(3):
            f_int[i, a] = wrench[i, a] + carried[i] * (gravity[a] - acc[i, a])
            mean[a] += f_int[i, a]
    for a in range(3):
        mean[a] /= n
    for i in range(n):
        for a in range(3):
            f_int[i, a] -= mean[a]
    for e in range(edges.shape[0]):
        i, j = edges[e, 0], edges[e, 1]
        dot = 0.0
        length = 0.0
        for a in range(3):
            d = xi[j, a] - xi[i, a]
            dot += (f_int[j, a] - f_int[i, a]) * d
            length += d * d
        f_edge[e] = 0.5 * dot / math.sqrt(length)


@numba.njit(cache=True, nogil=True)
def accept_input(u, u_in) -> bool:
    """u_in ← u (N, 6); False if an entry is not finite (u_in then holds it: the run stops on it)."""
    finite = True
    for i in range(u.shape[0]):
        for j in range(u.shape[1]):
            v = u[i, j]
            u_in[i, j] = v
            if not math.isfinite(v):
                finite = False
    return finite
