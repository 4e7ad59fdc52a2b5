"""Cartesian impedance of every arm by inverse-dynamics feedback linearisation on the Pinocchio model (paper eq. 1).

Each arm's grip point ξ_i is made to behave as the impedance (the paper's eqs. 1–3)

    M ξ̈_i + D (ξ̇_i − ξ̇_d,i) + K (ξ_i − ξ_d,i) = f_d,i − f_i,     f_i = f*_i − f_motion / N

where f*_i is the force arm i exerts on the object (its wrist sensor, less the weight of what it carries that is not
the object) and f_motion = −m_o g (the object's weight, fed forward). The orientation of each grip frame is held fixed
relative to its base's yaw, R_d = R_z(θ) R_0, by a rotational impedance α = −k_r φ − d_r (ω − θ̇ e_z) with
φ = ½ vee(R R_dᵀ − R_d Rᵀ) (sin of the angle times the axis, world frame); the redundancy by a posture acceleration
q̈_0 = k_n (q_home − q) − d_n q̇ in the task's null space.

The Pinocchio model is the platform and the arms, without the tool bodies, the grip bodies or the object; all that
enters only through the measured wrench W_i at the grip point (weight and inertia alike). With the platform
acceleration q̈_p taken as known (estimated from its velocity over the last step), the arm rows of
M q̈ + h + d_j q̇ = τ − Σ J_iᵀ W_i (d_j: the joints' viscous friction, MuJoCo's joint damping, which Pinocchio's rnea
omits) are M_aa q̈_a + [M_ap q̈_p + h]_a + d_j q̇_a = τ_a − J_aᵀ W.
The commanded grip-point accelerations ẍ* = (a_lin, α) (6N) are realised exactly by

    q̈* = J⁺ (ẍ* − c − J q̈_0) + q̈_0,    τ = M_aa q̈* + [M_ap q̈_p + h]_a + d_j q̇_a + Jᵀ W

with J the block-diagonal Jacobian of all grip points on all arm joints (6N × ΣJ_k; J_k = 6 or 7 joints of arm k), c = J̇v + J_p q̈_p the drift
acceleration (Pinocchio's classical acceleration for q̈_a = 0) and J⁺ = Jᵀ(JJᵀ)⁻¹. J Jᵀ is block-diagonal too (each
grip point moves with its own arm's joints), so it is factored arm by arm: one 6 × 6 Cholesky per arm.

Speed (the loop runs this 1000 times per simulated second): everything above is linear in one feature vector z — the
desired and actual positions, the twists, the wrenches, the grip frames' rotations, the drift accelerations, the arm
joints — except for the Jacobian solve. So the team's feedback u = −K (x − x_e), the impedance law, the posture term
and the controller's Euler step of ξ_d are one precomputed matrix G (:mod:`sim.impedance.control_map`; one sparse product
over G's nonzeros per step); Pinocchio's q, v are z's own slices and its joint data are read through live views;
M_aa q̈* + h comes from one ``rnea`` with the arm accelerations q̈* (no mass matrix is formed). The rest is
:mod:`sim.impedance.kernels`: three compiled (numba) calls around Pinocchio's ``forwardKinematics`` +
``computeJointJacobians`` and ``rnea``, the step's one implementation. :mod:`sim.impedance.reference` is the same
law written plainly, arm by arm, for the tests. Timings: docs/speed.md.

Frames: world; Jacobians, twists and accelerations LOCAL_WORLD_ALIGNED (linear part first). Units: SI.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from controller.rigidity import validate_edges
from coopsim.errors import ConfigError, ShapeError
from coopsim.scenario.impedance import ImpedanceGains
from sim.impedance import kernels
from sim.impedance.control_map import (
    Blocks,
    LawParameters,
    build_feature_map,
    build_wrench_map,
    feature_blocks,
    output_blocks,
)
from sim.platform import find_vector_problem
from sim.scene import slice_by_counts


@dataclass(frozen=True)
class ArmLayout:
    """Where each of the N arms lives in the Pinocchio model, and what hangs beyond its wrist sensor.

    Arms may have different joint counts J_k (a 6-joint UR5 with a 7-joint Panda): every per-joint array is flat and
    robot-major, (ΣJ_k,), arm k's entries ``[arm_slices[k]]`` (as :class:`sim.scene.SceneIds`'s). ``joint_counts``
    (N,) gives J_k; None takes it from ``q_index`` given as an (N, J) array (arms of one joint count, flattened here).

    ``ee_frames`` (N,) Pinocchio frame ids of the grip points; ``q_index``/``v_index`` (ΣJ_k,) the arms' joints in
    Pinocchio's q and v; ``platform_v_index`` (3B,) the bases' dofs (x, y, yaw per base, base-major) in v, and
    ``arm_base`` (N,) the base each arm stands on (None: every arm on base 0, B = 1). ``sensor_offset`` (N, 3) is
    the wrist sensor's position relative to the grip point in the sensor frame [m]. Beyond each sensor hang the tool
    body, ``tool_mass`` (N,) [kg], and bodies that are not part of the object either (a grip body on a passive hinge),
    ``grip_mass`` (N,) [kg]; none of them is in the Pinocchio model (the sensor reading carries their weight and
    inertia into the torques), and their m (g − a) is taken off the reading to give the force on the object.
    ``home_rotation`` (N, 3, 3) is each grip frame's orientation relative to its base's yaw frame
    at home, ``q_home`` (ΣJ_k,) the home posture [rad], ``torque_limit`` (ΣJ_k,) [N·m], ``sensor_rotation`` (N, 3, 3)
    the sensor frame's orientation in the grip frame (identity by default).
    """

    ee_frames: tuple[int, ...]
    q_index: np.ndarray
    v_index: np.ndarray
    platform_v_index: np.ndarray
    sensor_offset: np.ndarray
    tool_mass: np.ndarray
    home_rotation: np.ndarray
    q_home: np.ndarray
    torque_limit: np.ndarray
    grip_mass: np.ndarray | None = None
    sensor_rotation: np.ndarray | None = None
    joint_counts: tuple[int, ...] | None = None
    arm_base: np.ndarray | None = None

    @property
    def n_robots(self) -> int:
        return len(self.ee_frames)

    @property
    def n_bases(self) -> int:
        """B, the bases the arms stand on."""
        return int(np.max(self.arm_base)) + 1

    @property
    def n_joints(self) -> int:
        """ΣJ_k, the arm joints of the whole team."""
        return int(sum(self.joint_counts))

    @property
    def max_joints(self) -> int:
        """max J_k: the width of the record's (N, J) per-joint fields (shorter arms' rows padded)."""
        return int(max(self.joint_counts))

    @property
    def arm_slices(self) -> tuple[slice, ...]:
        """Arm k's entries of the flat per-joint arrays."""
        return slice_by_counts(self.joint_counts)

    @property
    def padded_columns(self) -> np.ndarray:
        """(ΣJ_k,) where each joint's entry lies in a record's (N, max J_k) per-joint row, flattened: arm k's joint i
        at k · max J_k + i. For arms of one joint count it is 0..N·J − 1; a shorter arm's missing entries are
        padding (NaN in the record's ``tau``)."""
        width = self.max_joints
        return np.concatenate([k * width + np.arange(c) for k, c in enumerate(self.joint_counts)]).astype(np.int64)

    def __post_init__(self) -> None:
        n = len(self.ee_frames)
        set_ = object.__setattr__
        if self.joint_counts is None:
            if np.ndim(self.q_index) != 2:
                raise ShapeError(f"ArmLayout: without joint_counts q_index must be an (N, J) array; received shape "
                                 f"{np.shape(self.q_index)}")
            set_(self, "joint_counts", (int(np.shape(self.q_index)[1]),) * n)
            for name in ("q_index", "v_index", "q_home", "torque_limit"):
                value = getattr(self, name)
                if np.ndim(value) == 2:
                    set_(self, name, np.asarray(value).reshape(-1))
        counts = tuple(int(c) for c in self.joint_counts)
        if len(counts) != n or min(counts, default=1) < 1:
            raise ShapeError(f"ArmLayout.joint_counts must hold one count >= 1 per arm ({n}); received {counts}")
        set_(self, "joint_counts", counts)
        if self.grip_mass is None:
            set_(self, "grip_mass", np.zeros(n))
        if self.sensor_rotation is None:
            set_(self, "sensor_rotation", np.tile(np.eye(3), (n, 1, 1)))
        if self.arm_base is None:
            set_(self, "arm_base", np.zeros(n, np.int64))
        bases = np.asarray(self.arm_base)
        if bases.shape != (n,) or not np.issubdtype(bases.dtype, np.integer) or (n and (
                bases.min() < 0 or set(bases.tolist()) != set(range(int(bases.max()) + 1)))):
            raise ShapeError(f"ArmLayout.arm_base must give each of the {n} arms a base 0..B−1, every base carrying "
                             f"an arm; received {bases.tolist()}")
        nb = int(bases.max()) + 1 if n else 1
        nj = sum(counts)
        expected = {
            "q_index": (nj,), "v_index": (nj,), "platform_v_index": (3 * nb,), "sensor_offset": (n, 3),
            "tool_mass": (n,), "grip_mass": (n,), "home_rotation": (n, 3, 3),
            "q_home": (nj,), "torque_limit": (nj,), "sensor_rotation": (n, 3, 3),
        }
        for name, shape in expected.items():
            got = np.shape(getattr(self, name))
            if got != shape:
                raise ShapeError(f"ArmLayout.{name} must have shape {shape} (joint counts {counts}); received {got}")


class SingularArmError(np.linalg.LinAlgError):
    """An arm's grip-point Jacobian J (6 × J_k on its own joints) came near a singularity: its smallest singular
    value ``value`` = σ_min(J) fell below ``threshold`` (:data:`sim.impedance.kernels.MIN_SINGULAR_VALUE`). ``arm`` is 0-based;
    the message names it 1-based, as the scene does (``arm1_…``). The loop ends the run as ``singular_arm``."""

    def __init__(self, arm: int, value: float, threshold: float, n_joints: int) -> None:
        self.arm, self.value, self.threshold = arm, value, threshold
        super().__init__(
            f"arm {arm + 1}'s grip-point Jacobian ({n_joints} joints) is near a singularity: its smallest singular "
            f"value σ_min(J) = {value:.4g} < {threshold:g} (sim.impedance.kernels.MIN_SINGULAR_VALUE; J in the world frame, "
            "linear rows [m/rad], angular [rad/rad])")

    @classmethod
    def of_arm(cls, data: ImpedanceData, arm: int) -> SingularArmError:
        """The error for ``arm`` of a step that stopped: σ_min(J) from the arm's Jacobian of that step."""
        m = data.model
        lo, hi = int(m.arm_lo[arm]), int(m.arm_hi[arm])
        c0 = int(m.arm_c0[arm])
        J = data.j_rows[6 * arm : 6 * arm + 6, c0 + lo : c0 + hi]
        value = float(np.linalg.svd(J, compute_uv=False).min())
        return cls(arm, value, kernels.MIN_SINGULAR_VALUE, hi - lo)


def contiguous_slice(idx: np.ndarray) -> slice | None:
    """``slice(a, b)`` if the indices ``idx`` are the range a..b−1 (a view instead of a gather), else None."""
    idx = np.asarray(idx).ravel()
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return None


INPUTS = ("gain", "external")
"""Where the team input u comes from: a linear gain compiled into G, or the caller (``ImpedanceData.u_in``)."""


@dataclass(frozen=True, eq=False)
class ImpedanceModel:
    """What does not change during a run: the Pinocchio model, the layout, the gains, the linear map G = G0 + s Gu
    (:mod:`sim.impedance.control_map`) and its nonzero pattern, the sensor maps, the grips' placements and joint columns.

    Build it with :meth:`build`; make its workspace with :meth:`create_data` (Pinocchio's model/data split).
    ``input``: ``"gain"`` (u = −K (x − x_e) compiled into G) or ``"external"`` (u written into
    :attr:`ImpedanceData.u_in` by the caller before each step).
    """

    pin_model: pin.Model
    layout: ArmLayout
    gains: ImpedanceGains
    input: str
    n: int
    nj: int  # ΣJ_k, the team's arm joints
    zb: Blocks
    ob: Blocks
    G0: np.ndarray
    Gu: np.ndarray
    g_ptr: np.ndarray  # G's CSR row pointers
    g_col: np.ndarray  # G's CSR column indices
    g_rows: np.ndarray  # (rows, cols) of G's nonzeros, to gather their values
    g_cols: np.ndarray
    wrench_map: np.ndarray  # (N, 6, 6)
    frame_joint: np.ndarray  # (N,) the grips' parent joints
    frame_rot: np.ndarray  # (N, 3, 3) the grips' placements in them
    frame_pos: np.ndarray  # (N, 3) [m]
    support: np.ndarray  # (N, S) the v columns moving each grip, padded with −1
    arm_v: np.ndarray  # (ΣJ_k,) the arms' columns in v (= their q indices)
    arm_lo: np.ndarray  # (N,) each arm's entries of the flat arm arrays: [arm_lo, arm_hi)
    arm_hi: np.ndarray
    arm_c0: np.ndarray  # (N,) arm k's joint c (flat) is column arm_c0[k] + c of v
    yaw_v: np.ndarray  # (N,) the yaw of each arm's base in v (= its q index)
    torque_limit: np.ndarray  # (ΣJ_k,) [N·m]
    carried_mass: np.ndarray  # (N,) [kg]
    gravity: np.ndarray  # (3,) [m/s²] Pinocchio's model's (the plant sets it from the scene's MJCF)
    goal: np.ndarray  # (N, 3) [m] ξ of x_e (NaN without one)
    dt: float
    platform_acceleration: bool
    edges: np.ndarray

    @classmethod
    def build(cls, pin_model: pin.Model, layout: ArmLayout, M: np.ndarray, D: np.ndarray, Kimp: np.ndarray, *,
              gain: np.ndarray | None = None, x_e: np.ndarray | None = None, input: str = "gain",
              payload_mass: float = 0.0, dt: float = 1e-3, gains: ImpedanceGains | None = None,
              edges: np.ndarray | None = None, heading_weights: np.ndarray | None = None,
              platform_acceleration: bool = True) -> ImpedanceModel:
        """Check everything once and precompute G. ``gain`` K (6N × 9N) and ``x_e`` (9N,): u = −K (x − x_e) with
        ``input="gain"``; with ``input="external"`` no gain (``x_e``, if given, is only the goal of
        :attr:`ImpedanceLayer.goal_error`). Other arguments: see :class:`ImpedanceLayer`."""
        gains = gains or ImpedanceGains()
        gravity = np.array(pin_model.gravity.linear, float)  # [m/s²]: the model's, never a constant of ours
        n, nj, nv = layout.n_robots, layout.n_joints, pin_model.nv
        if input not in INPUTS:
            raise ConfigError(f"impedance input must be one of {INPUTS}; received {input!r}")
        for name, value in (("M", M), ("D", D), ("Kimp", Kimp)):
            if np.shape(value) != (3, 3) or not np.all(np.isfinite(value)):
                raise ShapeError(f"impedance {name} must be a finite 3x3 matrix; received shape {np.shape(value)}")
        if input == "gain" and (gain is None or x_e is None):
            raise ConfigError("input='gain' needs the gain K and the goal x_e; for a team input given each step "
                              "use input='external'")
        if input == "external" and gain is not None:
            raise ConfigError("input='external' takes no gain (u is written into ImpedanceData.u_in each step); "
                              "received one")
        if (gain is not None and np.shape(gain) != (6 * n, 9 * n)) or (x_e is not None and np.shape(x_e) != (9 * n,)):
            raise ShapeError(f"K must be {(6 * n, 9 * n)} and x_e {(9 * n,)} for {n} robots; received "
                             f"{np.shape(gain)} and {np.shape(x_e)}")
        if not (np.isfinite(payload_mass) and payload_mass >= 0):
            raise ConfigError(f"payload_mass must be finite and >= 0 [kg]; received {payload_mass}")
        # edges: pairs of distinct robots (controller.rigidity's one checker; a Design has passed it already)
        edges = np.zeros((0, 2), int) if edges is None else \
            np.array(validate_edges(np.asarray(edges).reshape(-1, 2).tolist(), n), dtype=int).reshape(-1, 2)
        arm_v = np.asarray(layout.v_index, int).ravel()
        slices = layout.arm_slices
        if not np.array_equal(np.asarray(layout.q_index, int).ravel(), arm_v) or \
                any(contiguous_slice(arm_v[sl]) is None for sl in slices):
            raise ConfigError(f"each arm's joints must be one contiguous range of Pinocchio's v, with q and v indices "
                              f"equal (1-dof joints); received v {arm_v.tolist()}")
        arm_c0 = np.array([int(arm_v[sl.start]) - sl.start for sl in slices], np.int64)
        plat_v = np.asarray(layout.platform_v_index, int)
        yaw_v = np.array([plat_v[3 * int(b) + 2] for b in layout.arm_base], np.int64)
        params = LawParameters(
            K=None if gain is None else np.asarray(gain, float), x_e=None if gain is None else np.asarray(x_e, float),
            M=np.asarray(M, float), D=np.asarray(D, float), Kimp=np.asarray(Kimp, float),
            rot_stiffness=gains.rot_stiffness, rot_damping=gains.rot_damping, null_stiffness=gains.null_stiffness,
            null_damping=gains.null_damping, q_home=np.asarray(layout.q_home, float).ravel(),
            home_rotation=np.asarray(layout.home_rotation, float), arm_q=np.asarray(layout.q_index, int).ravel(),
            arm_v=arm_v, joint_damping=np.asarray(pin_model.damping)[arm_v].copy(),
            yaw_v=yaw_v, tool_mass=np.asarray(layout.tool_mass, float),
            grip_mass=np.asarray(layout.grip_mass, float), payload_mass=float(payload_mass), gravity=gravity,
            dt=float(dt), edges=edges,
            heading_weights=None if heading_weights is None else np.asarray(heading_weights, float),
            arm_base=np.asarray(layout.arm_base, int))
        G0, Gu = build_feature_map(params, n, nj, pin_model.nq, nv)
        g_ptr, g_col, (g_rows, g_cols) = kernels.csr_pattern(G0, Gu)
        frames = [pin_model.frames[int(f)] for f in layout.ee_frames]
        support = _grip_support(pin_model, [int(f.parentJoint) for f in frames])
        arm_lo, arm_hi = _arm_blocks(support, arm_v, layout.joint_counts)
        goal = np.full((n, 3), np.nan) if x_e is None else np.asarray(x_e, float).reshape(n, 3, 3)[:, 1, :].copy()
        return cls(
            pin_model=pin_model, layout=layout, gains=gains, input=input, n=n, nj=nj,
            zb=feature_blocks(n, pin_model.nq, nv, input == "external", nj, layout.n_bases),
            ob=output_blocks(n, nj, len(edges), layout.n_bases),
            G0=G0, Gu=Gu, g_ptr=g_ptr, g_col=g_col, g_rows=g_rows, g_cols=g_cols,
            wrench_map=build_wrench_map(np.asarray(layout.sensor_offset, float),
                                        np.asarray(layout.sensor_rotation, float)),
            frame_joint=np.array([f.parentJoint for f in frames], np.int64),
            frame_rot=np.array([f.placement.rotation for f in frames], float).reshape(n, 3, 3),
            frame_pos=np.array([f.placement.translation for f in frames], float).reshape(n, 3),
            support=support, arm_v=arm_v.astype(np.int64), arm_lo=arm_lo, arm_hi=arm_hi, arm_c0=arm_c0, yaw_v=yaw_v,
            torque_limit=np.array(layout.torque_limit, float).ravel(),  # a copy: the layout may be a shared Plant's
            carried_mass=np.asarray(layout.tool_mass, float) + np.asarray(layout.grip_mass, float), gravity=gravity,
            goal=goal, dt=float(dt), platform_acceleration=bool(platform_acceleration), edges=edges)

    def create_data(self) -> ImpedanceData:
        """A fresh workspace for this model (buffers, Pinocchio's data, the compiled kernels' named arrays)."""
        return ImpedanceData(self)


def _grip_support(pin_model: pin.Model, joints: list[int]) -> np.ndarray:
    """(N, S) the v columns of the joints that move each grip's parent joint (Pinocchio's supports), padded −1."""
    cols = []
    for j in joints:
        c = [int(pin_model.idx_vs[k]) + d for k in list(pin_model.supports[j])[1:] for d in range(pin_model.nvs[k])]
        cols.append(sorted(c))
    width = max(len(c) for c in cols)
    return np.array([c + [-1] * (width - len(c)) for c in cols], np.int64)


def _arm_blocks(support: np.ndarray, arm_v: np.ndarray, joint_counts: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Each grip's entries of the flat arm arrays, [lo, hi) (J_k of them for arm k): a block of J Jᵀ per arm.
    Checked: a grip moved by another arm's joints (a shared link) would couple the blocks, so it raises instead."""
    n = len(joint_counts)
    lo, hi = np.zeros(n, np.int64), np.zeros(n, np.int64)
    start = 0
    arm_columns = set(np.asarray(arm_v).tolist())
    for i, nj in enumerate(joint_counts):
        own = [int(c) for c in support[i] if c in arm_columns]
        expected = np.asarray(arm_v[start : start + nj]).tolist()
        if own != expected:
            raise ConfigError(f"grip {i} must be moved by its own {nj} arm joints only (v columns {expected}, "
                              f"after the previous arm's); its arm columns are {own}")
        lo[i], hi[i] = start, start + nj
        start += nj
    return lo, hi


class ImpedanceData:
    """What changes during a run, made by :meth:`ImpedanceModel.create_data`: z and out (the blocks of
    :mod:`sim.impedance.control_map`), Pinocchio's data, the two acceleration vectors, the grip Jacobians, the torque limits,
    G's values (the ramp scales them) and the compiled kernels' :class:`sim.impedance.kernels.StepArrays` over all of them.

    Named views: ``q``, ``v`` (Pinocchio's state), ``xi_d``, ``xi``, ``xi_dot`` (N, 3), ``R`` (N, 3, 3), ``H``
    (N, 3, 4), ``wrench`` (N, 6), ``acc`` (N, 3), ``u`` (N, 6) (what the step used), ``u_in`` (N, 6) (the external
    input, None with a gain), ``edge_out`` (6E,), ``platform_features`` (8B,), ``lim``, ``inv_lim`` (ΣJ_k,).
    """

    def __init__(self, model: ImpedanceModel) -> None:
        kernels.warm_up()  # compile or load the kernels once per process, here and not in a run's first step
        self.model = m = model
        n, zb, ob = m.n, m.zb, m.ob
        pm = m.pin_model
        self.pin = pd = pm.createData()
        self.z = z = np.zeros(zb.size)
        z[zb.one] = 1.0
        self.out = out = np.zeros(ob.size)
        self.g_val = np.zeros(len(m.g_col))
        self.ramp = 1.0
        self.q, self.v = z[zb.q], z[zb.v]
        self.xi_d = z[zb.xi_d].reshape(n, 3)
        self.acc = z[zb.acc].reshape(n, 3)
        self.H = z[zb.H].reshape(n, 3, 4)
        self.xi, self.R = self.H[:, :, 3], self.H[:, :, :3]
        self.xi_dot = z[zb.twist].reshape(n, 6)[:, :3]
        self.wrench = z[zb.wrench].reshape(n, 6)
        self.u_in = z[zb.u_in].reshape(n, 6) if m.input == "external" else None
        self.u = out[ob.u].reshape(n, 6)
        self.edge_out = out[ob.edges]
        self.platform_features = out[ob.platform]
        self.accelerations = np.zeros((2, pm.nv))  # [q̈_p, 0] for forwardKinematics ; [q̈_p, q̈*] for rnea
        self.a_fk, self.a_id = self.accelerations[0], self.accelerations[1]
        self.j_rows = np.zeros((6 * n, pm.nv))  # per robot [lin ; ang]; columns not moving a grip stay 0
        self.limits = np.stack([m.torque_limit, 1.0 / m.torque_limit])  # [τ_max ; 1/τ_max]
        self.lim, self.inv_lim = self.limits[0], self.limits[1]
        self.state = np.zeros(kernels.STATE_SIZE, np.int64)
        self.state[kernels.STATE_FIRST] = 1
        self.state[kernels.STATE_KNOWS_PLATFORM] = int(m.platform_acceleration)
        # ξ_d⁺ and a (adjacent in out) → z's ξ_d and acc (adjacent in z): one copy per step
        self._next, self._next_dst = out[ob.xi_d_next.start : ob.acc.stop], z[zb.xi_d.start : zb.acc.stop]
        self.sensor: np.ndarray | None = None
        self.torque_out: np.ndarray | None = None
        self.set_ramp(1.0)
        plat = np.array(m.layout.platform_v_index, np.int64)  # (3B,) a writeable copy: one kernel signature
        dims = kernels.make_dims(
            n=n, nv=pm.nv, z_xi_d=zb.xi_d.start, z_h=zb.H.start, z_twist=zb.twist.start, z_ch=zb.cH.start,
            z_sh=zb.sH.start, z_drift=zb.drift.start, z_q=zb.q.start, z_v=zb.v.start, z_wrench=zb.wrench.start,
            z_rhs=zb.rhs.start, z_jt_w=zb.jt_w.start, z_v_prev=zb.v_prev.start, o_b=ob.b.start,
            o_qdd0=ob.qdd0.start, o_friction=ob.friction.start, o_edges=ob.edges.start,
            n_edge_values=ob.edges.stop - ob.edges.start, axial_dof=-1, o_next=ob.xi_d_next.start,
            next_len=ob.acc.stop - ob.xi_d_next.start)
        if zb.acc.stop - zb.xi_d.start != ob.acc.stop - ob.xi_d_next.start:
            raise RuntimeError("z's (ξ_d, acc) and out's (ξ_d⁺, a) blocks differ in size: the advance cannot copy")
        self.dims = dims
        self.arrays = kernels.new_step_arrays(
            pin_oMi=_joint_array_view(pd.oMi, lambda x: x.rotation, 12, pm.njoints),
            pin_v=_joint_array_view(pd.v, lambda x: x.vector, 6, pm.njoints),
            pin_a=_joint_array_view(pd.a, lambda x: x.vector, 6, pm.njoints),
            pin_J=pd.J, pin_tau=pd.tau, qpos=np.zeros(0), qvel=np.zeros(0), q_map=np.zeros(0, np.int64),
            v_map=np.zeros(0, np.int64),
            grips=np.stack([m.frame_joint, m.arm_lo, m.arm_hi, m.arm_c0, zb.q.start + m.yaw_v], axis=1),
            frame=np.concatenate([m.frame_rot, m.frame_pos[:, None, :]], axis=1), support=m.support, plat_v=plat,
            g_ptr=m.g_ptr,
            g_col=m.g_col, g_val=self.g_val, wrench_map=m.wrench_map, z=z, out=out, j_rows=self.j_rows,
            jjt=np.zeros((n, 6, 6)), acc=self.accelerations, sens=np.zeros((n, 6)), tau_out=np.zeros(m.nj),
            limits=self.limits, state=self.state, dims=dims, inv_dt=1.0 / m.dt, hist=np.zeros((0, 0)),
            hist_true=np.zeros(0), qfrc=np.zeros(0), plat_pose=np.zeros(plat.size),
            plat_features=np.ascontiguousarray(self.platform_features), plat_law=np.zeros(0), plat_cmd=np.zeros(0),
            plat_turn=np.zeros(0), plat_out=np.zeros(0), piece_ints=np.zeros(0, np.int64), piece_work=np.zeros(0))
        if not np.shares_memory(self.platform_features, out):
            raise RuntimeError("the platform features are not a view of out: the bound platform law cannot read them")

    def set_ramp(self, scale: float) -> None:
        """G = G0 + ``scale`` Gu from now on (u scaled by ``scale`` ∈ [0, 1]: a smooth start; 1 = off)."""
        self.ramp = float(scale)
        G = np.multiply(self.model.Gu, self.ramp)
        G += self.model.G0
        self.g_val[:] = G[self.model.g_rows, self.model.g_cols]


def _joint_array_view(items, get, width: int, count: int) -> np.ndarray:
    """One (count, width) view of a Pinocchio std::vector of SE3 (12 doubles: rotation column-major, translation) or
    Motion (6: linear, angular), whose elements are contiguous: the kernels read every joint's placement, velocity
    and acceleration through it, live, without one Python call per joint. Checked against each element's own
    view (a layout Pinocchio changed would raise here, not give wrong numbers)."""
    first = get(items[0])
    stride = get(items[1]).__array_interface__["data"][0] - first.__array_interface__["data"][0] if count > 1 else 0
    view = np.lib.stride_tricks.as_strided(first.reshape(-1, order="A"), shape=(count, width), strides=(stride, 8),
                                           writeable=False)
    for j in range(count):
        element = items[j]
        own = np.concatenate([element.rotation.ravel(order="F"), element.translation]) if width == 12 else \
            element.vector
        if get(element).__array_interface__["data"][0] != first.__array_interface__["data"][0] + j * stride or \
                not np.array_equal(view[j], own):
            raise RuntimeError("Pinocchio's joint data are not laid out as expected (contiguous SE3 / Motion); "
                               "the impedance kernels cannot read them")
    return view


class ImpedanceLayer:
    """The team's feedback and every arm's impedance on one Pinocchio model: an :class:`ImpedanceModel` and its
    :class:`ImpedanceData`, with the surface the loop uses.

    ``K``, ``x_e``: the gain (6N × 9N) and goal (9N,) in the scene's coordinates, u = −K (x − x_e) (``input=
    "external"``: K None, u written into :attr:`u_in` before each step). ``M``, ``D``, ``Kimp``: the 3 × 3
    translational impedance [kg], [N·s/m], [N/m]. ``payload_mass`` [kg]: the object whose weight is fed forward (0
    without one). ``dt`` [s]: the step of the controller's Euler integration of ξ_d. ``edges`` (E, 2): formation
    edges whose force difference and length :attr:`edge_out` provides every step. ``platform_acceleration``: the
    inverse dynamics use the platform's acceleration, estimated from its velocity over the last step (False: taken
    as zero, as an arm controller that does not know its base's motion). ``heading_weights`` (N, 2): the formation
    heading's weights for the platform features (:func:`controller.formation.compute_heading_weights`; None: the first
    edge's direction). The step runs :mod:`sim.impedance.kernels` (its plain reference twin is
    :mod:`sim.impedance.reference`).

    Per step: write Pinocchio's :attr:`q`, :attr:`v` (or :meth:`bind_state` once), :meth:`step` (the torques into
    the given array), and after the physics step :meth:`advance`. A loop binds once instead what it calls every
    step: :meth:`bind_step`, and into the step's compiled calls :meth:`bind_history`, :meth:`bind_platform`
    (:meth:`bind_platform_turn`), :meth:`defer_advance` and :meth:`bind_state_kernel` (the loop's per-step record,
    its platform law and the command's turn, its Euler step of ξ_d, a state piece's belief). Views the loop may read: ``xi_d``, ``xi``,
    ``xi_dot`` (N, 3), ``u`` (N, 6), ``edge_out`` (6E,), ``platform_features`` (8B,), ``z``, ``out``;
    :attr:`f_star` (N, 3), :attr:`q_arm`, :attr:`tracking_error` and :attr:`goal_error` are computed on demand.
    """

    def __init__(self, model: pin.Model, layout: ArmLayout, K: np.ndarray | None, x_e: np.ndarray | None,
                 M: np.ndarray, D: np.ndarray, Kimp: np.ndarray, *, payload_mass: float = 0.0, dt: float = 1e-3,
                 gains: ImpedanceGains | None = None, edges: np.ndarray | None = None,
                 heading_weights: np.ndarray | None = None, platform_acceleration: bool = True,
                 input: str = "gain") -> None:
        self.impedance_model = ImpedanceModel.build(
            model, layout, M, D, Kimp, gain=K, x_e=x_e, input=input, payload_mass=payload_mass, dt=dt, gains=gains,
            edges=edges, heading_weights=heading_weights, platform_acceleration=platform_acceleration)
        self._bind(self.impedance_model.create_data())

    def _bind(self, data: ImpedanceData) -> None:
        m = self.impedance_model
        self.impedance_data = d = data
        self.model, self.layout, self.gains, self.edges = m.pin_model, m.layout, m.gains, m.edges
        self.n, self.nj, self.zb, self.ob, self.carried_mass = m.n, m.nj, m.zb, m.ob, m.carried_mass
        self.z, self.out, self.q, self.v = d.z, d.out, d.q, d.v
        self.xi_d, self.xi, self.xi_dot, self.u, self.u_in = d.xi_d, d.xi, d.xi_dot, d.u, d.u_in
        self.edge_out, self.platform_features = d.edge_out, d.platform_features
        # the compiled entry points, called without numba's per-call type dispatch (see kernels.entry_point)
        s = d.arrays
        self._sense = kernels.entry_point(kernels.sense, s)
        self._kinematics = kernels.entry_point(kernels.grip_kinematics, s)
        self._middle = kernels.entry_point(kernels.linear_middle, s)
        self._kinematics_done = False
        self._tail = kernels.entry_point(kernels.torque_tail, s)
        self._pin_args = (m.pin_model, d.pin, d.q, d.v)
        self._a_fk, self._a_id = d.a_fk, d.a_id
        self._next, self._next_dst = d._next, d._next_dst
        self._bound: Callable[[int], int] | None = None

    @property
    def clip_count(self) -> int:
        """Torque entries clipped so far."""
        return int(self.impedance_data.state[kernels.STATE_CLIP_COUNT])

    @property
    def clip_steps(self) -> int:
        """Steps with at least one clipped torque."""
        return int(self.impedance_data.state[kernels.STATE_CLIP_STEPS])

    @property
    def f_star(self) -> np.ndarray:
        """Force of each arm on the object f*_i (N, 3) [N], world frame: W_f + (m_t + m_grip)(g − a)."""
        d = self.impedance_data
        return compute_object_force(d.wrench[:, :3], d.acc, self.carried_mass, self.impedance_model.gravity)

    @property
    def tracking_error(self) -> np.ndarray:
        """ξ − ξ_d (N, 3) [m]."""
        return self.xi - self.xi_d

    @property
    def goal_error(self) -> np.ndarray:
        """ξ − ξ_goal (N, 3) [m] (NaN without a goal)."""
        return self.xi - self.impedance_model.goal

    @property
    def q_arm(self) -> np.ndarray:
        """The arm joints (ΣJ_k,) [rad]."""
        return self.q[self.impedance_model.arm_v]

    def set_ramp(self, scale: float) -> None:
        """Scale u by ``scale`` ∈ [0, 1] from now on (a smooth start; 1 = off)."""
        self.impedance_data.set_ramp(scale)

    def bind_state(self, qpos: np.ndarray, qvel: np.ndarray, q_map: np.ndarray, v_map: np.ndarray) -> None:
        """From now on :meth:`step` gathers q = qpos[q_map], v = qvel[v_map] itself (MuJoCo's state arrays, read
        at every step; the caller no longer writes :attr:`q`, :attr:`v`)."""
        kernels.bind_state(self.impedance_data.arrays, qpos, qvel, np.array(q_map, np.int64),
                           np.array(v_map, np.int64))  # writeable copies: one signature (a plant's are read-only)

    def bind_state_kernel(self, kernel, ints: np.ndarray, work: np.ndarray) -> None:
        """From now on the step's first compiled call is ``kernel`` (a state piece's compiled sense, numba, taking the
        step's :class:`~sim.impedance.kernels.StepArrays`: :func:`~sim.impedance.kernels.gather_state`, the piece's
        own update of :attr:`q`, :attr:`v` on its buffers ``ints`` (int64) and ``work`` (float64), then
        :func:`~sim.impedance.kernels.estimate_platform_acceleration`) instead of :func:`~sim.impedance.kernels.sense`.
        Bind it before :meth:`bind_step` (which calls the kernel bound then)."""
        for name, a, dtype in (("ints", ints, np.int64), ("work", work, np.float64)):
            if not (isinstance(a, np.ndarray) and a.ndim == 1 and a.dtype == dtype and a.flags.c_contiguous
                    and a.flags.writeable):
                raise ShapeError(f"bind_state_kernel: {name} must be a writeable contiguous {np.dtype(dtype)} vector; "
                                 f"received {type(a).__name__} {getattr(a, 'dtype', '')} {np.shape(a)}")
        s = self.impedance_data.arrays
        kernels.bind_piece(s, ints, work)
        self._sense = kernels.entry_point(kernel, s)
        self._bound = None

    def bind_platform_turn(self, angles: np.ndarray, applied: np.ndarray) -> None:
        """From now on the bound platform law's command (:meth:`bind_platform`) is turned by each base's angle
        ``angles`` (B,) [rad] (a live view, read every step) into ``applied`` (3B,) (what the servos get; the law's
        own output stays in its command array): :func:`~sim.impedance.kernels.turn_commands`, in the step's
        compiled tail."""
        b = self.layout.n_bases
        if not (isinstance(angles, np.ndarray) and angles.shape == (b,) and angles.dtype == np.float64):
            raise ShapeError(f"bind_platform_turn: angles must be a float64 vector of one angle per base ({b}); "
                             f"received {type(angles).__name__} {np.shape(angles)}")
        if problem := find_vector_problem(applied, 3 * b):
            raise ShapeError(f"bind_platform_turn: applied {problem}")
        kernels.bind_turn(self.impedance_data.arrays, angles, applied)

    # --- one control step ------------------------------------------------------------------------------------

    def compute_kinematics(self) -> None:
        """The first half of :meth:`step` on its own: Pinocchio's kinematics at (:attr:`q`, :attr:`v`) and the grips'
        placements ξ, R, twists ξ̇ and drifts (and ξ_d = ξ at the first step), so that a team controller can read
        the state x = [ξ_d ; ξ ; ξ̇] of this step and write :attr:`u_in` before :meth:`step`, which then goes on
        from here."""
        s = self.impedance_data.arrays
        self._sense(s)
        model, data, q, v = self._pin_args
        pin.forwardKinematics(model, data, q, v, self._a_fk)
        pin.computeJointJacobians(model, data)
        self._kinematics(s)
        self._kinematics_done = True

    def step(self, sensor: np.ndarray, out: np.ndarray) -> int:
        """One control step at (:attr:`q`, :attr:`v`): write the clipped arm torques (ΣJ_k,) [N·m] into ``out``.

        ``sensor`` (N, 6): each wrist sensor's force and torque in its site frame (what the arm exerts on everything
        beyond the site, at the site; MuJoCo's readings are one step old). Returns how many torques were clipped.
        At the first call ξ_d is set to ξ (Assumption 2). Also evaluates u (:attr:`u`), the platform features, the
        edge values and the next ξ_d (applied by :meth:`advance` after the physics step). Raises
        :class:`SingularArmError` if an arm's grip-point Jacobian comes near a singularity (σ_min(J) below
        :data:`sim.impedance.kernels.MIN_SINGULAR_VALUE`), :class:`numpy.linalg.LinAlgError` if the Jacobians lose rank.

        Kinematics: the platform acceleration q̈_p is estimated as its velocity change over the last step divided by
        Δt (what the servo actually did then; zero at the first call). Wrench: W = (R f, R (m + s × f)) with R the
        grip frame's orientation now; the readings are one step old, so the force is turned by at most |ω| Δt
        (~1 mrad at 1 rad/s) against the frame it was measured in.
        """
        d = self.impedance_data
        if self._bound is None or sensor is not d.sensor or out is not d.torque_out:
            self._bound = self.bind_step(sensor, out)
        return self._bound(0)

    def advance(self) -> None:
        """After the physics step: ξ_d ← ξ_d + Δt ξ̇_d (explicit Euler), and keep the commanded acceleration, which is
        what the grip points did during the step the next sensor readings come from. (With :meth:`defer_advance`
        the next step does it first, and this applies it now.)"""
        self._next_dst[:] = self._next
        self.impedance_data.state[kernels.STATE_ADVANCE_PENDING] = 0

    # --- what a loop binds once, so that its step is fewer calls from Python ----------------------------------

    def bind_step(self, sensor: np.ndarray, out: np.ndarray) -> Callable[[int], int]:
        """:meth:`step` on these arrays as a function of the step number (what the loop calls every step: the
        arrays, the kernels and Pinocchio's functions bound once). Returns how many torques were clipped."""
        d = self.impedance_data
        d.sensor, d.torque_out = sensor, out
        kernels.bind_io(d.arrays, sensor, out)
        s, sense, middle, tail = d.arrays, self._sense, self._middle, self._tail
        model, data, q, v = self._pin_args
        a_fk, a_id = self._a_fk, self._a_id
        fk, jacobians, rnea = pin.forwardKinematics, pin.computeJointJacobians, pin.rnea
        ok, layer = kernels.MIDDLE_OK, self

        def step(k: int) -> int:
            if layer._kinematics_done:  # compute_kinematics ran for this step
                layer._kinematics_done = False
            else:
                sense(s)
                fk(model, data, q, v, a_fk)
                jacobians(model, data)
            found = middle(s)
            if found != ok:
                layer._raise_middle(found)
            # τ = M_aa q̈* + [M_ap q̈_p + h]_a (one rnea with the arm accelerations; no mass matrix is formed): into
            # Pinocchio's data.tau, which the torque kernel reads
            rnea(model, data, q, v, a_id)
            return tail(s)
        return step

    def _raise_middle(self, found: int) -> None:
        if found == kernels.MIDDLE_RANK_LOST:
            raise np.linalg.LinAlgError("the grip-point Jacobians are singular (Cholesky of J Jᵀ lost rank)")
        raise SingularArmError.of_arm(self.impedance_data, int(self.impedance_data.state[kernels.STATE_SINGULAR_ARM]))

    def bind_history(self, edges: np.ndarray, spring: np.ndarray, qfrc_passive: np.ndarray, axial_dof: int) -> None:
        """From now on every step writes its :attr:`edge_out` into the next row of ``edges`` (rows, 6E) and, for
        ``axial_dof`` ≥ 0, MuJoCo's ``qfrc_passive[axial_dof]`` (the bar's axial spring, read before the physics
        step) into ``spring`` (rows,); a new chunk (this call again) starts at its row 0. :attr:`history_rows` is
        the next row, :attr:`history_written` the rows written in all (the loop's per-step record, compiled)."""
        d = self.impedance_data
        e = d.dims[kernels.D_N_EDGE_VALUES]
        if edges.ndim != 2 or edges.shape[1] != e or spring.shape != edges.shape[:1] or \
                not (edges.flags.c_contiguous and spring.flags.c_contiguous and qfrc_passive.flags.c_contiguous):
            raise ShapeError(f"bind_history: edges must be a contiguous (rows, {e}) array and spring (rows,); "
                             f"received {edges.shape} and {spring.shape}")
        if not -1 <= axial_dof < qfrc_passive.shape[0]:
            raise ConfigError(f"bind_history: axial_dof must be -1 or an index into qfrc_passive "
                              f"(< {qfrc_passive.shape[0]}); received {axial_dof}")
        d.dims[kernels.D_AXIAL_DOF] = int(axial_dof)
        kernels.bind_history(d.arrays, edges, spring, qfrc_passive)

    @property
    def history_rows(self) -> int:
        """The next row of the bound history chunk (:meth:`bind_history`)."""
        return int(self.impedance_data.state[kernels.STATE_HIST_ROW])

    @property
    def history_written(self) -> int:
        """Steps written into the bound history so far (every chunk)."""
        return int(self.impedance_data.state[kernels.STATE_HIST_WRITTEN])

    def bind_platform(self, law: np.ndarray, command: np.ndarray) -> None:
        """From now on every step ends with the platform law (:func:`sim.platform.follow`) from the bases' poses in
        :attr:`q` (x, y, yaw per base at ``layout.platform_v_index``: MuJoCo's pose, or the believed one where a
        piece replaced it), :attr:`platform_features` and ``law`` (a :class:`~sim.platform.PlatformFollower`'s)
        into ``command`` (3B,): the loop's platform stage, in the step's compiled tail."""
        b = self.layout.n_bases
        for name, a, size in (("command", command, 3 * b), ("law", law, None)):
            if problem := find_vector_problem(a, size):
                raise ShapeError(f"bind_platform: {name} {problem}")
        kernels.bind_platform(self.impedance_data.arrays, law, command)

    def complete_advance(self) -> None:
        """:meth:`advance` if a deferred one is pending (a loop that ends after a physics step)."""
        if self.impedance_data.state[kernels.STATE_ADVANCE_PENDING]:
            self.advance()

    def defer_advance(self) -> None:
        """From now on :meth:`advance` is done by the next step first (a loop that does not call it: one call less
        per step); call :meth:`advance` before reading ξ_d between a step and the next one."""
        self.impedance_data.state[kernels.STATE_DEFER_ADVANCE] = 1


def compute_object_force(wrench_force: np.ndarray, acc: np.ndarray, carried_mass: np.ndarray,
                         gravity: np.ndarray) -> np.ndarray:
    """f* = W_f + m_c (g − a) [N] (..., N, 3): the sensor force less what the carried bodies (tool, grip) of mass
    m_c (N,) [kg] take, with the scene's gravity g (3,) [m/s²] and the grips' accelerations a [m/s²]."""
    return wrench_force + np.asarray(carried_mass)[:, None] * (np.asarray(gravity, float) - acc)
