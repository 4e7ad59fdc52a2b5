"""``rigid``: object-centric control — the desired grip points move as one rigid body.

The formation's desired pose p = (c_x, c_y, c_z, ψ) (centroid [m], yaw about the vertical [rad]) is a virtual rigid
body with double-integrator dynamics p̈ = a, a = −K_p [p − p_g ; ṗ], K_p the LQR gain of that double integrator for
Q = diag(q_position I3, q_yaw, q_rate I4), R = r_accel I4 (Kalman 1960; the object-level motion of, e.g., Schneider
& Cannon, "Object impedance control for cooperative manipulation", IEEE T-RA 8(3), 1992, with the object's
dynamics replaced by this reference). It starts at rest at the pose of the first observed desired grip points and
ends at the goal's pose p_g. The desired grip points are its rigid image of the formation's shape s (the goal's,
expressed in its own frame):

    ξ_ref,i(t) = c(t) + R_z(ψ(t)) (s_i − s̄),       ξ̇_ref,i = ċ + ψ̇ e_z × R_z(ψ)(s_i − s̄)
    ξ̇_d,i = ξ̇_ref,i + k_anchor (ξ_ref,i − ξ_d,i),  f_d,i = 0  (or −m_o g / N with ``compensate_weight``)

k_anchor [1/s] keeps the loop's integrated ξ_d on the rigid image (Euler and hold errors). The reference is exact
in time (p(t) = e^{A_cl t} p(0), no integration), so the formation of the ξ_d is rigid by construction: the limit
q̄ → ∞ of the paper's relaxation (eq. 22), as a controller. The grip points follow through the impedance.

The impedance layer already feeds the object's weight forward (f = f* − f_motion/N, eq. 2), so f_d = 0 compensates
the weight only; ``compensate_weight`` adds −m_o g/N to f_d for a layer that does not.
The goal must be a planar rigid motion of the home formation (to 1 mm); otherwise reset raises ConfigError.

Gains: ``q_position`` [1/m²], ``q_yaw`` [1/rad²], ``q_rate`` [s²/m², s²/rad²], ``r_accel`` [s⁴/m², s⁴/rad²],
``k_anchor`` [1/s], ``rate_hz`` [1/s] (0: every physics step). Per axis the LQR gives p̈ = −k₁ (p − p_g) − k₂ ṗ with
k₁ = √(q/r), k₂ = √(q_rate/r + 2 k₁); the defaults make k₁ = 0.16 1/s², k₂ = 0.80 1/s (ω ≈ 0.4 rad/s, damping 1):
the paper's 3.8 m and 90° in ≈ 20 s, the pace of the relaxed gain's ``fast`` preset; k_anchor = 2 1/s.
``rate_hz`` = 100: the reference is exact in time, so holding it between updates changes little and costs the loop
less. Tuning, with the figures: ``docs/baselines.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from controller.baselines.common import check_rate, rate_or_none
from controller.compiled import CompiledTeamController, ControlKernel
from controller.formation import fit_planar_pose, fit_rigid_goal, rotation_z, wrap_angle
from controller.lqr import design_lqr
from controller.model import DIM, INPUT_PER_ROBOT
from controller.team import TeamDescription, TeamObservation, compute_update_period
from coopsim.checks import check_number
from coopsim.errors import ConfigError

#: the pose's coordinates: centroid x, y, z [m] and yaw [rad]
POSE = 4
#: largest residual [m] of the goal as a rigid motion of the home formation
GOAL_TOL = 1e-3


@dataclass(frozen=True)
class RigidParams:
    """LQR weights of the formation's pose: ``q_position`` [1/m²], ``q_yaw`` [1/rad²], ``q_rate`` on its rates,
    ``r_accel`` on its accelerations; ``k_anchor`` [1/s]; ``compensate_weight``; ``rate_hz`` [1/s] (0: every step)."""

    q_position: float = 0.0256
    q_yaw: float = 0.0256
    q_rate: float = 0.32
    r_accel: float = 1.0
    k_anchor: float = 2.0
    compensate_weight: bool = False
    rate_hz: float = 100.0

    def __post_init__(self) -> None:
        for name in ("q_position", "q_yaw", "q_rate", "r_accel"):
            check_number(getattr(self, name), f"rigid.{name}", 0.0, strict=True)
        check_number(self.k_anchor, "rigid.k_anchor [1/s]", 0.0)
        if not isinstance(self.compensate_weight, bool):
            raise ConfigError(f"rigid.compensate_weight must be true or false; received {self.compensate_weight!r}")
        check_rate(self.rate_hz, "rigid")


def design_pose_gain(params: RigidParams) -> np.ndarray:
    """K_p (4 × 8) of the pose's double integrator, state [p − p_g ; ṗ], by the LQR."""
    A = np.zeros((2 * POSE, 2 * POSE))
    A[:POSE, POSE:] = np.eye(POSE)
    B = np.vstack([np.zeros((POSE, POSE)), np.eye(POSE)])
    Q = np.diag([params.q_position] * 3 + [params.q_yaw] + [params.q_rate] * POSE)
    return design_lqr(A, B, Q, params.r_accel * np.eye(POSE)).K


class RigidController(CompiledTeamController):
    """See the module docstring. :meth:`compute_input` is the reference; the loop runs :meth:`compile_kernel`'s
    kernel (:func:`controller.baselines.kernels.rigid_update`, the same bits: tests/test_compiled_controllers.py)."""

    Params = RigidParams

    def __init__(self, params: RigidParams | None = None) -> None:
        self.params = params or RigidParams()
        self.name = "rigid"
        self.rate_hz = rate_or_none(self.params.rate_hz)
        K = design_pose_gain(self.params)
        A = np.zeros((2 * POSE, 2 * POSE))
        A[:POSE, POSE:] = np.eye(POSE)
        A[POSE:, :] = -K
        self._A_cl = A
        self._transitions: dict[float, np.ndarray] = {}
        self.team: TeamDescription | None = None

    def reset(self, team: TeamDescription) -> None:
        self.team = team
        goal = fit_rigid_goal(team.home, team.goal, GOAL_TOL, "rigid")
        self._shape = team.goal - team.goal.mean(axis=0)  # the body's points in its own frame at the goal yaw
        self._yaw_goal = goal.yaw
        self._goal = np.array([*goal.centroid, goal.yaw])
        self._s: np.ndarray | None = None  # [p − p_g ; ṗ] at time self._t, set at the first update
        self._t = 0.0
        self._f_d = np.zeros(DIM)
        if self.params.compensate_weight:
            self._f_d = -team.object_mass * np.asarray(team.gravity) / team.n_robots

    def advance_pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The reference pose p(t) (4,) and its rate ṗ(t) (4,): s(t) = e^{A_cl (t − t_last)} s(t_last), exact; the
        transition matrix of each distinct interval is computed once (one per run at a fixed rate)."""
        dt = round(t - self._t, 12)
        if dt:
            Phi = self._transitions.get(dt)
            if Phi is None:
                Phi = self._transitions[dt] = scipy.linalg.expm(self._A_cl * dt)
            self._s, self._t = Phi @ self._s, t
        return self._s[:POSE] + self._goal, self._s[POSE:]

    def compute_input(self, obs: TeamObservation) -> np.ndarray:
        xi_d = obs.x[:, :DIM]
        if self._s is None:  # start at rest at the pose of the desired grip points
            start = fit_planar_pose(xi_d, self._shape)
            # the yaw relative to the goal's shape, unwrapped so that the turn is the short way (|Δψ| ≤ π)
            p0 = np.array([*start.centroid, self._yaw_goal + start.yaw]) - self._goal
            p0[3] = wrap_angle(p0[3])
            self._s, self._t = np.concatenate([p0, np.zeros(POSE)]), obs.t
        p, p_dot = self.advance_pose(obs.t)
        R = rotation_z(p[3] - self._yaw_goal)
        arm = self._shape @ R.T  # R_z(ψ − ψ_g)(s_i − s̄)
        ref = p[:DIM] + arm
        u = np.empty((len(arm), INPUT_PER_ROBOT))
        v = u[:, :DIM]
        v[:] = self.params.k_anchor * (ref - xi_d) + p_dot[:DIM]
        v[:, 0] -= p_dot[3] * arm[:, 1]  # + ψ̇ e_z × arm
        v[:, 1] += p_dot[3] * arm[:, 0]
        u[:, DIM:] = self._f_d
        return u

    def compile_kernel(self) -> ControlKernel:
        """The compiled update from a fresh reference (after :meth:`reset`); its transition matrix is
        :meth:`advance_pose`'s for the update interval, which the kernel's updates must keep."""
        team = self.team
        if team is None:
            raise ConfigError("rigid: reset(team) must come before compile_kernel")
        # numba: imported with the first compiled run, not with the registry
        from controller.baselines import kernels

        interval = round(compute_update_period(self.rate_hz, team.dt, self.name) * team.dt, 12)
        transition = self._transitions.get(interval)
        if transition is None:
            transition = self._transitions[interval] = scipy.linalg.expm(self._A_cl * interval)
        setup = np.zeros(3)
        setup[[kernels.RIGID_K_ANCHOR, kernels.RIGID_YAW_GOAL, kernels.RIGID_INTERVAL]] = \
            self.params.k_anchor, self._yaw_goal, interval
        args = (setup, np.array(self._goal, float), np.array(self._shape, float), np.array(self._f_d, float),
                np.array(transition, float), np.zeros(2 * POSE), np.zeros(2))
        return ControlKernel(kernels.rigid_update, args, "rigid_update")
