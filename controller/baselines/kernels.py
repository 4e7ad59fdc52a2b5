"""The compiled (numba) updates of the built-in baselines (:mod:`controller.compiled`): the same arithmetic as their
Python ``compute_input``, on the observation's buffers, written into u (N, 6).

Each kernel follows its Python twin's operations in the same order, so that its u is the twin's bit for bit on
this machine: the matrix products the twin makes with numpy's ``@`` go through BLAS here too (``np.dot``: the same
OpenBLAS kernels, with the shapes numpy gives them — a product with one row is a vector product, as numpy makes
it), the element-wise arithmetic and the reductions of three terms (left to right, as numpy sums them) are written
out. Two exceptions, both exact: the incidence products of ``rigidity_force`` (B ξ, B f, Bᵀ c: entries −1, 0, +1,
so each sum is one rounding of ξ_j − ξ_i, or the edges' terms added in edge order) are written as those sums.
The tests compare each kernel with its twin, record against record (tests/test_compiled_controllers.py).

The state a kernel keeps between updates lives in the arrays it is given (the regulator's integral and its clock
[has run (1/0), t_last], the pose of ``rigid``'s reference, the turn's start of ``leader_follower``).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba.core import types
from numba.experimental import structref

#: the entries of a force regulator's ``gains`` array: k_p [−], k_i [1/s], the integral's clamp z_max = max_integral
#: / k_i (0 for k_i = 0); of ``lqr_force``'s also the frame of its integral (1: the formation's, 0: the world)
GAIN_KP, GAIN_KI, GAIN_Z_MAX, GAIN_OBJECT_FRAME = range(4)
#: the entries of a ``clock`` array: 1 once an update has run, and that update's t [s]
CLOCK_STARTED, CLOCK_T = range(2)

_F1, _F2, _I2 = types.float64[::1], types.float64[:, ::1], types.int64[:, ::1]
#: the arrays of a force-feedback kernel (``lqr_force``'s and ``rigidity_force``'s), in one structref so that a call
#: unboxes one argument instead of six to eight: the motion gain K (6N, 9N) and goal x_e (9N,), the regulator's
#: ``gains`` (GAIN_*), ``integral`` and ``clock`` (CLOCK_*); ``lqr_force``'s centred home shape's horizontal part
#: transposed (2, N); ``rigidity_force``'s ``edges`` (E, 2), B Bᵀ (E, E) and ε I (E, E) (empty where unused)
FORCE_FEEDBACK_FIELDS = {"K": _F2, "x_e": _F1, "gains": _F1, "integral": _F1, "clock": _F1, "shape_xy_t": _F2,
                         "edges": _I2, "BBt": _F2, "eps": _F2}


@structref.register
class ForceFeedbackArraysType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(t)) for name, t in fields)


class ForceFeedbackArrays(structref.StructRefProxy):
    """A force-feedback kernel's named arrays (:data:`FORCE_FEEDBACK_FIELDS`)."""


structref.define_boxing(ForceFeedbackArraysType, ForceFeedbackArrays)
FORCE_FEEDBACK_ARRAYS = ForceFeedbackArraysType(list(FORCE_FEEDBACK_FIELDS.items()))


@numba.njit(cache=True)
def _new_force_feedback_arrays(K, x_e, gains, integral, clock, shape_xy_t, edges, BBt, eps):
    s = structref.new(FORCE_FEEDBACK_ARRAYS)
    s.K, s.x_e, s.gains, s.integral, s.clock = K, x_e, gains, integral, clock
    s.shape_xy_t, s.edges, s.BBt, s.eps = shape_xy_t, edges, BBt, eps
    return s


def new_force_feedback_arrays(**fields) -> ForceFeedbackArrays:
    """A :class:`ForceFeedbackArrays` from its fields by name (copied: contiguous, writeable); the fields a
    controller does not use may be left out (empty)."""
    unknown = set(fields) - set(FORCE_FEEDBACK_FIELDS)
    if unknown:
        raise TypeError(f"new_force_feedback_arrays: unknown fields {sorted(unknown)}; valid: "
                        f"{list(FORCE_FEEDBACK_FIELDS)}")
    given = {}
    for name, t in FORCE_FEEDBACK_FIELDS.items():
        dtype = np.int64 if t.dtype == types.int64 else np.float64
        given[name] = np.array(fields[name], dtype, order="C") if name in fields else np.zeros((0,) * t.ndim, dtype)
    return _new_force_feedback_arrays(**given)


@numba.njit(cache=True, nogil=True)
def write_motion_input(K, x_e, x, u):
    """u ← (K (x_e − x)) as (N, 6): a motion gain's input, x (N, 9) stacked robot after robot."""
    v = np.dot(K, x_e - x.ravel())
    n = u.shape[0]
    for i in range(n):
        for j in range(6):
            u[i, j] = v[6 * i + j]


@numba.njit(cache=True, nogil=True)
def regulate_force(t, f, gains, integral, clock):
    """:meth:`controller.baselines.common.ForceRegulator.update`: c = −(k_p f + k_i z), z += (t − t_last) f clamped
    to ±z_max (from the second update on, when k_i > 0)."""
    kp, ki, z_max = gains[GAIN_KP], gains[GAIN_KI], gains[GAIN_Z_MAX]
    if clock[CLOCK_STARTED] != 0.0 and ki > 0.0:
        step = t - clock[CLOCK_T]
        for i in range(f.shape[0]):
            z = integral[i] + step * f[i]
            if z > z_max:  # np.minimum, np.maximum (a NaN stays NaN)
                z = z_max
            if z < -z_max:
                z = -z_max
            integral[i] = z
    clock[CLOCK_STARTED] = 1.0
    clock[CLOCK_T] = t
    c = np.empty(f.shape[0])
    for i in range(f.shape[0]):
        c[i] = -(kp * f[i] + ki * integral[i])
    return c


@numba.njit(cache=True, nogil=True)
def rotation_z(yaw):
    """R_z(ψ) (3, 3) (:func:`controller.formation.rotation_z`)."""
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.zeros((3, 3))
    R[0, 0], R[0, 1], R[1, 0], R[1, 1], R[2, 2] = c, -s, s, c, 1.0
    return R


@numba.njit(cache=True, nogil=True)
def multiply_rows(a, b):
    """a @ b for a (m, k), as numpy makes it: a vector product for one row."""
    if a.shape[0] == 1:
        return np.dot(a[0], b).reshape(1, b.shape[1])
    return np.dot(a, b)


@numba.njit(cache=True, nogil=True)
def fit_yaw(points, shape_xy_t):
    """ψ of ``points`` (N, 3) relative to a shape centred on its centroid, given as its (2, N) horizontal part
    transposed (:func:`controller.formation.compute_heading`)."""
    n = points.shape[0]
    p = np.empty((n, 2))
    for i in range(n):
        p[i, 0], p[i, 1] = points[i, 0], points[i, 1]
    h = np.dot(shape_xy_t, p)
    return math.atan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])


@numba.njit(cache=True, nogil=True)
def fit_planar_pose(points, shape):
    """The centroid (3,) and yaw of ``points`` (N, 3) relative to ``shape`` (N, 3)
    (:func:`controller.formation.fit_planar_pose` without its residual)."""
    n = points.shape[0]
    pm, sm = np.zeros(3), np.zeros(3)
    for i in range(n):  # numpy's mean over axis 0: the rows added in order, then ÷ N
        for a in range(3):
            pm[a] += points[i, a]
            sm[a] += shape[i, a]
    for a in range(3):
        pm[a] /= n
        sm[a] /= n
    sc_t, pc = np.empty((2, n)), np.empty((n, 2))
    for i in range(n):
        for a in range(2):
            sc_t[a, i] = shape[i, a] - sm[a]
            pc[i, a] = points[i, a] - pm[a]
    h = np.dot(sc_t, pc)
    return pm, math.atan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])


@numba.njit(cache=True, nogil=True)
def wrap_angle(angle):
    """``angle`` [rad] into [−π, π) (:func:`controller.formation.wrap_angle`)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=True, nogil=True)
def lqr_force_update(t, obs, ff):
    """:meth:`controller.baselines.lqr_force.LqrForceController.compute_input`: u = −K (x − x_e) + [0 ; c], c the
    P + I regulator's on f_int, in the formation's frame (gains[GAIN_OBJECT_FRAME] = 1) or the world's."""
    x, f_int, u = obs.x, obs.f_int, obs.u
    gains, integral, clock = ff.gains, ff.integral, ff.clock
    n = u.shape[0]
    write_motion_input(ff.K, ff.x_e, x, u)
    if gains[GAIN_OBJECT_FRAME] == 0.0:
        c = regulate_force(t, f_int.ravel(), gains, integral, clock)
        for i in range(n):
            for a in range(3):
                u[i, 3 + a] += c[3 * i + a]
        return
    R = rotation_z(fit_yaw(x[:, 3:6], ff.shape_xy_t))
    f_body = np.dot(f_int, R)  # Rᵀ f_int,i per robot
    c = regulate_force(t, f_body.ravel(), gains, integral, clock)
    back = np.dot(c.reshape(n, 3), R.T)
    for i in range(n):
        for a in range(3):
            u[i, 3 + a] += back[i, a]


@numba.njit(cache=True, nogil=True)
def rigidity_force_update(t, obs, ff):
    """:meth:`controller.baselines.rigidity_force.RigidityForceController.compute_input`: u = −K (x − x_e) +
    [0 ; R̂ᵀ c], c the P + I regulator's on the least-squares edge tensions t = (R̂ R̂ᵀ + ε I)⁻¹ R̂ f_int."""
    x, f_int, u, edges = obs.x, obs.f_int, obs.u, ff.edges
    n, E = u.shape[0], edges.shape[0]
    write_motion_input(ff.K, ff.x_e, x, u)
    e = np.empty((E, 3))
    rhs = np.empty(E)
    for k in range(E):
        i, j = edges[k, 0], edges[k, 1]
        d0, d1, d2 = x[j, 3] - x[i, 3], x[j, 4] - x[i, 4], x[j, 5] - x[i, 5]  # B ξ (one rounding each)
        norm = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        e[k, 0], e[k, 1], e[k, 2] = d0 / norm, d1 / norm, d2 / norm
        b0, b1, b2 = f_int[j, 0] - f_int[i, 0], f_int[j, 1] - f_int[i, 1], f_int[j, 2] - f_int[i, 2]  # B f
        rhs[k] = e[k, 0] * b0 + e[k, 1] * b1 + e[k, 2] * b2
    if E == 1:  # numpy's e @ eᵀ of one row is a dot product
        ee = np.empty((1, 1))
        ee[0, 0] = np.dot(e[0], e[0])
    else:
        ee = np.dot(e, e.T)
    tension = np.linalg.solve(ff.BBt * ee + ff.eps, rhs)
    c = regulate_force(t, tension, ff.gains, ff.integral, ff.clock)
    back = np.zeros((n, 3))  # Bᵀ (c e): each robot's edge terms added in edge order
    for k in range(E):
        i, j = edges[k, 0], edges[k, 1]
        for a in range(3):
            ce = c[k] * e[k, a]
            back[i, a] -= ce
            back[j, a] += ce
    for i in range(n):
        for a in range(3):
            u[i, 3 + a] += back[i, a]


#: the entries of ``rigid``'s ``setup`` array: k_anchor [1/s], the goal's yaw ψ_g [rad], the update interval [s]
RIGID_K_ANCHOR, RIGID_YAW_GOAL, RIGID_INTERVAL = range(3)


@numba.njit(cache=True, nogil=True)
def rigid_update(t, obs, setup, goal, shape, f_d, transition, s, clock):
    """:meth:`controller.baselines.rigid.RigidController.compute_input`: the rigid image of the formation's shape at
    the reference pose p(t) = e^{A_cl (t − t_last)} p(t_last) (``transition`` = e^{A_cl Δt} for the update interval
    Δt; ``s`` (8,) = [p − p_g ; ṗ], started at the first update from the pose of the desired grip points)."""
    x, u = obs.x, obs.u
    n = u.shape[0]
    xi_d = np.ascontiguousarray(x[:, 0:3])
    yaw_goal = setup[RIGID_YAW_GOAL]
    if clock[CLOCK_STARTED] == 0.0:
        centroid, yaw = fit_planar_pose(xi_d, shape)
        for a in range(3):
            s[a] = centroid[a] - goal[a]
        s[3] = wrap_angle((yaw_goal + yaw) - goal[3])
        for a in range(4, 8):
            s[a] = 0.0
        clock[CLOCK_STARTED], clock[CLOCK_T] = 1.0, t
    elif t != clock[CLOCK_T]:
        if abs((t - clock[CLOCK_T]) - setup[RIGID_INTERVAL]) > 1e-9:
            raise ValueError("rigid: updates must come at the controller's own rate")
        s[:] = np.dot(transition, s)
        clock[CLOCK_T] = t
    p0, p1, p2, p3 = s[0] + goal[0], s[1] + goal[1], s[2] + goal[2], s[3] + goal[3]
    R = rotation_z(p3 - yaw_goal)
    arm = multiply_rows(shape, R.T)
    k_anchor = setup[RIGID_K_ANCHOR]
    for i in range(n):
        u[i, 0] = k_anchor * ((p0 + arm[i, 0]) - xi_d[i, 0]) + s[4]
        u[i, 1] = k_anchor * ((p1 + arm[i, 1]) - xi_d[i, 1]) + s[5]
        u[i, 2] = k_anchor * ((p2 + arm[i, 2]) - xi_d[i, 2]) + s[6]
        u[i, 0] -= s[7] * arm[i, 1]
        u[i, 1] += s[7] * arm[i, 0]
        for a in range(3):
            u[i, 3 + a] = f_d[a]


#: the entries of ``leader_follower``'s ``setup`` array: the leader's index, k_follow [1/s], τ = turn_time [s]
LF_LEADER, LF_K_FOLLOW, LF_TURN_TIME = range(3)


@numba.njit(cache=True, nogil=True)
def leader_follower_update(t, obs, setup, K_leader, x_e_leader, offsets, shape, turn):
    """:meth:`controller.baselines.leader_follower.LeaderFollowerController.compute_input`: the leader's LQR, the
    followers on its measured grip point with their offsets turned by the critically damped ψ(t); ``turn`` (3,) =
    [started (1/0), ψ₀ − ψ_g, t₀]; ``offsets`` (N − 1, 3) the followers' (in robot order)."""
    x, u = obs.x, obs.u
    n = u.shape[0]
    L = int(setup[LF_LEADER])
    if turn[0] == 0.0:
        _, yaw = fit_planar_pose(np.ascontiguousarray(x[:, 0:3]), shape)
        turn[0], turn[1], turn[2] = 1.0, wrap_angle(yaw), t
    for i in range(n):
        for j in range(6):
            u[i, j] = 0.0
    v = np.dot(K_leader, x_e_leader - x[L])
    for j in range(6):
        u[L, j] = v[j]
    tau = setup[LF_TURN_TIME]
    s = (t - turn[2]) / tau
    decay = math.exp(-s)
    yaw, yaw_rate = turn[1] * (1.0 + s) * decay, -turn[1] * s * decay / tau
    arm = multiply_rows(offsets, rotation_z(yaw).T)
    k_follow = setup[LF_K_FOLLOW]
    f = 0
    for i in range(n):
        if i == L:
            continue
        for a in range(3):
            u[i, a] = k_follow * ((x[L, 3 + a] + arm[f, a]) - x[i, a]) + x[L, 6 + a]
        u[i, 0] -= yaw_rate * arm[f, 1]
        u[i, 1] += yaw_rate * arm[f, 0]
        f += 1
