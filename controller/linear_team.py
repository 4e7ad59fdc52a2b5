"""Any :class:`~controller.team.TeamController` on a team model in numpy (no engine): the paper's linear model, or the
same impedance-controlled grip points holding an elastic object.

The plant is linear in x between steps and stepped exactly over each step h with its inputs held
(x_{k+1} = Φ x_k + Γ w_k, Φ = e^{Ah}, Γ = ∫₀ʰ e^{As} ds B); the controller is called every
``compute_update_period(rate_hz, h)`` steps and its u held in between, as in the 1 kHz loop. Two plants:

- ``object_stiffness=None``: the paper's linear model as printed, eq. 14, ẋ = A x + B u (:mod:`controller.model`),
  with the quasi-static wrist force of eq. 7, f°_i = K (ξ_d,i − ξ_i). Its relative motions have no stiffness at all
  (every robot feels only the mean spring force), so its f° is a formation-error proxy: the LQR's ≈ 0.18 N.
- ``object_stiffness=k`` [N/m]: every grip point its own impedance (eq. 1, M ξ̈_i + D (ξ̇_i − ξ̇_d,i) +
  K (ξ_i − ξ_d,i) = f_d,i − f°_i) and the object a massless network of springs (stiffness k, damping
  ``object_damping`` c [N·s/m]) along the team's rigid edges, rest lengths those of x0: an edge (i, j) of length ℓ
  carries the tension T = k (ℓ − ℓ₀) + c ℓ̇ (+ = stretch), so robot i exerts f°_i = −T ê_ij on it and robot j
  +T ê_ij. The spring forces are held over a step (explicit): keep h √(2k/M) ≲ 0.2. This is what the simulator's
  bar is (its axial spring: 2e5 N/m, 200 N·s/m), without the bar's mass, its yaw joints' freedom to turn sideways
  being replaced by springs on every edge; the internal force it gives is the physical one (≈ K/2 × the error of the
  desired formation; the LQR's ≈ 12 N).

What the controller observes: x_i = [ξ_d,i ; ξ_i ; ξ̇_i]; the wrench [f°_i ; 0]; f_int,i = f°_i − mean_j f°_j
(eq. 6); f_edge = ½ (f_int,j − f_int,i)·e_ij (+ = stretch); platform pose and velocity zero.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from controller.baselines.leader_follower import build_single_robot_model
from controller.formation import compute_formation_error
from controller.model import DIM, INPUT_PER_ROBOT, STATE_PER_ROBOT, build_team_model
from controller.team import (
    TeamController,
    TeamDescription,
    TeamObservation,
    check_input,
    compute_update_period,
)
from coopsim.checks import check_number, check_shape
from coopsim.errors import SimulationError


@dataclass(frozen=True, eq=False)
class TeamTrajectory:
    """A run on the linear model: ``t`` (T,) [s], ``x`` (T, N, 9), ``u`` (T, N, 6) (the input held from t_k),
    ``f_int`` (T, N, 3) [N], ``f_edge`` (T, E) [N], ``edges`` (E, 2), ``goal`` (N, 3) [m]."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    f_int: np.ndarray
    f_edge: np.ndarray
    edges: np.ndarray
    goal: np.ndarray

    @property
    def xi(self) -> np.ndarray:
        """ξ (T, N, 3) [m]."""
        return self.x[:, :, DIM : 2 * DIM]

    @property
    def xi_d(self) -> np.ndarray:
        """ξ_d (T, N, 3) [m]."""
        return self.x[:, :, :DIM]

    def formation_error(self) -> float:
        """max |‖ξ_i − ξ_j‖ − initial length| over time and edges [m]."""
        return compute_formation_error(self.xi, self.edges)

    def goal_error(self) -> np.ndarray:
        """Per robot |ξ_i − goal_i| at the end [m]."""
        return np.linalg.norm(self.xi[-1] - self.goal, axis=-1)

    def time_to_goal(self, tol: float = 0.01) -> float | None:
        """The first time after which every robot stays within ``tol`` [m] of its goal (None if never)."""
        inside = np.all(np.linalg.norm(self.xi - self.goal, axis=-1) <= tol, axis=1)
        if not inside[-1]:
            return None
        outside = np.flatnonzero(~inside)
        return float(self.t[outside[-1] + 1]) if outside.size else float(self.t[0])


def discretise(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Φ = e^{Ah}, Γ = ∫₀ʰ e^{As} ds B (zero-order hold), from one matrix exponential."""
    n, m = B.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = A * h, B * h
    E = scipy.linalg.expm(big)
    return E[:n, :n], E[:n, n:]


def _edge_operator(edges: np.ndarray, n: int, cols) -> np.ndarray:
    """(3E × n_cols): row block k gives v_j − v_i of edge k = (i, j) for the per-robot 3-vectors at ``cols(r)``."""
    out = np.zeros((DIM * len(edges), n))
    for k, (i, j) in enumerate(edges):
        out[DIM * k : DIM * k + DIM, cols(j)] = np.eye(DIM)
        out[DIM * k : DIM * k + DIM, cols(i)] = -np.eye(DIM)
    return out


def simulate_team_controller(controller: TeamController, team: TeamDescription, x0, duration: float, *,
                             object_stiffness: float | None = None, object_damping: float = 0.0) -> TeamTrajectory:
    """Run ``controller`` on a model of ``team`` from ``x0`` ((N, 9) or (9N,)) for ``duration`` [s] with the step
    ``team.dt``: the paper's linear model, or with ``object_stiffness`` [N/m] (and ``object_damping`` [N·s/m]) the
    elastic object (see the module docstring). Raises ShapeError/ConfigError (naming the controller) if u has the
    wrong shape or is not finite, SimulationError if the state diverges (|x| > 1e6)."""
    n, e = team.n_robots, len(team.edges)
    h = team.dt
    duration = check_number(duration, "duration [s]", 0.0, strict=True)
    x = check_shape(np.reshape(x0, -1), (STATE_PER_ROBOT * n,), "x0").copy()
    elastic = object_stiffness is not None
    model = build_team_model(team.imp_M, team.imp_D, team.imp_K, n)
    nx, nu = STATE_PER_ROBOT * n, INPUT_PER_ROBOT * n
    if elastic:
        k_obj = check_number(object_stiffness, "object_stiffness [N/m]", 0.0, strict=True)
        c_obj = check_number(object_damping, "object_damping [N·s/m]", 0.0)
        A1, B1 = build_single_robot_model(team.imp_M, team.imp_D, team.imp_K)
        A, B = np.kron(np.eye(n), A1), np.kron(np.eye(n), B1)
    else:
        A, B = model.A, model.B
    Phi, Gamma = discretise(A, B, h)
    period = compute_update_period(controller.rate_hz, h, controller.name)
    n_steps = int(round(duration / h))
    # the read-outs as matrices: f° = S x (paper), the edges' ξ_j − ξ_i = Dξ x, ξ̇_j − ξ̇_i = Dv x, and
    # f_int,j − f_int,i = Df f_int, so that one step is a few matmuls
    S = np.zeros((DIM * n, nx))
    for i in range(n):
        S[DIM * i : DIM * i + DIM, model.xi_d_index(i)] = team.imp_K
        S[DIM * i : DIM * i + DIM, model.xi_index(i)] = -team.imp_K
    P = np.eye(DIM * n) - np.kron(np.full((n, n), 1.0 / n), np.eye(DIM))
    Df = _edge_operator(team.edges, DIM * n, lambda r: slice(DIM * r, DIM * r + DIM))
    Dxi = _edge_operator(team.edges, nx, model.xi_index)
    Dv = _edge_operator(team.edges, nx, model.xi_dot_index)
    f_cols = np.concatenate([model.f_d_input_index(i) for i in range(n)])
    rest = np.linalg.norm((Dxi @ x).reshape(e, DIM), axis=1)

    ts = np.arange(n_steps + 1) * h
    xs = np.empty((n_steps + 1, nx))
    us = np.empty((n_steps + 1, nu))
    fis = np.empty((n_steps + 1, DIM * n))
    fes = np.empty((n_steps + 1, e))
    controller.reset(team)
    u = np.zeros(nu)
    w = np.zeros(nu)  # the plant's input: u, less f° in the f_d channel for the elastic object
    zeros3 = np.zeros(3)
    zeros3.setflags(write=False)
    zeros_torque = np.zeros((n, 3))
    ei, ej = team.edges[:, 0], team.edges[:, 1]
    for k in range(n_steps + 1):
        d = (Dxi @ x).reshape(e, DIM)
        length = np.sqrt(np.einsum("ek,ek->e", d, d))
        if elastic:
            unit = d / length[:, None]
            tension = k_obj * (length - rest) + c_obj * np.einsum("ek,ek->e", unit, (Dv @ x).reshape(e, DIM))
            f3 = np.zeros((n, DIM))
            np.add.at(f3, ei, -tension[:, None] * unit)
            np.add.at(f3, ej, tension[:, None] * unit)
            f = f3.reshape(-1)
        else:
            f = S @ x
        f_int = P @ f
        f_edge = 0.5 * np.einsum("ek,ek->e", (Df @ f_int).reshape(e, DIM), d) / length
        xs[k], fis[k], fes[k] = x, f_int, f_edge
        if k % period == 0:
            obs_x = x.reshape(n, STATE_PER_ROBOT).copy()
            wrench = np.concatenate([f.reshape(n, DIM), zeros_torque], axis=1)
            f_int = f_int.reshape(n, DIM)
            for arr in (obs_x, wrench, f_int, f_edge):
                arr.setflags(write=False)
            obs = TeamObservation(t=float(ts[k]), x=obs_x, wrench=wrench, f_int=f_int, f_edge=f_edge,
                                  platform_pose=zeros3, platform_velocity=zeros3)
            u = check_input(controller.compute_input(obs), n, controller.name).reshape(-1).copy()
        us[k] = u
        if k == n_steps:
            break
        w[:] = u
        if elastic:
            w[f_cols] -= f
        x = Phi @ x + Gamma @ w
        if k % 100 == 0 and not np.abs(x).max() < 1e6:
            raise SimulationError(f"controller {controller.name!r}: the model diverged by t = {ts[k + 1]:.3f} s "
                                  "(|x| > 1e6)")
    if not np.abs(x).max() < 1e6:
        raise SimulationError(f"controller {controller.name!r}: the model diverged (|x| > 1e6)")
    T = n_steps + 1
    return TeamTrajectory(t=ts, x=xs.reshape(T, n, STATE_PER_ROBOT), u=us.reshape(T, n, INPUT_PER_ROBOT),
                          f_int=fis.reshape(T, n, DIM), f_edge=fes, edges=team.edges, goal=team.goal)
