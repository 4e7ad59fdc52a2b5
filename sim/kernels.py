"""Optional compiled kernels (numba) for the linear part of one impedance step; used when numba is installed.

:meth:`sim.impedance.ImpedanceLayer.step` spends most of its time not computing but calling: about fifteen numpy and
MuJoCo calls of 0.5–2 µs each for products of a few dozen numbers. :func:`linear_middle` does the same arithmetic
in one call — the grip twists J v, the wrenches W_i = diag(R_i, R_i) T_i s_i, [cos θ H ; sin θ H], out = G z over G's
nonzeros (CSR), b − J q̈_0, the Cholesky factor of J Jᵀ and the solve, Jᵀ W and q̈* = q̈_0 + Jᵀ y — and
:func:`torque_tail` the torque sum and the clip test. The numbers are those of the numpy path up to the order of
the sums (BLAS's blocked sums against plain loops): ~1e-13 relative in ξ over a 10 s run. Without numba
(``AVAILABLE`` False) the layer uses its numpy path only.
"""

from __future__ import annotations

import math

import numpy as np

try:
    import numba
except ImportError:  # optional: the numpy path is complete without it
    numba = None

AVAILABLE = numba is not None


#: the integer arguments of :func:`linear_middle`, in the order of its ``offsets`` array
OFFSETS = ("c0", "c1", "z_h", "z_twist", "z_ch", "z_sh", "z_wrench", "z_rhs", "yaw_q", "o_b", "o_qdd0", "n", "z_v",
           "nv", "qdd")
MINDIAG = 1e-12  # a pivot of J Jᵀ below it: rank lost (MuJoCo's mju_cholFactor's test, as in the numpy path)


def _linear_middle(j_rows, sens, wrench_map, z, g_int, g_val, out, jjt, loc, a_id, jt_w, offsets, rotations,
                   translations):
    """The step between Pinocchio's kinematics and its rnea (see the module docstring); False if J Jᵀ lost rank.

    ``offsets``: the integers named in :data:`OFFSETS` (arm columns c0:c1 of ``j_rows``, block starts in z and out,
    N, where v starts in z and its size, where q̈* starts in ``a_id``); ``g_int``: G's CSR row pointers, then its
    column indices; ``rotations``, ``translations``: the grip frames' placements (live views of Pinocchio's data),
    copied into z's H first.
    """
    c0, c1, z_h, z_twist, z_ch, z_sh = offsets[0], offsets[1], offsets[2], offsets[3], offsets[4], offsets[5]
    z_wrench, z_rhs, yaw_q, o_b, o_qdd0, n = offsets[6], offsets[7], offsets[8], offsets[9], offsets[10], offsets[11]
    z_v, nv, qdd = offsets[12], offsets[13], offsets[14]
    m6 = 6 * n
    na = c1 - c0
    n_out = out.shape[0]
    for i in range(n):  # H_i = [R_i | p_i]
        rot, pos = rotations[i], translations[i]
        for a in range(3):
            for b in range(3):
                z[z_h + 12 * i + 4 * a + b] = rot[a, b]
            z[z_h + 12 * i + 4 * a + 3] = pos[a]
    for r in range(m6):  # twist = J v
        acc = 0.0
        for c in range(nv):
            acc += j_rows[r, c] * z[z_v + c]
        z[z_twist + r] = acc
    for i in range(n):  # W_i: the reading moved to the grip point (T_i), then turned into the world by R_i
        for r in range(6):
            acc = 0.0
            for c in range(6):
                acc += wrench_map[i, r, c] * sens[i, c]
            loc[r] = acc
        h = z_h + 12 * i
        for a in range(3):
            f = 0.0
            m = 0.0
            for b in range(3):
                rab = z[h + 4 * a + b]
                f += rab * loc[b]
                m += rab * loc[3 + b]
            z[z_wrench + 6 * i + a] = f
            z[z_wrench + 6 * i + 3 + a] = m
    cy, sy = math.cos(z[yaw_q]), math.sin(z[yaw_q])
    for k in range(12 * n):
        z[z_ch + k] = z[z_h + k] * cy
        z[z_sh + k] = z[z_h + k] * sy
    for r in range(out.shape[0]):  # out = G z
        acc = 0.0
        for p in range(g_int[r], g_int[r + 1]):
            acc += g_val[p] * z[g_int[n_out + 1 + p]]
        out[r] = acc
    for r in range(m6):  # rhs = b − J q̈_0 and the lower triangle of J Jᵀ
        acc = 0.0
        for c in range(na):
            acc += j_rows[r, c0 + c] * out[o_qdd0 + c]
        z[z_rhs + r] = out[o_b + r] - acc
        for s in range(r + 1):
            acc = 0.0
            for c in range(na):
                acc += j_rows[r, c0 + c] * j_rows[s, c0 + c]
            jjt[r, s] = acc
    for j in range(m6):  # Cholesky, J Jᵀ = L Lᵀ (L in the lower triangle)
        d = jjt[j, j]
        for k in range(j):
            d -= jjt[j, k] * jjt[j, k]
        if d < MINDIAG:
            return False
        d = math.sqrt(d)
        jjt[j, j] = d
        for i in range(j + 1, m6):
            s = jjt[i, j]
            for k in range(j):
                s -= jjt[i, k] * jjt[j, k]
            jjt[i, j] = s / d
    for i in range(m6):  # L Lᵀ y = rhs, in place
        s = z[z_rhs + i]
        for k in range(i):
            s -= jjt[i, k] * z[z_rhs + k]
        z[z_rhs + i] = s / jjt[i, i]
    for i in range(m6 - 1, -1, -1):
        s = z[z_rhs + i]
        for k in range(i + 1, m6):
            s -= jjt[k, i] * z[z_rhs + k]
        z[z_rhs + i] = s / jjt[i, i]
    for c in range(na):  # Jᵀ W and q̈* = q̈_0 + Jᵀ y
        aw = 0.0
        ay = 0.0
        for r in range(m6):
            jv = j_rows[r, c0 + c]
            aw += jv * z[z_wrench + r]
            ay += jv * z[z_rhs + r]
        jt_w[c] = aw
        a_id[qdd + c] = ay + out[o_qdd0 + c]
    return True


def _torque_tail(jt_w, tau_id, a0, friction, inv_lim, out):
    """out = (Jᵀ W + τ_id,arm) + d_j q̇; returns Σ (out_i / τ_max,i)² (< 1: nothing to clip)."""
    total = 0.0
    for i in range(out.shape[0]):
        t = (jt_w[i] + tau_id[a0 + i]) + friction[i]
        out[i] = t
        r = t * inv_lim[i]
        total += r * r
    return total


if AVAILABLE:
    linear_middle = numba.njit(cache=True, nogil=True)(_linear_middle)
    torque_tail = numba.njit(cache=True, nogil=True)(_torque_tail)
else:
    linear_middle = torque_tail = None

_WARMED: set[int] = set()


def warm_up(n_robots: int) -> None:
    """Compile (or load from numba's on-disk cache) both kernels for a team of ``n_robots``, once per process, by
    calling them on arguments of the types a run passes (rotations are Pinocchio's Fortran-ordered 3 × 3 views, one
    per robot in a tuple, whose length is part of the signature; Jᵀ W is a strided view). All sizes are 0, so every
    loop of the kernels runs zero times. The impedance layer calls it when it is built, so that compiling is never
    part of a run's timed loop."""
    if not AVAILABLE or n_robots in _WARMED:
        return
    f1, f2, f3 = np.zeros(1), np.zeros((1, 1)), np.zeros((1, 1, 1))
    offsets = np.zeros(len(OFFSETS), np.int64)
    rotations = tuple(np.asfortranarray(np.eye(3)) for _ in range(n_robots))
    translations = tuple(np.zeros(3) for _ in range(n_robots))
    strided = np.zeros(4)[::2]  # typed 'A' (not contiguous), as the layer's Jᵀ W buffer
    linear_middle(f2, f2, f3, f1, np.zeros(2, np.int64), f1, np.zeros(0), f2, f1, f1, strided, offsets, rotations,
                  translations)
    torque_tail(strided, f1, 0, f1, f1, f1)
    _WARMED.add(n_robots)


def csr_pattern(*matrices: np.ndarray) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """[row pointers ; column indices] (int64) of the union of the matrices' nonzeros, and the (rows, cols) of it."""
    nonzero = np.zeros(matrices[0].shape, bool)
    for a in matrices:
        nonzero |= a != 0
    rows, cols = np.nonzero(nonzero)
    ptr = np.searchsorted(rows, np.arange(nonzero.shape[0] + 1))
    return np.concatenate([ptr, cols]).astype(np.int64), (rows, cols)
