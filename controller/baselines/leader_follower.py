"""``leader_follower``: the leader runs its own LQR to its goal; the others track its measured grip point.

Leader–follower formation control (Desai, Ostrowski & Kumar, "Modeling and control of formations of nonholonomic
mobile robots", IEEE T-RA 17(6):905–908, 2001; for cooperative carrying, Kosuge et al.'s leader–follower
manipulators, e.g. Hirata & Kosuge, ICRA 2000). The leader L (``leader``, default robot 0) is one
impedance-controlled grip point, x_L = [ξ_d,L ; ξ_L ; ξ̇_L] with ẋ_L = A₁ x_L + B₁ u_L (eq. 14 for one robot:
M ξ̈ = −D ξ̇ + D ξ̇_d + f_d + K (ξ_d − ξ)), and runs the LQR of that model, u_L = −K_L (x_L − x_e,L), with
Q = diag(q_position I3 on ξ_d, q_position I3 on ξ, q_velocity I3), R = diag(r_velocity I3, r_force I3).
Every follower i tracks the leader's *measured* grip point with its offset in the formation, turned by ψ(t):

    ξ_ref,i = ξ_L + R_z(ψ(t) − ψ_g) o_i,     o_i = goal_i − goal_L        (the goal's offsets)
    ξ̇_d,i = ξ̇_L + ψ̇ e_z × R_z(ψ − ψ_g) o_i + k_follow (ξ_ref,i − ξ_d,i),   f_d,i = 0

The turn ψ(t) goes from the start's yaw to the goal's ψ_g as a critically damped second-order response with time
constant τ = ``turn_time`` (ψ − ψ_g = (ψ₀ − ψ_g)(1 + t/τ) e^{−t/τ}, starting at rest). The followers' desired
points thus trail the leader's actual one: the formation error is the leader's impedance lag (≈ M/D × its
speed) plus the tracking lag 1/k_follow — the classic weakness this baseline stands for. The goal must be a planar
rigid motion of the home formation (to 1 mm); otherwise reset raises ConfigError.

Gains: ``q_position`` [1/m²], ``q_velocity`` [s²/m²], ``r_velocity`` [s²/m²], ``r_force`` [1/N²] (the leader's LQR),
``k_follow`` [1/s], ``turn_time`` [s], ``rate_hz`` [1/s] (0: every physics step). Defaults r_velocity = 25, k_follow =
5 1/s, turn_time = 1 s, 100 Hz, tuned in MuJoCo on the ideal paper_bar/paper_free runs (``python -m
experiments.tune_baselines``): r_velocity sets the leader's start-up velocity step and so the start-up spike against
the pace; 25 gives the smallest spike that still reaches the goal within the relaxed design's pace (+ 25 %). What
was tried, with the figures: ``docs/baselines.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.baselines.common import check_rate, rate_or_none
from controller.compiled import CompiledTeamController, ControlKernel
from controller.formation import fit_planar_pose, fit_rigid_goal, rotation_z, wrap_angle
from controller.lqr import design_lqr
from controller.model import DIM, INPUT_PER_ROBOT, STATE_PER_ROBOT
from controller.team import TeamDescription, TeamObservation
from coopsim.checks import check_integer, check_number
from coopsim.errors import ConfigError

GOAL_TOL = 1e-3
"""Largest residual [m] of the goal as a rigid motion of the home formation."""


@dataclass(frozen=True)
class LeaderFollowerParams:
    """``leader``: the leader's index; its LQR weights ``q_position``, ``q_velocity``, ``r_velocity``, ``r_force``;
    the followers' ``k_follow`` [1/s]; the formation's ``turn_time`` [s]; ``rate_hz`` [1/s] (0: every step)."""

    leader: int = 0
    q_position: float = 1.0
    q_velocity: float = 1.0
    r_velocity: float = 25.0
    r_force: float = 1.0
    k_follow: float = 5.0
    turn_time: float = 1.0
    rate_hz: float = 100.0

    def __post_init__(self) -> None:
        check_integer(self.leader, "leader_follower.leader", 0)
        for name in ("q_position", "q_velocity", "r_velocity", "r_force", "turn_time"):
            check_number(getattr(self, name), f"leader_follower.{name}", 0.0, strict=True)
        check_number(self.k_follow, "leader_follower.k_follow [1/s]", 0.0, strict=True)
        check_rate(self.rate_hz, "leader_follower")


def build_single_robot_model(M: np.ndarray, D: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A₁ (9 × 9), B₁ (9 × 6) of one impedance-controlled grip point (eq. 14 with N = 1)."""
    M_inv = np.linalg.inv(M)
    A = np.zeros((STATE_PER_ROBOT, STATE_PER_ROBOT))
    A[3:6, 6:9] = np.eye(DIM)
    A[6:9, 0:3], A[6:9, 3:6], A[6:9, 6:9] = M_inv @ K, -M_inv @ K, -M_inv @ D
    B = np.zeros((STATE_PER_ROBOT, INPUT_PER_ROBOT))
    B[0:3, 0:3] = np.eye(DIM)
    B[6:9, 0:3], B[6:9, 3:6] = M_inv @ D, M_inv
    return A, B


class LeaderFollowerController(CompiledTeamController):
    """See the module docstring. :meth:`compute_input` is the reference; the loop runs :meth:`compile_kernel`'s
    kernel (:func:`controller.baselines.kernels.leader_follower_update`, the same bits:
    tests/test_compiled_controllers.py)."""

    Params = LeaderFollowerParams

    def __init__(self, params: LeaderFollowerParams | None = None) -> None:
        self.params = params or LeaderFollowerParams()
        self.name = "leader_follower"
        self.rate_hz = rate_or_none(self.params.rate_hz)
        self.K_leader: np.ndarray | None = None

    def reset(self, team: TeamDescription) -> None:
        p = self.params
        n, L = team.n_robots, p.leader
        if L >= n:
            raise ConfigError(f"leader_follower.leader {L} is not a robot of this team (0..{n - 1})")
        A, B = build_single_robot_model(team.imp_M, team.imp_D, team.imp_K)
        Q = np.diag([p.q_position] * 6 + [p.q_velocity] * 3)
        R = np.diag([p.r_velocity] * 3 + [p.r_force] * 3)
        self.K_leader = design_lqr(A, B, Q, R).K
        self.x_e_leader = team.x_e[STATE_PER_ROBOT * L : STATE_PER_ROBOT * (L + 1)]
        goal = fit_rigid_goal(team.home, team.goal, GOAL_TOL, "leader_follower")
        self._yaw_goal = goal.yaw
        self._offsets = team.goal - team.goal[L]
        self._shape = team.goal - team.goal.mean(axis=0)
        self._followers = np.array([i for i in range(n) if i != L])
        self._yaw0: float | None = None  # ψ₀ − ψ_g, at the first update
        self._t0 = 0.0

    def compute_turn(self, t: float) -> tuple[float, float]:
        """ψ(t) − ψ_g [rad] and ψ̇(t) [rad/s] of the critically damped turn."""
        tau = self.params.turn_time
        s = (t - self._t0) / tau
        decay = math.exp(-s)
        return self._yaw0 * (1.0 + s) * decay, -self._yaw0 * s * decay / tau

    def compute_input(self, obs: TeamObservation) -> np.ndarray:
        L, x = self.params.leader, obs.x
        if self._yaw0 is None:
            self._yaw0 = wrap_angle(fit_planar_pose(x[:, :DIM], self._shape).yaw)
            self._t0 = obs.t
        u = np.zeros((len(x), INPUT_PER_ROBOT))
        u[L] = self.K_leader @ (self.x_e_leader - x[L])
        yaw, yaw_rate = self.compute_turn(obs.t)
        arm = self._offsets[self._followers] @ rotation_z(yaw).T
        ref = x[L, DIM : 2 * DIM] + arm
        v = self.params.k_follow * (ref - x[self._followers, :DIM]) + x[L, 2 * DIM :]
        v[:, 0] -= yaw_rate * arm[:, 1]  # + ψ̇ e_z × arm
        v[:, 1] += yaw_rate * arm[:, 0]
        u[self._followers, :DIM] = v
        return u

    def compile_kernel(self) -> ControlKernel:
        """The compiled update from a fresh turn (after :meth:`reset`)."""
        if self.K_leader is None:
            raise ConfigError("leader_follower: reset(team) must come before compile_kernel")
        # numba: imported with the first compiled run, not with the registry
        from controller.baselines import kernels

        setup = np.zeros(3)
        setup[[kernels.LF_LEADER, kernels.LF_K_FOLLOW, kernels.LF_TURN_TIME]] = \
            self.params.leader, self.params.k_follow, self.params.turn_time
        args = (setup, np.array(self.K_leader, float), np.array(self.x_e_leader, float),
                np.array(self._offsets[self._followers], float), np.array(self._shape, float), np.zeros(3))
        return ControlKernel(kernels.leader_follower_update, args, "leader_follower_update")
