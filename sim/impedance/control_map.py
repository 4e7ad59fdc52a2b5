"""The linear part of one control step as one matrix: ``out = G z`` (see :mod:`sim.impedance`).

The feature vector z holds, robot after robot within each block (N robots, J_k arm joints of robot k, ΣJ_k = nj in
all; the arms' blocks are flat and robot-major):

    xi_d (3N)    desired positions ξ_d [m]
    acc (3N)     the grip points' commanded acceleration of the previous step [m/s²] (the sensors are one step old)
    H (12N)      grip frames' placements [R | p] (the top 3 rows of the 4×4, row-major)
    twist (6N)   grip-point twists [v ; ω] [m/s ; rad/s]
    cH, sH (12N each)  H_i times cos θ_b and sin θ_b of the yaw θ_b of robot i's base (so that the orientation
                 error about R_d = R_z(θ_b) R_0 is linear in z)
    drift (6N)   c = J̇v + J_p q̈_p [lin ; ang]
    q, v         Pinocchio's configuration and velocity (platform and arms)
    u_in (6N)    only with an external team input: u = [ξ̇_d ; f_d] per robot, world frame, written by the caller
    one (1)      the constant 1
    wrench (6N)  measured wrench at the grip point (all beyond the sensor), world frame [f ; m] [N ; N·m]
    rhs (6N)     scratch for the Jacobian solve, after G's columns
    jt_w (ΣJ_k), v_prev (3B)  scratch of the compiled step (:mod:`sim.impedance.kernels`): Jᵀ W, the bases' previous
                 velocities (B bases, base-major)

and G maps it to, in this order:

    u (6N)        u = −K (x − x_e), x_i = [ξ_d,i ; ξ_i ; ξ̇_i], u_i = [ξ̇_d,i ; f_d,i] (or the external u_in)
    b (6N)        ẍ* − c, the commanded grip-point acceleration less the drift [lin ; ang]
    acc (3N)      a_lin, the commanded linear acceleration (copied into z's ``acc`` for the next step)
    qdd0 (ΣJ_k)   posture acceleration k_n (q_home − q) − d_n q̇ of the arm joints
    friction (ΣJ_k) the arm joints' viscous friction d_j q̇ [N·m] (MuJoCo's joint damping; Pinocchio's rnea omits it)
    xi_d_next (3N) ξ_d + Δt ξ̇_d (the controller's explicit Euler step)
    platform (8B) for the platform law, per base b: centroid of its own arms' ξ_d (x, y), of their ξ̇_d (x, y), the
                  whole formation's heading vector h = Σ w_i ξ_d,i (x, y) and its rate (x, y)
                  (:func:`controller.formation.compute_heading_weights`)
    edges (6E)    per formation edge (i, j): f*_j − f*_i and ξ_j − ξ_i

With E = R R_dᵀ = (R R_0ᵀ) R_zᵀ and F = R R_0ᵀ (linear in R), the orientation error ½ vee(E − Eᵀ) is
½ (F20 s + F21 c − F12, F02 − F20 c + F21 s, F10 c − F11 s − F00 s − F01 c): linear in (H, cH, sH).

G = G0 + s Gu where Gu holds everything that passes through u and s ∈ [0, 1] is the optional start-up ramp. With a
linear gain u's rows of G are −K P (P picks x out of z) and K x_e in the column ``one``; with an external input they
pick z's ``u_in`` block, so that everything u feeds (the impedance law, the Euler step of ξ_d, the platform
features, ``out[u]``) reads what the caller wrote, through the same G.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controller.formation import compute_edge_heading_weights

# ½ vee(E − Eᵀ) in terms of F = R R_0ᵀ: per component a list of (F row, F column, coefficient, factor) where the
# factor is 1, cos θ or sin θ (see the module docstring)
_PHI_TERMS = (
    ((2, 0, 1.0, "s"), (2, 1, 1.0, "c"), (1, 2, -1.0, "1")),
    ((0, 2, 1.0, "1"), (2, 0, -1.0, "c"), (2, 1, 1.0, "s")),
    ((1, 0, 1.0, "c"), (1, 1, -1.0, "s"), (0, 0, -1.0, "s"), (0, 1, -1.0, "c")),
)


class Blocks:
    """Consecutive named slices of a vector (``.name`` is a slice, ``.size`` the total length)."""

    def __init__(self, sizes: list[tuple[str, int]]) -> None:
        start = 0
        for name, size in sizes:
            setattr(self, name, slice(start, start + size))
            start += size
        self.size = start


def feature_blocks(n: int, nq: int, nv: int, external: bool = False, nj: int = 0, n_bases: int = 1) -> Blocks:
    """z's blocks; G's columns stop at ``wrench.stop`` (``rhs``, ``jt_w`` (``nj`` = ΣJ_k, the team's arm joints) and
    ``v_prev`` (3 per base) are scratch). ``external``: with the ``u_in`` block (the blocks before it, which the
    loop records, are the same either way)."""
    return Blocks([("xi_d", 3 * n), ("acc", 3 * n), ("H", 12 * n), ("twist", 6 * n), ("cH", 12 * n),
                   ("sH", 12 * n), ("drift", 6 * n), ("q", nq), ("v", nv), ("u_in", 6 * n if external else 0),
                   ("one", 1), ("wrench", 6 * n), ("rhs", 6 * n), ("jt_w", nj), ("v_prev", 3 * n_bases)])


def output_blocks(n: int, nj: int, n_edges: int, n_bases: int = 1) -> Blocks:
    """G's output blocks (``nj`` = ΣJ_k, the team's arm joints; 8 platform features per base); ``xi_d_next`` and
    ``acc`` are adjacent like z's ``xi_d`` and ``acc`` (one copy per step)."""
    return Blocks([("u", 6 * n), ("b", 6 * n), ("qdd0", nj), ("friction", nj), ("xi_d_next", 3 * n),
                   ("acc", 3 * n), ("platform", 8 * n_bases), ("edges", 6 * n_edges)])


@dataclass(frozen=True)
class LawParameters:
    """What G is made of: the gain and goal in scene coordinates (None, None: the team input is external), the
    impedance, the gains, the loads."""

    K: np.ndarray | None  # (6N, 9N)
    x_e: np.ndarray | None  # (9N,) [m, m, m/s]
    M: np.ndarray  # (3, 3) [kg]
    D: np.ndarray  # (3, 3) [N·s/m]
    Kimp: np.ndarray  # (3, 3) [N/m]
    rot_stiffness: float  # [1/s²]
    rot_damping: float  # [1/s]
    null_stiffness: float  # [1/s²]
    null_damping: float  # [1/s]
    q_home: np.ndarray  # (ΣJ_k,) [rad]
    home_rotation: np.ndarray  # (N, 3, 3) R_0: grip frames relative to their base's yaw frame at home
    arm_q: np.ndarray  # (ΣJ_k,) arm joints in Pinocchio's q
    arm_v: np.ndarray  # (ΣJ_k,) arm joints in Pinocchio's v
    joint_damping: np.ndarray  # (ΣJ_k,) [N·m·s/rad] viscous friction of the arm joints
    yaw_v: np.ndarray  # (N,) the yaw of each robot's base in Pinocchio's v
    tool_mass: np.ndarray  # (N,) [kg], beyond the sensor, not in the Pinocchio model
    grip_mass: np.ndarray  # (N,) [kg], neither in the Pinocchio model nor part of the object
    payload_mass: float  # [kg]
    gravity: np.ndarray  # (3,) [m/s²]
    dt: float  # [s]
    edges: np.ndarray  # (E, 2)
    heading_weights: np.ndarray | None = None  # (N, 2) complex weights of the heading; None: the first edge's
    arm_base: np.ndarray | None = None  # (N,) each robot's base (0..B−1); None: every robot on base 0

    @property
    def n_bases(self) -> int:
        return 1 if self.arm_base is None else int(np.max(self.arm_base)) + 1

    @property
    def bases(self) -> np.ndarray:
        """(N,) each robot's base."""
        return np.zeros(len(self.tool_mass), int) if self.arm_base is None else np.asarray(self.arm_base, int)


def build_feature_map(p: LawParameters, n: int, nj: int, nq: int, nv: int) -> tuple[np.ndarray, np.ndarray]:
    """G0, Gu (rows: :func:`output_blocks`, columns: :func:`feature_blocks`; ``p.K`` None: an external input);
    ``nj`` = ΣJ_k, the team's arm joints. One writer per term of the law, in this order (each writes its own rows):
    the input u (:func:`_input_map`), per robot the translational impedance, the orientation hold and the drift, the
    posture and the joints' friction, ξ_d's Euler step, the platform features, the edge values.

    The posture rows q̈_0 are written for every arm joint; for an arm of 6 joints (J square) they do not act: q̈* =
    J⁻¹ (ẍ* − c − J q̈_0) + q̈_0 = J⁻¹ (ẍ* − c), so its torques are those without a posture term (to round-off;
    tests/test_impedance.py)."""
    zb = feature_blocks(n, nq, nv, p.K is None, nj, p.n_bases)
    ob = output_blocks(n, nj, len(p.edges), p.n_bases)
    G0 = np.zeros((ob.size, zb.wrench.stop))
    Gu = np.zeros_like(G0)
    U = _input_map(p, zb, n)
    Gu[ob.u] = U
    for i in range(n):
        _write_translational_impedance(G0, Gu, p, U, zb, ob, i, n)
        _write_orientation_hold(G0, p, zb, ob, i)
        _write_drift(G0, zb, ob, i)
    _write_posture_and_friction(G0, p, zb, ob, nj)
    _write_next_xi_d(G0, Gu, p, U, zb, ob, n)
    _write_platform_features(G0, Gu, p, U, zb, ob, n)
    _write_edge_values(G0, p, zb, ob)
    return G0, Gu


_XYZ = np.arange(3)


def _grip_position(zb: Blocks, i: int) -> np.ndarray:
    """The columns of ξ_i inside H_i (column 3 of [R | p])."""
    return zb.H.start + 12 * i + 4 * _XYZ + 3


def _input_map(p: LawParameters, zb: Blocks, n: int) -> np.ndarray:
    """U (6N, features): u = U z — u = z's u_in for an external input, else u = −K (P z − x_e) with x_i =
    [ξ_d,i ; ξ_i ; ξ̇_i] gathered by P from z (the constant feature carries K x_e)."""
    if p.K is None:
        U = np.zeros((6 * n, zb.wrench.stop))
        U[np.arange(6 * n), zb.u_in.start + np.arange(6 * n)] = 1.0
        return U
    P = np.zeros((9 * n, zb.wrench.stop))
    for i in range(n):
        P[9 * i + _XYZ, zb.xi_d.start + 3 * i + _XYZ] = 1.0
        P[9 * i + 3 + _XYZ, _grip_position(zb, i)] = 1.0
        P[9 * i + 6 + _XYZ, zb.twist.start + 6 * i + _XYZ] = 1.0
    U = -p.K @ P
    U[:, zb.one.start] += p.K @ p.x_e
    return U


def _write_translational_impedance(G0: np.ndarray, Gu: np.ndarray, p: LawParameters, U: np.ndarray, zb: Blocks,
                                   ob: Blocks, i: int, n: int) -> None:
    """Robot i's commanded linear acceleration (eq. 1), into its ``b`` rows and its ``acc`` rows (the acceleration
    the next readings belong to): a_lin = M⁻¹ (f_d − f) + M⁻¹D (ξ̇_d − ξ̇) + M⁻¹K (ξ_d − ξ) [m/s²], with f = f* −
    f_motion/N and f* = W_f + (m_t + m_grip)(g − a) (what the sensor carries besides the object)."""
    m_inv, one, g = np.linalg.inv(p.M), zb.one.start, p.gravity
    w_f = zb.wrench.start + 6 * i + _XYZ  # measured force (without the tool's weight)
    carried = p.tool_mass[i] + p.grip_mass[i]
    acc = zb.acc.start + 3 * i + _XYZ
    for rows in (ob.b.start + 6 * i + _XYZ, ob.acc.start + 3 * i + _XYZ):
        Gu[rows] += m_inv @ U[6 * i + 3 + _XYZ] + (m_inv @ p.D) @ U[6 * i + _XYZ]
        G0[np.ix_(rows, w_f)] -= m_inv
        G0[rows, one] -= m_inv @ ((carried + p.payload_mass / n) * g)
        G0[np.ix_(rows, acc)] += m_inv * carried
        G0[np.ix_(rows, zb.twist.start + 6 * i + _XYZ)] -= m_inv @ p.D
        G0[np.ix_(rows, zb.xi_d.start + 3 * i + _XYZ)] += m_inv @ p.Kimp
        G0[np.ix_(rows, _grip_position(zb, i))] -= m_inv @ p.Kimp


def _write_orientation_hold(G0: np.ndarray, p: LawParameters, zb: Blocks, ob: Blocks, i: int) -> None:
    """Robot i's angular acceleration holding its home orientation relative to its base's yaw θ: α = −k_r ½
    vee(E − Eᵀ) − d_r ω + d_r θ̇ e_z [rad/s²], E = R (R_z(θ) R_0)ᵀ, F[a, b] = Σ_j R[a, j] R_0[b, j] (cH, sH: H_i
    times cos θ, sin θ of the same base's yaw)."""
    ang = ob.b.start + 6 * i + 3 + _XYZ
    for k in range(3):
        for a, b_, coef, factor in _PHI_TERMS[k]:
            base = {"1": zb.H, "c": zb.cH, "s": zb.sH}[factor].start + 12 * i + 4 * a
            G0[ang[k], base + _XYZ] -= 0.5 * p.rot_stiffness * coef * p.home_rotation[i][b_]
        G0[ang[k], zb.twist.start + 6 * i + 3 + k] -= p.rot_damping
    G0[ang[2], zb.v.start + int(p.yaw_v[i])] += p.rot_damping


def _write_drift(G0: np.ndarray, zb: Blocks, ob: Blocks, i: int) -> None:
    """− c: robot i's grip drift (J̇ v, stored [lin ; ang]) off its commanded acceleration."""
    lin = ob.b.start + 6 * i + _XYZ
    G0[lin, zb.drift.start + 6 * i + _XYZ] -= 1.0
    G0[lin + 3, zb.drift.start + 6 * i + 3 + _XYZ] -= 1.0


def _write_posture_and_friction(G0: np.ndarray, p: LawParameters, zb: Blocks, ob: Blocks, nj: int) -> None:
    """Per arm joint: the null-space posture q̈_0 = −k_n (q − q_home) − d_n q̇ [rad/s²] and the viscous friction
    torque it compensates, d_j q̇ [N·m]."""
    one = zb.one.start
    for k in range(nj):
        G0[ob.qdd0.start + k, zb.q.start + p.arm_q[k]] = -p.null_stiffness
        G0[ob.qdd0.start + k, zb.v.start + p.arm_v[k]] = -p.null_damping
        G0[ob.qdd0.start + k, one] = p.null_stiffness * p.q_home[k]
        G0[ob.friction.start + k, zb.v.start + p.arm_v[k]] = p.joint_damping[k]


def _write_next_xi_d(G0: np.ndarray, Gu: np.ndarray, p: LawParameters, U: np.ndarray, zb: Blocks, ob: Blocks,
                     n: int) -> None:
    """ξ_d⁺ = ξ_d + Δt ξ̇_d [m]: the controller's explicit Euler step, applied after the physics step."""
    for i in range(n):
        G0[ob.xi_d_next.start + 3 * i + _XYZ, zb.xi_d.start + 3 * i + _XYZ] = 1.0
        Gu[ob.xi_d_next.start + 3 * i + _XYZ] += p.dt * U[6 * i + _XYZ]


def _write_platform_features(G0: np.ndarray, Gu: np.ndarray, p: LawParameters, U: np.ndarray, zb: Blocks,
                             ob: Blocks, n: int) -> None:
    """The platform law's features, 8 per base b (rows ``platform[8b:8b + 8]``): the centroids of its own robots'
    ξ_d and ξ̇_d (x, y) [m, m/s] and the whole formation's heading vector h = Σ w_i ξ_d,i in complex form (h_x =
    Σ a x − b y, h_y = Σ b x + a y) with its rate ḣ from ξ̇_d (u's first part): the same rows for every base."""
    bases = p.bases
    w = p.heading_weights
    if w is None and len(p.edges):  # the first edge's direction
        w = compute_edge_heading_weights(n, tuple(p.edges[0]))
    xd = zb.xi_d.start
    for base in range(p.n_bases):
        op = ob.platform.start + 8 * base
        members = [i for i in range(n) if bases[i] == base]
        for i in members:
            G0[op + np.arange(2), xd + 3 * i + np.arange(2)] += 1.0 / len(members)
            Gu[op + 2 + np.arange(2)] += U[6 * i + np.arange(2)] / len(members)
        if w is None:
            continue
        # only nonzero weights are written, so that for two robots (w = −1, +1) G is exactly the edge difference
        for i in range(n):
            a, b = float(w[i, 0]), float(w[i, 1])
            for row, col, coef in ((0, 0, a), (0, 1, -b), (1, 0, b), (1, 1, a)):
                if coef != 0.0:
                    G0[op + 4 + row, xd + 3 * i + col] += coef
                    Gu[op + 6 + row] += coef * U[6 * i + col]


def _write_edge_values(G0: np.ndarray, p: LawParameters, zb: Blocks, ob: Blocks) -> None:
    """Per formation edge (i, j): f*_j − f*_i [N] (f* = W_f + (m_t + m_grip)(g − a)) and ξ_j − ξ_i [m], the per-step
    history the internal force along each edge is taken from (eqs. 6 and 8)."""
    one, g = zb.one.start, p.gravity
    for e, (i, j) in enumerate(p.edges):
        r = ob.edges.start + 6 * e
        mi, mj = p.tool_mass[i] + p.grip_mass[i], p.tool_mass[j] + p.grip_mass[j]
        for k in range(3):
            G0[r + k, zb.wrench.start + 6 * j + k] += 1.0
            G0[r + k, zb.wrench.start + 6 * i + k] -= 1.0
            G0[r + k, one] = (mj - mi) * g[k]
            G0[r + k, zb.acc.start + 3 * j + k] -= mj
            G0[r + k, zb.acc.start + 3 * i + k] += mi
            G0[r + 3 + k, _grip_position(zb, j)[k]] += 1.0
            G0[r + 3 + k, _grip_position(zb, i)[k]] -= 1.0


def build_wrench_map(sensor_offset: np.ndarray, sensor_rotation: np.ndarray) -> np.ndarray:
    """(N, 6, 6): a sensor reading [f ; m] (sensor frame) ↦ [R_es f ; R_es m'] in the grip frame, m' = m + s × f.

    ``sensor_offset`` (N, 3): s = p_sensor − p_grip in the sensor frame [m], so that m' is the moment about the grip
    point; ``sensor_rotation`` (N, 3, 3): R_es, the sensor frame in the grip frame. Rotating the result by the grip
    frame's orientation gives W in the world frame.
    """
    n = len(sensor_offset)
    T = np.zeros((n, 6, 6))
    for i in range(n):
        s = np.asarray(sensor_offset[i], float)
        r = np.asarray(sensor_rotation[i], float)
        skew = np.array([[0.0, -s[2], s[1]], [s[2], 0.0, -s[0]], [-s[1], s[0], 0.0]])
        z = np.zeros((3, 3))
        T[i] = np.block([[r, z], [z, r]]) @ np.block([[np.eye(3), z], [skew, np.eye(3)]])
    return T
