"""Cartesian impedance of every arm by inverse-dynamics feedback linearisation on the Pinocchio model (paper eq. 1).

Each arm's grip point ξ_i is made to behave as the impedance (NOTES §1)

    M ξ̈_i + D (ξ̇_i − ξ̇_d,i) + K (ξ_i − ξ_d,i) = f_d,i − f_i,     f_i = f*_i − f_motion / N

where f*_i is the force arm i exerts on the object (its wrist sensor, less the weight of the tool beyond the sensor)
and f_motion = −m_o g (the object's weight, fed forward). The orientation of each grip point is held fixed relative to
the platform's yaw by a rotational impedance (an acceleration-level PD), and the arm's redundancy by a posture term.

The Pinocchio model is the platform and the arms without the object; the object enters only through the measured wrench
W*_i = (f*_i, m*_i) at the grip point. With the platform acceleration q̈_p taken as known (estimated), the arm rows of
M q̈ + h = τ − Σ J_iᵀ W*_i are M_aa q̈_a + [M_ap q̈_p + h]_a = τ_a − J_aᵀ W*. The commanded grip-point accelerations
ẍ* = (a_lin, α) (6N) are realised exactly by

    q̈* = J⁺ (ẍ* − c) + (I − J⁺J) q̈_0,    τ = M_aa q̈* + [M_ap q̈_p + h]_a + J_aᵀ W*

with J = J_a the block-diagonal Jacobian of all grip points on all arm joints (6N × 7N), c = J̇v + J_p q̈_p the drift
acceleration (Pinocchio's classical acceleration for q̈_a = 0), J⁺ = Jᵀ(JJᵀ)⁻¹ and q̈_0 = −k_n (q − q_home) − d_n q̇
the posture acceleration. All arms are solved as one block-diagonal system (one LAPACK call, no Python loop over
arms' algebra). Torques are clipped to the actuator limits; the number of clipped entries is counted.

Frames: every vector is in the world frame; Jacobians and accelerations are LOCAL_WORLD_ALIGNED (linear part first).
Units: [m], [m/s], [m/s²], [rad], [N], [N·m], [kg].
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv

from controller.errors import ConfigError, ShapeError, SimulationError

GRAVITY = np.array([0.0, 0.0, -9.81])  # [m/s²], MuJoCo's and Pinocchio's default

# flat indices of the skew part of a 3×3 matrix: vee(E − Eᵀ) = (E21 − E12, E02 − E20, E10 − E01)
_VEE_PLUS = np.array([7, 2, 3])
_VEE_MINUS = np.array([5, 6, 1])


@dataclass(frozen=True)
class ImpedanceGains:
    """Gains of the impedance layer besides the translational M, D, K of the design.

    ``rot_stiffness`` [1/s²] and ``rot_damping`` [1/s] act on the orientation error as angular accelerations
    (α = −k_r φ − d_r (ω − ω_d)); ``null_stiffness`` [1/s²] and ``null_damping`` [1/s] pull the joints to their home
    posture in the null space of the grip-point task; ``jacobian_damping`` regularises JJᵀ (dimensionless, ≪ 1).
    """

    rot_stiffness: float = 400.0
    rot_damping: float = 40.0
    null_stiffness: float = 25.0
    null_damping: float = 10.0
    jacobian_damping: float = 1e-8

    def __post_init__(self) -> None:
        for name in ("rot_stiffness", "rot_damping", "null_stiffness", "null_damping", "jacobian_damping"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ConfigError(f"ImpedanceGains.{name} must be finite and >= 0; received {value}")


@dataclass(frozen=True)
class ArmLayout:
    """Where each of the N arms lives in the Pinocchio model, and what hangs beyond its wrist sensor.

    ``ee_frames`` (N,) Pinocchio frame ids of the grip points; ``q_index``/``v_index`` (N, J) the arms' joints in
    Pinocchio's q and v; ``platform_v_index`` (P,) the platform's dofs in v. ``sensor_offset`` (N, 3) is the sensor
    site's position relative to the grip point and ``tool_com_offset`` (N, 3) the centre of mass of the bodies beyond
    the tool body (beyond the sensor, in the Pinocchio model) relative to the grip point, both in the grip-point frame
    [m]; ``tool_mass`` (N,) its mass [kg]; ``grip_mass`` (N,) [kg] the bodies beyond the tool that are neither in the
    Pinocchio model nor part of the object (a grip body on a passive hinge): their weight is compensated in the
    torques but not counted as force on the object.
    ``home_rotation`` (N, 3, 3) is each grip frame's orientation relative to the platform's yaw frame at home, and
    ``q_home`` (N, J) the home posture [rad]. ``torque_limit`` (N, J) [N·m].
    """

    ee_frames: tuple[int, ...]
    q_index: np.ndarray
    v_index: np.ndarray
    platform_v_index: np.ndarray
    sensor_offset: np.ndarray
    tool_com_offset: np.ndarray
    tool_mass: np.ndarray
    home_rotation: np.ndarray
    q_home: np.ndarray
    torque_limit: np.ndarray
    grip_mass: np.ndarray | None = None

    @property
    def n_robots(self) -> int:
        return len(self.ee_frames)

    @property
    def n_arm_joints(self) -> int:
        return int(self.q_index.shape[1])

    def __post_init__(self) -> None:
        n = len(self.ee_frames)
        j = np.asarray(self.q_index).shape[-1]
        if self.grip_mass is None:
            object.__setattr__(self, "grip_mass", np.zeros(n))
        expected = {
            "q_index": (n, j), "v_index": (n, j), "sensor_offset": (n, 3), "tool_com_offset": (n, 3),
            "tool_mass": (n,), "grip_mass": (n,), "home_rotation": (n, 3, 3), "q_home": (n, j), "torque_limit": (n, j),
        }
        for name, shape in expected.items():
            got = np.shape(getattr(self, name))
            if got != shape:
                raise ShapeError(f"ArmLayout.{name} must have shape {shape}; received {got}")


@dataclass
class ArmState:
    """Grip-point kinematics of all arms at the current state (filled in place by :meth:`ImpedanceLayer.update`)."""

    xi: np.ndarray  # (N, 3) [m]
    xi_dot: np.ndarray  # (N, 3) [m/s]
    omega: np.ndarray  # (N, 3) [rad/s]
    rotation: np.ndarray  # (N, 3, 3) grip frame → world
    q_arm: np.ndarray  # (N·J,) [rad]
    v_arm: np.ndarray  # (N·J,) [rad/s]


@dataclass
class ImpedanceLayer:
    """The impedance law of all arms on one Pinocchio model; preallocated, call :meth:`update` then :meth:`torques`.

    ``M``, ``D``, ``K`` are the 3 × 3 translational impedance [kg], [N·s/m], [N/m]; ``payload_mass`` [kg] is the mass
    of the object whose weight is fed forward as f_motion = −m_o g (0 without an object).
    """

    model: pin.Model
    layout: ArmLayout
    M: np.ndarray
    D: np.ndarray
    K: np.ndarray
    payload_mass: float = 0.0
    gains: ImpedanceGains = field(default_factory=ImpedanceGains)

    def __post_init__(self) -> None:
        for name in ("M", "D", "K"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (3, 3) or not np.all(np.isfinite(value)):
                raise ShapeError(f"impedance {name} must be a finite 3x3 matrix; received shape {value.shape}")
            setattr(self, name, value)
        if not (np.isfinite(self.payload_mass) and self.payload_mass >= 0):
            raise ConfigError(f"payload_mass must be finite and >= 0 [kg]; received {self.payload_mass}")
        lay, model = self.layout, self.model
        n, nj, nv = lay.n_robots, lay.n_arm_joints, model.nv
        self.n, self.nj = n, nj
        self.data = model.createData()
        m_inv = np.linalg.inv(self.M)
        # a_lin = [f_d − f, ξ̇_d − ξ̇, ξ_d − ξ] @ G, G = [M⁻¹ ; M⁻¹D ; M⁻¹K]ᵀ stacked (9, 3)
        self._G = np.ascontiguousarray(np.vstack([m_inv.T, (m_inv @ self.D).T, (m_inv @ self.K).T]))
        arm_v = np.asarray(lay.v_index, dtype=int).ravel()
        self._arm_v, self._arm_q = arm_v, np.asarray(lay.q_index, dtype=int).ravel()
        self._platform_v = np.asarray(lay.platform_v_index, dtype=int)
        # symmetric gather of M_aa from crba's upper triangle, read through M.T (C-contiguous): M[r,c] = M.T[c,r]
        rows, cols = np.meshgrid(arm_v, arm_v, indexing="ij")
        self._m_flat = (np.maximum(rows, cols) * nv + np.minimum(rows, cols)).ravel()
        self._j_rows = np.zeros((6 * n, nv))  # all grip-point Jacobians stacked, (6N, nv)
        self._J = np.zeros((6 * n, n * nj))  # arm columns only: block-diagonal since arm i does not move ee j
        self._JJt = np.zeros((6 * n, 6 * n))
        self._M_aa = np.zeros((n * nj, n * nj))
        self._h = np.zeros(n * nj)
        self._a0 = np.zeros(nv)
        self._drift = np.zeros((n, 6))
        self._twist = np.zeros(6 * n)
        self._z = np.zeros((n, 9))
        self._b = np.zeros((n, 6))
        self._E = np.zeros((n, 3, 3))
        self._qdd0 = np.zeros(n * nj)
        self._tau = np.zeros(n * nj)
        self._tau_raw = np.zeros(n * nj)
        self._tmp = np.zeros(n * nj)
        self._lim = np.asarray(lay.torque_limit, float).ravel()
        self._q_home = np.asarray(lay.q_home, float).ravel()
        self._R0t = np.ascontiguousarray(np.transpose(lay.home_rotation, (0, 2, 1)))
        self._Rd_t = np.zeros((n, 3, 3))
        self._wrench = np.zeros((n, 6))
        self._offsets = np.zeros((2 * n, 3))
        self._cross_b = np.zeros((2 * n, 3))
        self._local = np.vstack([np.asarray(lay.sensor_offset, float), np.asarray(lay.tool_com_offset, float)])
        self._tool_weight = np.asarray(lay.tool_mass, float)[:, None] * GRAVITY  # (N, 3) [N]
        self._cross_b[n:] = self._tool_weight
        self._payload_share = (self.payload_mass / n) * GRAVITY  # −f_motion/N [N]
        self._grip_weight = np.asarray(lay.grip_mass, float)[:, None] * GRAVITY  # (N, 3) [N]
        self.state = ArmState(
            xi=np.zeros((n, 3)), xi_dot=np.zeros((n, 3)), omega=np.zeros((n, 3)), rotation=np.zeros((n, 3, 3)),
            q_arm=np.zeros(n * nj), v_arm=np.zeros(n * nj),
        )
        self.f_star = np.zeros((n, 3))  # force of each arm on the object [N] (world), for the internal forces
        self.clip_count = 0  # torque entries clipped so far
        self.clip_steps = 0  # steps with at least one clipped torque

    # --- the two phases of one control step -------------------------------------------------------------------

    def update(self, q: np.ndarray, v: np.ndarray, platform_acc: np.ndarray) -> ArmState:
        """Evaluate the model at (q, v) (Pinocchio order) with the platform acceleration ``platform_acc`` [m/s², rad/s²]."""
        model, data, st, n = self.model, self.data, self.state, self.n
        a0 = self._a0
        a0[self._platform_v] = platform_acc
        np.take(pin.rnea(model, data, q, v, a0), self._arm_v, out=self._h)  # [M_ap q̈_p + h]_a
        # rnea leaves neither the world placements nor the accelerations that frame queries read: one kinematics pass
        pin.forwardKinematics(model, data, q, v, a0)
        pin.computeJointJacobians(model, data)
        pin.crba(model, data, q)
        np.take(data.M.T, self._m_flat, out=self._M_aa.reshape(-1))
        lwa = pin.LOCAL_WORLD_ALIGNED
        j_rows, drift = self._j_rows, self._drift
        for i, fid in enumerate(self.layout.ee_frames):
            j_rows[6 * i : 6 * i + 6] = pin.getFrameJacobian(model, data, fid, lwa)
            drift[i] = pin.getFrameClassicalAcceleration(model, data, fid, lwa).vector
            h = pin.updateFramePlacement(model, data, fid).homogeneous
            st.xi[i] = h[:3, 3]
            st.rotation[i] = h[:3, :3]
        np.take(j_rows, self._arm_v, axis=1, out=self._J)
        np.matmul(j_rows, v, out=self._twist)
        tw = self._twist.reshape(n, 6)
        st.xi_dot[:] = tw[:, :3]
        st.omega[:] = tw[:, 3:]
        np.take(q, self._arm_q, out=st.q_arm)
        np.take(v, self._arm_v, out=st.v_arm)
        return st

    def set_wrist_wrenches(self, force: np.ndarray, torque: np.ndarray) -> np.ndarray:
        """Object wrench W*_i at the grip points from the wrist sensors' world-frame ``force``, ``torque`` (N, 3).

        The sensors read the force the arm exerts on everything beyond the sensor site, at that site. The wrench of
        what the Pinocchio model lacks, at the grip point, is the reading less the tool body's weight (its acceleration
        is neglected), with the moment moved to the grip point: W = (f_s + m_t g, m_s + (p_s − p_e) × f_s +
        (c_t − p_e) × m_t g); it enters the torques. The force on the object is f* = f_s + (m_t + m_grip) g; it is
        returned (N, 3) [N] and kept in :attr:`f_star`. Call after :meth:`update` (uses the grip frames' rotation).
        """
        n, w = self.n, self._wrench
        np.matmul(self.state.rotation, self._local.reshape(2, n, 3)[..., None], out=self._offsets.reshape(2, n, 3, 1))
        self._cross_b[:n] = force
        r, f = self._offsets, self._cross_b
        moment = _cross_rows(r, f)
        np.add(force, self._tool_weight, out=w[:, :3])
        np.add(torque, moment[:n], out=w[:, 3:])
        w[:, 3:] += moment[n:]
        np.add(w[:, :3], self._grip_weight, out=self.f_star)
        return self.f_star

    def torques(self, xi_d: np.ndarray, xi_dot_d: np.ndarray, f_d: np.ndarray, yaw: float, yaw_rate: float
                ) -> np.ndarray:
        """Arm torques (N·J,) [N·m], clipped, for the targets ξ_d, ξ̇_d, f_d (N, 3) and the platform yaw [rad], rate.

        Call after :meth:`update` and :meth:`set_wrist_wrenches`.
        """
        st, g, n = self.state, self.gains, self.n
        z, b = self._z, self._b
        # translational impedance: a_lin = M⁻¹ (f_d − f − D (ξ̇ − ξ̇_d) − K (ξ − ξ_d)), f = f* − f_motion/N
        np.subtract(f_d, self.f_star, out=z[:, 0:3])
        z[:, 0:3] -= self._payload_share
        np.subtract(xi_dot_d, st.xi_dot, out=z[:, 3:6])
        np.subtract(xi_d, st.xi, out=z[:, 6:9])
        np.matmul(z, self._G, out=b[:, :3])
        # rotational impedance about R_d = R_z(yaw) R_0: φ = ½ vee(E − Eᵀ), E = R R_dᵀ (sin θ · axis, world frame)
        c, s = np.cos(yaw), np.sin(yaw)
        rz_t = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        np.matmul(self._R0t, rz_t, out=self._Rd_t)
        np.matmul(st.rotation, self._Rd_t, out=self._E)
        e = self._E.reshape(n, 9)
        phi = np.take(e, _VEE_PLUS, axis=1)
        phi -= np.take(e, _VEE_MINUS, axis=1)
        alpha = b[:, 3:]
        np.multiply(phi, -0.5 * g.rot_stiffness, out=alpha)
        alpha -= g.rot_damping * st.omega
        alpha[:, 2] += g.rot_damping * yaw_rate
        b -= self._drift
        # q̈* = J⁺ (ẍ* − c − J q̈0) + q̈0 ;  τ = M_aa q̈* + h + Jᵀ W*
        qdd0, J = self._qdd0, self._J
        np.subtract(self._q_home, st.q_arm, out=qdd0)
        qdd0 *= g.null_stiffness
        qdd0 -= g.null_damping * st.v_arm
        rhs = b.reshape(-1) - J @ qdd0
        np.matmul(J, J.T, out=self._JJt)
        if g.jacobian_damping:
            self._JJt.flat[:: 6 * n + 1] += g.jacobian_damping
        _, y, info = dposv(self._JJt, rhs)
        if info != 0:
            raise SimulationError(f"the grip-point Jacobians are singular (LAPACK dposv info={info})")
        qdd = J.T @ y
        qdd += qdd0
        tau = self._tau_raw
        np.matmul(self._M_aa, qdd, out=tau)
        tau += self._h
        tau += J.T @ self._wrench.reshape(-1)
        out = self._tau
        np.clip(tau, -self._lim, self._lim, out=out)
        if np.abs(tau).max() > 0.0 and not np.array_equal(tau, out):
            clipped = int(np.count_nonzero(tau != out))
            self.clip_count += clipped
            self.clip_steps += 1
        return out


def _cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a × b of (k, 3) arrays in closed form (np.cross costs ~25 µs on small arrays)."""
    ax, ay, az = a[:, 0], a[:, 1], a[:, 2]
    bx, by, bz = b[:, 0], b[:, 1], b[:, 2]
    return np.stack([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx], axis=1)
