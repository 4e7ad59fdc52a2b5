"""The compiled (numba) part of one impedance step, on one named workspace (a numba structref, :class:`StepArrays`).

:meth:`sim.impedance.ImpedanceLayer.step` is three Pinocchio calls (``forwardKinematics``, ``computeJointJacobians``,
``rnea``) between three compiled calls, each taking one argument, the step's :class:`StepArrays`:

- :func:`sense`: gather Pinocchio's q, v from MuJoCo's qpos, qvel (when bound), and the bases' acceleration
  q̈_p = (v_p − v_p,prev)/Δt (3 dofs per base) into the two acceleration vectors [q̈_p, 0] and [q̈_p, q̈*];
- :func:`linear_middle`: from the joint quantities Pinocchio computed (``data.oMi``, ``data.v``, ``data.a``,
  ``data.J``: read through live views) the grip frames' placements H_i = oMi · placement, their Jacobians
  (LOCAL_WORLD_ALIGNED: J_lin = J_lin,world − p × J_ang) and classical drift accelerations, in the same order of
  operations as Pinocchio's ``getFrameJacobian`` and ``getFrameClassicalAcceleration`` (the same bits: tested); then
  the twists J v, the wrenches W_i = diag(R_i, R_i) T_i s_i, [cos θ_b H_i ; sin θ_b H_i] (θ_b the yaw of robot i's
  base), out = G z over G's nonzeros (CSR),
  b − J q̈_0, the Cholesky factor of J Jᵀ and the solve, Jᵀ W and q̈* = q̈_0 + Jᵀ y. J is block-diagonal on the
  arm joints (each grip point moves with its own arm), so J Jᵀ is factored block by block (N 6 × 6 blocks instead
  of one 6N × 6N): the terms left out are exact zeros, so the numbers are those of the full product;
- :func:`torque_tail`: τ = (Jᵀ W + τ_rnea,arm) + d_j q̇, the clip test and the clipping with its counts; then
  :func:`finish_step`, what a loop bound of the rest of its step (:meth:`sim.impedance.ImpedanceLayer.bind_history`,
  ``bind_platform``, ``defer_advance``): the per-step history row, the platform law's command, and ξ_d⁺ marked for
  the next :func:`sense` to apply (the controller's Euler step) — three calls from Python fewer per step.

:func:`check_run` is the loop's checks (every 10 steps) on the same workspace; :func:`sum_grip_forces` the last
step of the record's true grip forces (:meth:`sim.scene.Scene.read_grip_forces_true`).

The workspace holds arrays by name (:data:`FIELDS`); the sizes and the block starts of z and out are one int64
array, ``dims``, whose entries are named by the ``D_*`` constants (``dims[D_N]`` is N), and the flags and counts
another, ``state`` (``STATE_*``). Few fields keep numba's compile time short (a structref's constructor and every
kernel that takes it are compiled per field). The loop calls each kernel's compiled entry point directly
(:func:`entry_point`: numba's dispatcher would type every argument at every call); all arrays are bound once, by
name, in :func:`new_step_arrays`. Every kernel is cached on disk (``cache=True``) and has one signature for every
team size, so a process compiles or loads them once (:func:`warm_up`). Timings: docs/speed.md.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numba.core import types
from numba.experimental import structref

from sim.entry import entry_point  # noqa: F401 (kernels.entry_point: where the loop's modules take it from)
from sim.platform import follow

MINDIAG = 1e-12  # a pivot of J Jᵀ below it: rank lost (MuJoCo's mju_cholFactor's test)
MIN_SINGULAR_VALUE = 0.01
"""The near-singularity stop: an arm whose grip-point Jacobian J (6 × J_k on its own joints, LOCAL_WORLD_ALIGNED:
linear rows [m/rad], angular rows [rad/rad]) has its smallest singular value σ_min(J) = √λ_min(J Jᵀ) below this
stops the run (:class:`sim.impedance.SingularArmError`, stop reason ``singular_arm``). Near a singularity J⁺ grows
like 1/σ_min: at 0.01 a 1 m/s² task acceleration asks ~100 rad/s² of the joints. The built-ins' arms keep
σ_min ≥ 0.12 while the formation moves ±0.15 m / ±22.5° on the platform (tests/test_models.py).

It applies to arms of at most 6 joints (J square: no null space, no posture term to lead them away). A
redundant arm's run ends at a joint limit, the tracking bound or a lost rank instead (why not this stop too:
docs/scenarios.md, on sweeps/robustness.toml's published results)."""

_F1 = types.float64[::1]
_I1 = types.int64[::1]
_F2 = types.float64[:, ::1]
_I2 = types.int64[:, ::1]
_F3 = types.float64[:, :, ::1]
_FA2 = types.Array(types.float64, 2, "A")
_RA2 = types.Array(types.float64, 2, "A", readonly=True)  # Pinocchio's joint data, read only
_FA1 = types.Array(types.float64, 1, "A")
_FF2 = types.Array(types.float64, 2, "F")

#: the workspace's fields: name → numba type (one concrete type, so one signature per kernel for every team size)
FIELDS = {
    # Pinocchio's data, live views: oMi (njoints, 12) [rotation column-major | translation], v and a (njoints, 6)
    # [linear | angular], J (6, nv) (world frame), tau (nv,)
    "pin_oMi": _RA2, "pin_v": _RA2, "pin_a": _RA2, "pin_J": _FF2, "pin_tau": _F1,
    # MuJoCo's state when bound (else empty): qpos, qvel and the maps to Pinocchio's q, v
    "qpos": _F1, "qvel": _F1, "q_map": _I1, "v_map": _I1,
    # the grips: (N, 5) [parent joint, first arm column, end arm column, column offset, base yaw] (GRIP_*: each arm's
    # entries of the flat arm arrays are [lo, hi), its joint c's column in v is offset + c; the z index of its base's
    # yaw q), the constant placement in the parent joint (N, 4, 3) [R_f ; p_f], the joints moving each grip (their
    # columns in v, padded with −1), the bases' dofs in v (3B,) [x, y, yaw per base]
    "grips": _I2, "frame": _F3, "support": _I2, "plat_v": _I1,
    # the linear map: G's CSR (row pointers, column indices, values), the sensor map T_i (N, 6, 6)
    "g_ptr": _I1, "g_col": _I1, "g_val": _F1, "wrench_map": _F3,
    # buffers: z and out (sim.impedance.control_map's blocks; z's scratch blocks hold Jᵀ W and the previous platform
    # velocity), the grip Jacobians (6N, nv), J Jᵀ's blocks (N, 6, 6), the two acceleration vectors (2, nv)
    # [for forwardKinematics ; for rnea], the wrist readings (N, 6) and the torque output (N·J,) the caller passes
    "z": _F1, "out": _F1, "j_rows": _F2, "jjt": _F3, "acc": _F2, "sens": _FA2, "tau_out": _FA1,
    # the torque limits (2, N·J) [τ_max ; 1/τ_max]; flags and counts (STATE_*); sizes and block starts (D_*); 1/Δt
    "limits": _F2, "state": _I1, "dims": _I1, "inv_dt": types.float64,
    # the loop's per-step history, written by torque_tail when bound (:func:`bind_history`): the current chunk of
    # the edge values (rows, 6E) and of the bar's axial spring force (rows,), and MuJoCo's qfrc_passive it reads
    "hist": _F2, "hist_true": _F1, "qfrc": _F1,
    # the platform law run by torque_tail when bound (:func:`bind_platform`): the bases' poses (x, y, yaw) (3B,),
    # gathered from z's q, the desired formation's features (out's block), the law's parameters and state, the
    # velocity commands (3B,)
    "plat_pose": _F1, "plat_features": _F1, "plat_law": _F1, "plat_cmd": _F1,
}
# the entries of the ``state`` array; the last six: the history is bound (1/0), the next row in its chunk, the
# rows written in all; the platform law is bound (1/0); ξ_d⁺ is applied by the next sense instead of by advance
# (1/0), and is pending now (1/0)
(STATE_FIRST, STATE_HAS_PREV, STATE_KNOWS_PLATFORM, STATE_BOUND, STATE_CLIP_COUNT, STATE_CLIP_STEPS, STATE_KINEMATICS,
 STATE_SINGULAR_ARM, STATE_HISTORY, STATE_HIST_ROW, STATE_HIST_WRITTEN, STATE_PLATFORM, STATE_DEFER_ADVANCE,
 STATE_ADVANCE_PENDING) = range(14)
STATE_SIZE = 14
# what linear_middle returns: solved; J Jᵀ lost rank (a Cholesky pivot < MINDIAG); an arm's σ_min(J) <
# MIN_SINGULAR_VALUE (which arm: state[STATE_SINGULAR_ARM])
MIDDLE_OK, MIDDLE_RANK_LOST, MIDDLE_NEAR_SINGULAR = range(3)
# the columns of ``grips``
GRIP_JOINT, GRIP_ARM_LO, GRIP_ARM_HI, GRIP_C0, GRIP_YAW = range(5)
GRIP_COLUMNS = 5
# the entries of ``dims``: N, nv, the starts of z's blocks (sim.impedance.control_map.feature_blocks) and of out's
# (output_blocks); then the edge values in out (start, 6E), the bar's axial dof in qfrc_passive (−1: none), ξ_d⁺ and
# a in out (start, length: they go to z's ξ_d and acc, adjacent likewise)
(D_N, D_NV, D_Z_XI_D, D_Z_H, D_Z_TWIST, D_Z_CH, D_Z_SH, D_Z_DRIFT, D_Z_Q, D_Z_V, D_Z_WRENCH, D_Z_RHS, D_Z_JT_W,
 D_Z_V_PREV, D_O_B, D_O_QDD0, D_O_FRICTION, D_O_EDGES, D_N_EDGE_VALUES, D_AXIAL_DOF, D_O_NEXT, D_NEXT_LEN) = range(22)
DIMS_SIZE = 22
# what check_run returns (index into CHECKS)
CHECK_OK, CHECK_NON_FINITE, CHECK_WARNING, CHECK_JOINT_LIMIT, CHECK_TRACKING, CHECK_SETTLED = range(6)
CHECKS = (None, "non_finite", "mujoco_warning", "joint_limit", "tracking_error", "settled")
# the entries of check_run's ``limits``: max |ξ − ξ_d|², settle tolerance², settle speed², settle (1/0)
LIM_TRACKING_SQ, LIM_SETTLE_SQ, LIM_SPEED_SQ, LIM_SETTLE = range(4)


@structref.register
class StepArraysType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(t)) for name, t in fields)


class StepArrays(structref.StructRefProxy):
    """The named arrays of one impedance step (the fields of :data:`FIELDS`), as the kernels see them."""


structref.define_boxing(StepArraysType, StepArrays)
STEP_ARRAYS = StepArraysType(list(FIELDS.items()))


@numba.njit(cache=True)
def _new_step_arrays(pin_oMi, pin_v, pin_a, pin_J, pin_tau, qpos, qvel, q_map, v_map, grips, frame, support, plat_v,
                     g_ptr, g_col, g_val, wrench_map, z, out, j_rows, jjt, acc, sens, tau_out, limits, state, dims,
                     inv_dt, hist, hist_true, qfrc, plat_pose, plat_features, plat_law, plat_cmd):
    s = structref.new(STEP_ARRAYS)
    s.pin_oMi, s.pin_v, s.pin_a, s.pin_J, s.pin_tau = pin_oMi, pin_v, pin_a, pin_J, pin_tau
    s.qpos, s.qvel, s.q_map, s.v_map = qpos, qvel, q_map, v_map
    s.grips, s.frame, s.support, s.plat_v = grips, frame, support, plat_v
    s.g_ptr, s.g_col, s.g_val, s.wrench_map = g_ptr, g_col, g_val, wrench_map
    s.z, s.out, s.j_rows, s.jjt, s.acc, s.sens, s.tau_out = z, out, j_rows, jjt, acc, sens, tau_out
    s.limits, s.state, s.dims, s.inv_dt = limits, state, dims, inv_dt
    s.hist, s.hist_true, s.qfrc = hist, hist_true, qfrc
    s.plat_pose, s.plat_features, s.plat_law, s.plat_cmd = plat_pose, plat_features, plat_law, plat_cmd
    return s


def new_step_arrays(**fields) -> StepArrays:
    """A :class:`StepArrays` from its fields by name (every field of :data:`FIELDS`; a missing or unknown name
    raises TypeError; ``dims`` and ``state`` must have DIMS_SIZE and STATE_SIZE entries)."""
    missing, unknown = set(FIELDS) - set(fields), set(fields) - set(FIELDS)
    if missing or unknown:
        raise TypeError(f"new_step_arrays needs exactly the fields of kernels.FIELDS; missing {sorted(missing)}, "
                        f"unknown {sorted(unknown)}")
    for name, size in (("dims", DIMS_SIZE), ("state", STATE_SIZE)):
        if np.shape(fields[name]) != (size,):
            raise TypeError(f"new_step_arrays: {name} must have shape ({size},); received {np.shape(fields[name])}")
    return _new_step_arrays(**fields)


def make_dims(**entries: int) -> np.ndarray:
    """The ``dims`` array from its entries by name, lower case without ``D_`` (``n=2, nv=20, ...``; every entry)."""
    names = {name[2:].lower(): value for name, value in globals().items() if name.startswith("D_")}
    missing, unknown = set(names) - set(entries), set(entries) - set(names)
    if missing or unknown:
        raise TypeError(f"make_dims needs every D_* entry; missing {sorted(missing)}, unknown {sorted(unknown)}")
    dims = np.zeros(DIMS_SIZE, np.int64)
    for name, value in entries.items():
        dims[names[name]] = int(value)
    return dims


@numba.njit(cache=True)
def bind_io(s, sens, tau_out):
    """Point the workspace at the wrist readings (N, 6) and the torque output (N·J,) the caller passes."""
    s.sens = sens
    s.tau_out = tau_out


@numba.njit(cache=True)
def bind_state(s, qpos, qvel, q_map, v_map):
    """Let :func:`sense` gather Pinocchio's q = qpos[q_map], v = qvel[v_map] from MuJoCo's state itself."""
    s.qpos = qpos
    s.qvel = qvel
    s.q_map = q_map
    s.v_map = v_map
    s.state[STATE_BOUND] = 1


@numba.njit(cache=True)
def bind_history(s, hist, hist_true, qfrc):
    """From now on :func:`torque_tail` writes each step's edge values (out's block) into row ``state[STATE_HIST_ROW]``
    of ``hist`` (rows, 6E) and, with a bar, −(its axial spring force) ``qfrc[dims[D_AXIAL_DOF]]`` into ``hist_true``;
    a new chunk starts at row 0 (the rows written so far are counted on)."""
    s.hist = hist
    s.hist_true = hist_true
    s.qfrc = qfrc
    s.state[STATE_HIST_ROW] = 0
    s.state[STATE_HISTORY] = 1


@numba.njit(cache=True)
def bind_platform(s, law, cmd):
    """From now on :func:`torque_tail` ends with the platform law (:func:`sim.platform.follow`) from the bases'
    poses in z's q (``plat_v``: q and v indices coincide, 1-dof joints), the features in out and ``law`` into
    ``cmd`` (3B,)."""
    s.plat_law = law
    s.plat_cmd = cmd
    s.state[STATE_PLATFORM] = 1


# --- Eigen's order of operations for fixed 3 × 3 products, as Pinocchio 4.1 runs them (checked bit for bit) ------


@numba.njit
def _rot(m, x0, x1, x2):
    """R x for R stored column-major in ``m`` (R[r, c] = m[3c + r]): rows 0, 1 summed left to right, row 2 as
    r0 x0 + (r1 x1 + r2 x2) (Eigen's packet of two rows and its scalar tail)."""
    return ((m[0] * x0 + m[3] * x1) + m[6] * x2,
            (m[1] * x0 + m[4] * x1) + m[7] * x2,
            m[2] * x0 + (m[5] * x1 + m[8] * x2))


@numba.njit(cache=True)
def sense(s):
    """Gather q, v (when bound) and put the bases' acceleration q̈_p = (v_p − v_p,prev)/Δt (each dof of ``plat_v``)
    into both acceleration vectors (zero at the first call, and always when the platform's motion is taken as
    unknown). First, when the last step's advance was deferred (``STATE_DEFER_ADVANCE``), it: ξ_d ← ξ_d⁺, acc ← a
    (out → z)."""
    z, st, dims, acc = s.z, s.state, s.dims, s.acc
    if st[STATE_ADVANCE_PENDING]:  # the last step's ξ_d⁺ and a (ImpedanceLayer.advance, deferred to here)
        out, z_xi_d, o_next = s.out, dims[D_Z_XI_D], dims[D_O_NEXT]
        for c in range(dims[D_NEXT_LEN]):
            z[z_xi_d + c] = out[o_next + c]
        st[STATE_ADVANCE_PENDING] = 0
    z_v = dims[D_Z_V]
    if st[STATE_BOUND]:
        qpos, qvel, q_map, v_map, z_q = s.qpos, s.qvel, s.q_map, s.v_map, dims[D_Z_Q]
        for k in range(q_map.shape[0]):
            z[z_q + k] = qpos[q_map[k]]
        for k in range(v_map.shape[0]):
            z[z_v + k] = qvel[v_map[k]]
    plat, prev, inv = s.plat_v, dims[D_Z_V_PREV], s.inv_dt
    has_prev, knows = st[STATE_HAS_PREV], st[STATE_KNOWS_PLATFORM]
    for k in range(plat.shape[0]):
        i = plat[k]
        v = z[z_v + i]
        p = z[prev + k] if has_prev else v
        if knows:
            z[prev + k] = v
        acc[0, i] = acc[1, i] = (v - p) * inv
    if knows:
        st[STATE_HAS_PREV] = 1


@numba.njit
def _grip_kinematics(s):
    """H_i, the grip Jacobians (rows of ``j_rows``) and drift accelerations from Pinocchio's joint quantities."""
    z, om, pv, pa, jw, j_rows, grips, support, frame = s.z, s.pin_oMi, s.pin_v, s.pin_a, s.pin_J, s.j_rows, \
        s.grips, s.support, s.frame
    dims = s.dims
    z_h, z_drift = dims[D_Z_H], dims[D_Z_DRIFT]
    for i in range(dims[D_N]):
        jnt = grips[i, GRIP_JOINT]
        m = om[jnt]
        f = frame[i]  # rows 0–2: R_f, row 3: p_f
        h = z_h + 12 * i
        # oMf = oMi · placement: R = R_i R_f (column by column), p = p_i + R_i p_f
        for c in range(3):
            r0, r1, r2 = _rot(m, f[0, c], f[1, c], f[2, c])
            z[h + c], z[h + 4 + c], z[h + 8 + c] = r0, r1, r2
        t0, t1, t2 = _rot(m, f[3, 0], f[3, 1], f[3, 2])
        px, py, pz = m[9] + t0, m[10] + t1, m[11] + t2
        z[h + 3], z[h + 7], z[h + 11] = px, py, pz
        # J (LOCAL_WORLD_ALIGNED): per joint column, linear − p × angular
        row = 6 * i
        for k in range(support.shape[1]):
            col = support[i, k]
            if col < 0:
                break
            ax, ay, az = jw[3, col], jw[4, col], jw[5, col]
            j_rows[row, col] = jw[0, col] - (py * az - pz * ay)
            j_rows[row + 1, col] = jw[1, col] - (pz * ax - px * az)
            j_rows[row + 2, col] = jw[2, col] - (px * ay - py * ax)
            j_rows[row + 3, col] = ax
            j_rows[row + 4, col] = ay
            j_rows[row + 5, col] = az
        # classical acceleration: a_lin + ω × v of the frame, with (v, ω) = R_i (v_j + ω_j × p_f, ω_j), likewise a
        vj, aj = pv[jnt], pa[jnt]
        q0, q1, q2 = f[3, 0], f[3, 1], f[3, 2]
        t0 = vj[4] * q2 - vj[5] * q1
        t1 = vj[5] * q0 - vj[3] * q2
        t2 = vj[3] * q1 - vj[4] * q0
        vl0, vl1, vl2 = _rot(m, vj[0] + t0, vj[1] + t1, vj[2] + t2)
        va0, va1, va2 = _rot(m, vj[3], vj[4], vj[5])
        t0 = aj[4] * q2 - aj[5] * q1
        t1 = aj[5] * q0 - aj[3] * q2
        t2 = aj[3] * q1 - aj[4] * q0
        al0, al1, al2 = _rot(m, aj[0] + t0, aj[1] + t1, aj[2] + t2)
        d = z_drift + 6 * i
        z[d] = al0 + (va1 * vl2 - va2 * vl1)
        z[d + 1] = al1 + (va2 * vl0 - va0 * vl2)
        z[d + 2] = al2 + (va0 * vl1 - va1 * vl0)
        z[d + 3], z[d + 4], z[d + 5] = _rot(m, aj[3], aj[4], aj[5])


@numba.njit(cache=True)
def grip_kinematics(s):
    """The grips' placements, Jacobians, drift accelerations and twists J v (and ξ_d = ξ at the first step): what a
    team controller reads before it writes an external u; :func:`linear_middle` then goes on from them."""
    _grip_kinematics(s)
    z, j_rows, dims, st = s.z, s.j_rows, s.dims, s.state
    n, z_h, z_v, z_twist = dims[D_N], dims[D_Z_H], dims[D_Z_V], dims[D_Z_TWIST]
    if st[STATE_FIRST]:  # ξ_d starts at ξ (Assumption 2)
        z_xi_d = dims[D_Z_XI_D]
        for i in range(n):
            for a in range(3):
                z[z_xi_d + 3 * i + a] = z[z_h + 12 * i + 4 * a + 3]
        st[STATE_FIRST] = 0
    support = s.support
    for i in range(n):  # twist = J v over the columns moving grip i (the others' entries of J are exact zeros; the
        for r in range(6 * i, 6 * i + 6):  # same terms in the same order: the same sums, also with several bases)
            acc = 0.0
            for k in range(support.shape[1]):
                c = support[i, k]
                if c < 0:
                    break
                acc += j_rows[r, c] * z[z_v + c]
            z[z_twist + r] = acc
    st[STATE_KINEMATICS] = 1


@numba.njit
def _trace_of_inverse(blk):
    """tr((L Lᵀ)⁻¹) = ‖L⁻¹‖_F² for the 6 × 6 lower-triangular Cholesky factor L in ``blk`` (column by column of L⁻¹,
    forward substitution). Column c's entries x_r (r > c) are kept in ``blk``'s strict upper triangle, row c (which
    nothing else reads: the factor and the solves use the lower one; every step refills it), x_c in a local: no
    allocation per step."""
    total = 0.0
    for c in range(6):
        xc = 1.0 / blk[c, c]
        total += xc * xc
        for r in range(c + 1, 6):
            acc = 0.0 - blk[r, c] * xc
            for k in range(c + 1, r):
                acc -= blk[r, k] * blk[c, k]
            x = acc / blk[r, r]
            blk[c, r] = x
            total += x * x
    return total


@numba.njit
def _smallest_eigenvalue(blk):
    """λ_min of A = L Lᵀ (L: the lower triangle of ``blk``), by cyclic Jacobi rotations on a copy (6 × 6)."""
    a = np.zeros((6, 6))
    for r in range(6):
        for c in range(r + 1):
            acc = 0.0
            for k in range(c + 1):
                acc += blk[r, k] * blk[c, k]
            a[r, c] = acc
            a[c, r] = acc
    for _ in range(50):
        off = 0.0
        for p in range(6):
            for q in range(p + 1, 6):
                off += a[p, q] * a[p, q]
        if off < 1e-30:
            break
        for p in range(6):
            for q in range(p + 1, 6):
                if a[p, q] == 0.0:
                    continue
                theta = (a[q, q] - a[p, p]) / (2.0 * a[p, q])
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + math.sqrt(theta * theta + 1.0))
                c = 1.0 / math.sqrt(t * t + 1.0)
                sn = t * c
                for k in range(6):  # A ← Gᵀ A G
                    akp, akq = a[k, p], a[k, q]
                    a[k, p] = c * akp - sn * akq
                    a[k, q] = sn * akp + c * akq
                for k in range(6):
                    apk, aqk = a[p, k], a[q, k]
                    a[p, k] = c * apk - sn * aqk
                    a[q, k] = sn * apk + c * aqk
    low = a[0, 0]
    for k in range(1, 6):
        low = min(low, a[k, k])
    return low


@numba.njit(cache=True)
def linear_middle(s):
    """Everything between Pinocchio's kinematics and its rnea (module docstring); returns MIDDLE_OK, or
    MIDDLE_RANK_LOST if J Jᵀ lost rank, or MIDDLE_NEAR_SINGULAR (arm in ``state[STATE_SINGULAR_ARM]``) if an arm's
    σ_min(J)² = λ_min(J Jᵀ) < MIN_SINGULAR_VALUE²: tested every step from its Cholesky factor, first by the bound
    1/tr((J Jᵀ)⁻¹) ≤ λ_min (cheap; far from a singularity it decides), else by λ_min itself (Jacobi)."""
    if not s.state[STATE_KINEMATICS]:
        grip_kinematics(s)
    s.state[STATE_KINEMATICS] = 0
    z, out, j_rows, jjt, a_id, sens, wmap, grips = s.z, s.out, s.j_rows, s.jjt, s.acc[1], s.sens, s.wrench_map, \
        s.grips
    dims = s.dims
    n, z_h, z_wrench, z_rhs, z_jt_w = dims[D_N], dims[D_Z_H], dims[D_Z_WRENCH], dims[D_Z_RHS], dims[D_Z_JT_W]
    o_b, o_qdd0 = dims[D_O_B], dims[D_O_QDD0]
    for i in range(n):  # W_i: the reading moved to the grip point (T_i), then turned into the world by R_i
        h = z_h + 12 * i
        w = z_wrench + 6 * i
        for a in range(3):  # zero first: the sums below add into them
            z[w + a] = 0.0
            z[w + 3 + a] = 0.0
        for r in range(3):
            fr = 0.0
            mr = 0.0
            for c in range(6):
                fr += wmap[i, r, c] * sens[i, c]
                mr += wmap[i, 3 + r, c] * sens[i, c]
            for a in range(3):  # f += R[a, r] loc[r], r = 0, 1, 2 in this order (the records' bits depend on it)
                rab = z[h + 4 * a + r]
                z[w + a] += rab * fr
                z[w + 3 + a] += rab * mr
    z_ch, z_sh = dims[D_Z_CH], dims[D_Z_SH]
    for i in range(n):  # H_i times cos, sin of its base's yaw
        yaw = z[grips[i, GRIP_YAW]]
        cy, sy = math.cos(yaw), math.sin(yaw)
        for k in range(12 * i, 12 * i + 12):
            z[z_ch + k] = z[z_h + k] * cy
            z[z_sh + k] = z[z_h + k] * sy
    g_ptr, g_col, g_val = s.g_ptr, s.g_col, s.g_val
    for r in range(out.shape[0]):  # out = G z
        acc = 0.0
        for p in range(g_ptr[r], g_ptr[r + 1]):
            acc += g_val[p] * z[g_col[p]]
        out[r] = acc
    for i in range(n):  # per arm (J is block-diagonal on the arm joints): rhs = b − J q̈_0, L Lᵀ = J Jᵀ, solve
        lo, hi, c0 = grips[i, GRIP_ARM_LO], grips[i, GRIP_ARM_HI], grips[i, GRIP_C0]
        blk = jjt[i]
        r0 = 6 * i
        for r in range(6):
            acc = 0.0
            for c in range(lo, hi):
                acc += j_rows[r0 + r, c0 + c] * out[o_qdd0 + c]
            z[z_rhs + r0 + r] = out[o_b + r0 + r] - acc
            for t in range(r + 1):
                acc = 0.0
                for c in range(lo, hi):
                    acc += j_rows[r0 + r, c0 + c] * j_rows[r0 + t, c0 + c]
                blk[r, t] = acc
        for j in range(6):
            d = blk[j, j]
            for k in range(j):
                d -= blk[j, k] * blk[j, k]
            if d < MINDIAG:
                return MIDDLE_RANK_LOST
            d = math.sqrt(d)
            blk[j, j] = d
            for r in range(j + 1, 6):
                acc = blk[r, j]
                for k in range(j):
                    acc -= blk[r, k] * blk[j, k]
                blk[r, j] = acc / d
        floor = MIN_SINGULAR_VALUE * MIN_SINGULAR_VALUE
        if hi - lo <= 6 and _trace_of_inverse(blk) * floor > 1.0 and _smallest_eigenvalue(blk) < floor:
            # (a non-redundant arm only: see MIN_SINGULAR_VALUE)
            s.state[STATE_SINGULAR_ARM] = i
            return MIDDLE_NEAR_SINGULAR
        y = z_rhs + r0
        for r in range(6):
            acc = z[y + r]
            for k in range(r):
                acc -= blk[r, k] * z[y + k]
            z[y + r] = acc / blk[r, r]
        for r in range(5, -1, -1):
            acc = z[y + r]
            for k in range(r + 1, 6):
                acc -= blk[k, r] * z[y + k]
            z[y + r] = acc / blk[r, r]
        for c in range(lo, hi):  # Jᵀ W and q̈* = q̈_0 + Jᵀ y
            aw = 0.0
            ay = 0.0
            for r in range(r0, r0 + 6):
                jv = j_rows[r, c0 + c]
                aw += jv * z[z_wrench + r]
                ay += jv * z[z_rhs + r]
            z[z_jt_w + c] = aw
            a_id[c0 + c] = ay + out[o_qdd0 + c]
    return MIDDLE_OK


@numba.njit(cache=True)
def torque_tail(s):
    """τ = (Jᵀ W + τ_rnea,arm) + d_j q̇ into the torque output, clipped to ±τ_max; returns how many were clipped.
    Then what is bound of the rest of the step (:func:`finish_step`)."""
    tau, lim, inv_lim, z, out, pin_tau, dims = s.tau_out, s.limits[0], s.limits[1], s.z, s.out, s.pin_tau, s.dims
    z_jt_w, o_friction, grips = dims[D_Z_JT_W], dims[D_O_FRICTION], s.grips
    total = 0.0
    for a in range(grips.shape[0]):  # arm by arm: its joints' columns in v are offset + i
        c0 = grips[a, GRIP_C0]
        for i in range(grips[a, GRIP_ARM_LO], grips[a, GRIP_ARM_HI]):
            t = (z[z_jt_w + i] + pin_tau[c0 + i]) + out[o_friction + i]
            tau[i] = t
            r = t * inv_lim[i]
            total += r * r
    clipped = 0
    if total >= 1.0:  # else Σ (τ_i/τ_max,i)² < 1: every |τ_i| < τ_max,i (the common case)
        for i in range(tau.shape[0]):
            t = tau[i]
            if t > lim[i]:
                tau[i] = lim[i]
                clipped += 1
            elif t < -lim[i]:
                tau[i] = -lim[i]
                clipped += 1
            elif t != t:  # NaN: left as it is (the checks stop the run), counted as np.clip's comparison would
                clipped += 1
        if clipped:
            s.state[STATE_CLIP_COUNT] += clipped
            s.state[STATE_CLIP_STEPS] += 1
    finish_step(s)
    return clipped


@numba.njit
def finish_step(s):
    """The rest of the loop's step that reads only this step's results, where bound (one compiled call instead of
    three from Python): the history row (the edge values, the bar's spring force: what the loop's per-step record
    kept), the platform law's command, and ξ_d⁺ marked for the next :func:`sense` (a deferred advance)."""
    st, dims = s.state, s.dims
    if st[STATE_HISTORY]:
        row, hist = st[STATE_HIST_ROW], s.hist
        if row < hist.shape[0]:  # (the caller keeps room: Record's make_room; a full chunk writes nothing)
            out, o = s.out, dims[D_O_EDGES]
            for c in range(dims[D_N_EDGE_VALUES]):
                hist[row, c] = out[o + c]
            if dims[D_AXIAL_DOF] >= 0:
                s.hist_true[row] = s.qfrc[dims[D_AXIAL_DOF]]
            st[STATE_HIST_ROW] = row + 1
            st[STATE_HIST_WRITTEN] += 1
    if st[STATE_PLATFORM]:  # the bases' poses from z's q (what the platform stage reads), then the law
        pose, plat, z, z_q = s.plat_pose, s.plat_v, s.z, dims[D_Z_Q]
        for k in range(plat.shape[0]):
            pose[k] = z[z_q + plat[k]]
        follow(pose, s.plat_features, s.plat_law, s.plat_cmd)
    if st[STATE_DEFER_ADVANCE]:
        st[STATE_ADVANCE_PENDING] = 1


@numba.njit
def _norm_sq(x0, x1, x2):
    """x0² + x1² + x2² in numpy's order for ``einsum("ik,ik->i", e, e)`` over 3 (two accumulators: (x0² + x2²) +
    x1²; checked), so that a check decides, to the bit, as that einsum of the same errors does."""
    return (x0 * x0 + x2 * x2) + x1 * x1


@numba.njit(cache=True)
def check_run(s, warnings, q_arm_idx, mid, inv_half, goal, limits, k):
    """The loop's checks at step ``k`` (a ``CHECK_*`` code, in this order): a NaN/Inf in out = G z (which carries
    any of the state or the readings), MuJoCo's ``warnings`` counters, an arm joint at its range (|q − mid| ·
    ``inv_half`` ≥ 1, q = z's q[``q_arm_idx``]), a robot farther than the tracking limit from ξ_d; else, for k > 0
    when settling is asked for, settled when every robot is within the tolerance of its ``goal`` (N, 3) and slower
    than the speed (``limits``: LIM_*, squared)."""
    z, out, dims = s.z, s.out, s.dims
    total = 0.0
    for r in range(out.shape[0]):
        total += out[r]
    if not math.isfinite(total):
        return CHECK_NON_FINITE
    for w in range(warnings.shape[0]):
        if warnings[w]:
            return CHECK_WARNING
    z_q = dims[D_Z_Q]
    for j in range(q_arm_idx.shape[0]):
        if abs(z[z_q + q_arm_idx[j]] - mid[j]) * inv_half[j] >= 1.0:
            return CHECK_JOINT_LIMIT
    n, z_h, z_xi_d, z_twist = dims[D_N], dims[D_Z_H], dims[D_Z_XI_D], dims[D_Z_TWIST]
    worst = -math.inf
    for i in range(n):
        h, x = z_h + 12 * i + 3, z_xi_d + 3 * i
        e0, e1, e2 = z[h] - z[x], z[h + 4] - z[x + 1], z[h + 8] - z[x + 2]
        worst = max(worst, _norm_sq(e0, e1, e2))
    if worst > limits[LIM_TRACKING_SQ]:
        return CHECK_TRACKING
    if limits[LIM_SETTLE] and k:
        far = -math.inf
        fast = -math.inf
        for i in range(n):
            h, t = z_h + 12 * i + 3, z_twist + 6 * i
            g0, g1, g2 = z[h] - goal[i, 0], z[h + 4] - goal[i, 1], z[h + 8] - goal[i, 2]
            far = max(far, _norm_sq(g0, g1, g2))
            fast = max(fast, _norm_sq(z[t], z[t + 1], z[t + 2]))
        if far <= limits[LIM_SETTLE_SQ] and fast <= limits[LIM_SPEED_SQ]:
            return CHECK_SETTLED
    return CHECK_OK


@numba.njit(cache=True)
def sum_grip_forces(eq_to_arm, efc_force, cfrc_int, body, out):
    """out[i] = b_i + Σ_k A_ik F_k (N, 3): F_k the k-th connect's force (``efc_force``'s first 3·neq rows), A =
    ``eq_to_arm`` (N, neq) 0/1, b_0 = ``cfrc_int[body, 3:]`` and b_i = 0 for the others. With at most two ones per
    row of A (the caller checks) every order of the sum gives the same bits, those of numpy's A @ F."""
    for i in range(out.shape[0]):
        for j in range(3):
            acc = 0.0
            for k in range(eq_to_arm.shape[1]):
                acc += eq_to_arm[i, k] * efc_force[3 * k + j]
            out[i, j] = (cfrc_int[body, 3 + j] if i == 0 else 0.0) + acc


_WARMED: list[bool] = []


def warm_up() -> None:
    """Compile (or load from numba's on-disk cache) every kernel, once per process, on a workspace of the right types
    and zero sizes (every loop runs zero times): the types a run passes (contiguous or not, read-only or not: each
    other combination would be another signature, compiled again). The kernels have one signature for every team
    size. The impedance layer calls it when it is built, so that compiling is never part of a run's timed loop."""
    if _WARMED:
        return
    f0, i0 = np.zeros(0), np.zeros(0, np.int64)
    f2, f3, i2 = np.zeros((0, 0)), np.zeros((0, 6, 6)), np.zeros((0, GRIP_COLUMNS), np.int64)
    joints = np.zeros((1, 12))  # Pinocchio's joint data: read-only views, contiguous as ImpedanceData makes them
    joints.flags.writeable = False
    dims = np.zeros(DIMS_SIZE, np.int64)
    state = np.zeros(STATE_SIZE, np.int64)
    s = new_step_arrays(
        pin_oMi=joints, pin_v=joints, pin_a=joints, pin_J=np.zeros((6, 2), order="F"), pin_tau=f0, qpos=f0,
        qvel=f0, q_map=i0, v_map=i0, grips=i2, frame=np.zeros((0, 4, 3)), support=np.zeros((0, 1), np.int64),
        plat_v=i0,
        g_ptr=np.zeros(1, np.int64), g_col=i0, g_val=f0, wrench_map=f3, z=np.zeros(3), out=f0, j_rows=f2, jjt=f3,
        acc=np.zeros((2, 3)), sens=f2[:, :], tau_out=f0[:], limits=np.zeros((2, 0)), state=state, dims=dims,
        inv_dt=1.0, hist=f2, hist_true=f0, qfrc=f0, plat_pose=f0, plat_features=f0, plat_law=f0,
        plat_cmd=f0)
    bind_io(s, f2[:, :], f0[:])
    bind_state(s, f0, f0, i0, i0)
    bind_history(s, f2, f0, f0)
    bind_platform(s, f0, f0)
    state[STATE_HISTORY] = state[STATE_PLATFORM] = 0  # (the law would read features beyond these empty arrays)
    sense(s)
    grip_kinematics(s)
    linear_middle(s)
    torque_tail(s)
    check_run(s, np.zeros(4, np.int32)[::2], i0, f0, f0, np.zeros((0, 3)), np.zeros(4), 0)
    sum_grip_forces(np.zeros((0, 0)), f0, np.zeros((1, 6)), 0, np.zeros((0, 3)))
    _WARMED.append(True)


def csr_pattern(*matrices: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """Row pointers and column indices (int64) of the union of the matrices' nonzeros, and its (rows, cols)."""
    nonzero = np.zeros(matrices[0].shape, bool)
    for a in matrices:
        nonzero |= a != 0
    rows, cols = np.nonzero(nonzero)
    ptr = np.searchsorted(rows, np.arange(nonzero.shape[0] + 1))
    return ptr.astype(np.int64), cols.astype(np.int64), (rows, cols)
