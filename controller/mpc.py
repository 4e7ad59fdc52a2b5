"""``mpc``: receding-horizon control on the team's linear model with the paper's cost, the limits as constraints.

Every update (``rate_hz``) it solves, over the horizon t_k = k h (h = 1 / rate_hz, k = 1..N, N h = ``horizon``),
with u held over each step (as the loop holds it) and x̃ = x − x_e,

    min_U  Σ_k h [ Σ_e (q̄ g_e(x_k))² + x̃_kᵀ Q x̃_k + u_{k−1}ᵀ R u_{k−1} ] + x̃_Nᵀ P x̃_N
    s.t.   x̃_{k+1} = A_d x̃_k + B_d u_k                (the team's model, below; exact zero-order hold)
           |b_k| ≤ v_base (x, y, yaw)                  (b_k the base's velocity that the plan's step k commands)
           |b_k − b_k−1| ≤ a_base h                    (its rate; b_{−1} the base velocity commanded last)
           |ξ̇_d,i,k|_∞ ≤ v_grip / √3                   (a box inside the grip-speed ball)

the paper's cost (eq. 22: the biquadratic rigidity term with q̄ inside the square, g_e = (ξ_i − ξ_j)ᵀ(ξ̇_i − ξ̇_j)
on the absolute state, and the quadratic terms) with the design preset's weights (``q_bar``, ``q``, ``r``), and the
terminal weight P the quadratic cost-to-go of the relaxed gain after the horizon (A_clᵀ P + P A_cl + Q + KᵀRK = 0,
the dual-mode terminal cost of Mayne et al., Automatica 36, 2000). The limits are those the controller is told
(``TeamDescription.limits``, the scenario's ``[limits]``); none given: unconstrained. The base follows the desired
formation at its offset o from the base (sim.platform's law, ṗ = ċ_d − ψ̇_d e_z × o): b_k = (ċ_x + ψ̇ o_y,
ċ_y − ψ̇ o_x, ψ̇) with ċ the centroid of ξ̇_d, ψ̇ the formation's heading rate (:meth:`MpcController.fill_base_rows`),
bilinear in the plan and linearised about the previous one like g_e (o measured at the first update, turning with
the heading). Bounding only ċ let a base at its limit fall behind whenever the formation turned (docs/limits.md).
While more than :data:`TURN_DEADBAND` of the turn to the goal heading is
left, the yaw rate the wrong way is bounded by :data:`WRONG_WAY` of its limit: turning the other way eases the
base's x, y rows early on, and sent the slowest bases' formations round the long way (tracking-error stops). A team
on several bases keeps b_k = ċ (x, y).

The model (``model``, :data:`MODELS`): by default the paper's (eq. 14) for a team that carries an object, and free
arms, each on its own spring (:func:`controller.model.build_team_model` ``coupled=False``), for one that does not:
planned on the paper's model, whose arms feel only the team's mean spring, a free team's plan leaves the arms'
unequal stretches in place and its arms drift apart on them (docs/limits.md has the figures).

The squeeze relief (``relieve_squeeze``, on by default; the plan and its cost are unchanged by it). In the paper's
model every robot feels only the mean spring force (1/N) K Σ_j (ξ_d,j − ξ_j), so an internal offset of the desired
points against the grip points — along an edge, s_e = ê_eᵀ((ξ_d,j − ξ_j) − (ξ_d,i − ξ_i)) — has no dynamics
(A x = 0 on it); ξ̇_d does not change it from rest to rest (for two robots, with Δ = robot 2 − robot 1,
D d/dt (Δξ_d − Δξ) = M Δξ̈ − Δf_d); and the cost weighs it only by Q. The model-optimal plan leaves it. In the plant the object holds the edge lengths, so s is the integral of
the relative ξ̇_d along the edges: the centripetal command the model needs to turn the formation becomes a squeeze
of K s / 2 that no plan removes (docs/limits.md has the figures; the relaxed gain's static feedback on ξ_d happens
to undo it through ξ̇_d). The relief closes that loop outside the plan. Each update, the edge offsets
s are carried by the least-norm offset r (:func:`compute_squeeze_offset`: E r = s, Σ_i r_i = 0, so the centroid and
the base's limits are untouched); the plan is computed from the state with ξ_d − r (the desired formation's edge
lengths those of the grip formation); ξ̇_d − r / τ is commanded (τ = ``relief_time``), the first step's grip-speed
bounds shifted by the relief so that the sum stays within them. Only for a team that carries an object
(``TeamDescription.object_mass`` > 0): without one nothing holds the edges, the relief's ξ̇_d moves the grip
points instead, and the formation with them.

The solver: a Gauss–Newton SQP — g_e linearised about the previous plan (shifted by one step), a convex QP solved by
proxsuite's dense ProxQP (Bambade et al., RSS 2022; or OSQP, Stellato et al., Math. Prog. Comp. 12, 2020),
``sqp_iterations`` per update, warm-started (the real-time
iteration of Diehl, Bock & Schlöder, SIAM J. Control Optim. 43, 2005). Chosen by measurement against CasADi + IPOPT
on the exact NLP (benchmarks/mpc_solvers.py; docs/limits.md). A QP that does not solve keeps the last feasible plan,
shifted, and counts it (:meth:`MpcController.describe_run`: the run's summary reports it).
"""

from __future__ import annotations

import importlib
import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse

from controller.baselines.common import find_gain
from controller.demand import compute_least_time
from controller.formation import compute_heading_weights
from controller.model import DIM, INPUT_PER_ROBOT, STATE_PER_ROBOT, build_team_model, position_indices
from controller.team import TeamDescription, TeamObservation
from coopsim.checks import check_flag, check_integer, check_number
from coopsim.errors import ConfigError

SOLVERS = ("proxsuite", "osqp")
"""The QP solvers the MPC can use (proxsuite a dependency, osqp the ``mpc-solvers`` extra: pyproject.toml):
proxsuite's dense ProxQP (the default: measured fastest on these small dense QPs, benchmarks/mpc_solvers.py) or
OSQP (sparse ADMM)."""


class _OsqpBackend:
    """OSQP on the dense upper triangle of H (its pattern fixed, kept explicit for the value updates)."""

    def __init__(self, H: np.ndarray, C: np.ndarray, lo: np.ndarray, hi: np.ndarray, max_iter: int,
                 C_pattern: np.ndarray) -> None:
        import osqp

        m = H.shape[0]
        self.pattern = (np.concatenate([np.arange(j + 1) for j in range(m)]),
                        np.concatenate([np.full(j + 1, j) for j in range(m)]))
        P = scipy.sparse.csc_matrix((H[self.pattern], self.pattern[0],
                                     np.concatenate([[0], np.cumsum(np.arange(1, m + 1))])), shape=(m, m))
        # C's pattern (every entry a value update may fill), column-major as CSC stores it
        cols, rows = np.nonzero(C_pattern.T)
        self.c_pattern = (rows, cols)
        A = scipy.sparse.csc_matrix((C[rows, cols], (rows, cols)), shape=C.shape)
        self.solver = osqp.OSQP()
        self.solver.setup(P=P, q=np.zeros(m), A=A, l=lo, u=hi, verbose=False, warm_starting=True, polishing=False,
                          max_iter=max_iter, eps_abs=1e-5, eps_rel=1e-5)

    def solve(self, H: np.ndarray, f: np.ndarray, lo: np.ndarray, hi: np.ndarray, x0: np.ndarray,
              C: np.ndarray | None = None):
        if C is not None:
            self.solver.update(Ax=C[self.c_pattern])
        self.solver.update(Px=H[self.pattern], q=f, l=lo, u=hi)
        self.solver.warm_start(x=x0)
        res = self.solver.solve(raise_error=False)  # a failed solve is counted, not raised (the status below)
        return np.asarray(res.x, float) if res.info.status_val in (1, 2) else None  # solved (inaccurately)


class _ProxBackend:
    """proxsuite's dense ProxQP, warm-started from the previous result."""

    def __init__(self, H: np.ndarray, C: np.ndarray, lo: np.ndarray, hi: np.ndarray, max_iter: int,
                 C_pattern: np.ndarray) -> None:
        from proxsuite import proxqp

        self.proxqp = proxqp
        self.C = C
        self.qp = proxqp.dense.QP(H.shape[0], 0, self.C.shape[0])
        self.qp.settings.eps_abs = 1e-5
        self.qp.settings.max_iter = max_iter
        self.qp.settings.verbose = False
        self.qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        self.qp.init(H, np.zeros(H.shape[0]), None, None, self.C, lo, hi)

    def solve(self, H: np.ndarray, f: np.ndarray, lo: np.ndarray, hi: np.ndarray, x0: np.ndarray,
              C: np.ndarray | None = None):
        if C is None:
            self.qp.update(H=H, g=f, l=lo, u=hi)
        else:
            self.qp.update(H=H, g=f, C=C, l=lo, u=hi)
        self.qp.solve()
        ok = self.qp.results.info.status == self.proxqp.QPSolverOutput.PROXQP_SOLVED
        return np.asarray(self.qp.results.x, float).copy() if ok else None


_BACKENDS = {"osqp": ("osqp", _OsqpBackend), "proxsuite": ("proxsuite", _ProxBackend)}


@dataclass(frozen=True)
class MpcParams:
    """``horizon`` [s] (≥ one update, 1 / ``rate_hz``); ``rate_hz`` [1/s] the updates (≥ 10 by the issue's bar,
    any > 0 accepted); ``q_bar``, ``q`` [1/m², s²/m²], ``r`` the weights (the ``fast`` preset's by default: q̄ =
    1000, Q = I, R = 20 I); ``sqp_iterations`` per update; ``solver`` (:data:`SOLVERS`); ``max_solver_iterations``
    of the QP solver; ``model`` (:data:`MODELS`) the team model the plan predicts with."""

    horizon: float = 3.0
    rate_hz: float = 10.0
    q_bar: float = 1000.0
    q: float = 1.0
    r: float = 20.0
    sqp_iterations: int = 1
    solver: str = "proxsuite"
    max_solver_iterations: int = 4000
    relieve_squeeze: bool = True
    relief_time: float | None = None
    model: str = "auto"

    def __post_init__(self) -> None:
        check_number(self.rate_hz, "mpc.rate_hz [1/s]", 0.0, strict=True)
        check_number(self.horizon, "mpc.horizon [s]", 0.0, strict=True)
        if self.horizon < 1.0 / self.rate_hz - 1e-12:
            raise ConfigError(f"mpc.horizon: expected at least one update (1 / rate_hz = {1.0 / self.rate_hz:g} s); "
                              f"received {self.horizon!r}")
        check_number(self.q_bar, "mpc.q_bar", 0.0)
        check_number(self.q, "mpc.q", 0.0)
        check_number(self.r, "mpc.r", 0.0, strict=True)
        check_integer(self.sqp_iterations, "mpc.sqp_iterations", 1)
        check_integer(self.max_solver_iterations, "mpc.max_solver_iterations", 1)
        check_flag(self.relieve_squeeze, "mpc.relieve_squeeze")
        if self.relief_time is not None:
            check_number(self.relief_time, "mpc.relief_time [s]", 0.0, strict=True)
        if self.relief_time is not None and self.relief_time < 1.0 / self.rate_hz - 1e-12:
            raise ConfigError(f"mpc.relief_time: expected at least one update (1 / rate_hz = {1.0 / self.rate_hz:g} "
                              f"s); received {self.relief_time!r}")
        if self.model not in MODELS:
            raise ConfigError(f"mpc.model: expected one of {', '.join(MODELS)}; received {self.model!r}")
        if self.solver not in SOLVERS:
            raise ConfigError(f"mpc.solver: expected one of {', '.join(SOLVERS)}; received {self.solver!r}")
        module = _BACKENDS[self.solver][0]
        try:
            importlib.import_module(module)
        except ImportError as exc:
            raise ConfigError(f"mpc.solver {self.solver!r}: the package {module!r} is not installed (reinstall "
                              f"coopsim: it is a dependency, pyproject.toml)") from exc


MODELS = ("auto", "paper", "free")
"""MpcParams.model: ``paper`` the paper's eq. 14 (the arms coupled through the carried object), ``free`` free arms
each on its own spring (:func:`controller.model.build_team_model` ``coupled=False``), ``auto`` the paper's for a
team that carries an object (``TeamDescription.object_mass`` > 0), else free arms."""

TURN_DEADBAND = 0.05
"""[rad]: with more of the turn to the goal heading left than this, the yaw rows bound the wrong way's rate."""
WRONG_WAY = 0.1
"""The share of the yaw-rate limit the plan may turn the wrong way by (some, for a correction's overshoot)."""


def _heading_weights(team: TeamDescription) -> np.ndarray:
    """(N, 2) the weights of the formation's heading h = Σ w_i ξ_i, as the platform law weighs it (sim.platform:
    :func:`~controller.formation.compute_heading_weights` of the home formation, on its first edge)."""
    edge = tuple(team.edges[0]) if len(team.edges) else (0, 1)
    return compute_heading_weights(np.asarray(team.home, float), edge)


def velocity_columns(n: int) -> np.ndarray:
    """The ξ̇_d entries of the stacked input u (6N,), robot after robot (each [ξ̇_d ; f_d])."""
    return (INPUT_PER_ROBOT * np.arange(n)[:, None] + np.arange(DIM)).reshape(-1)


def compute_squeeze_offset(x: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """r (N, 3) [m]: the least-norm offsets of the desired points that carry the desired formation's edge offsets
    s_e = ê_eᵀ((ξ_d,j − ξ_j) − (ξ_d,i − ξ_i)) along the grip formation's edges (ê_e the unit vector from ξ_i to
    ξ_j), E r = s; Σ_i r_i = 0 (the rows of E are blind to a common shift, so the least-norm r has none). ``x``
    (N, 9) per robot [ξ_d ; ξ ; ξ̇] [m, m, m/s]; ``edges`` (E, 2) the rigid edges (i, j)."""
    n = x.shape[0]
    xi, offset = x[:, 3:6], x[:, 0:3] - x[:, 3:6]
    i, j = edges[:, 0], edges[:, 1]
    d = xi[j] - xi[i]
    unit = d / np.linalg.norm(d, axis=1)[:, None]
    E = np.zeros((len(unit), n, DIM))
    rows = np.arange(len(unit))
    E[rows, i], E[rows, j] = -unit, unit
    E = E.reshape(len(unit), -1)
    return np.linalg.lstsq(E, E @ offset.reshape(-1), rcond=None)[0].reshape(n, DIM)


def build_condensed_prediction(Ad: np.ndarray, Bd: np.ndarray, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Φ (N, nx, nx) and Γ (N, nx, N nu) with x̃_{k+1} = Φ_k x̃_0 + Γ_k U, U = [u_0 ; … ; u_{N−1}]."""
    nx, nu = Bd.shape
    Phi = np.empty((n_steps, nx, nx))
    Gam = np.zeros((n_steps, nx, n_steps * nu))
    P, G = np.eye(nx), np.zeros((nx, n_steps * nu))
    for k in range(n_steps):
        G = Ad @ G
        G[:, k * nu : (k + 1) * nu] += Bd
        P = Ad @ P
        Phi[k], Gam[k] = P, G
    return Phi, Gam


class MpcController:
    """The MPC of the module docstring, built from its :class:`MpcParams` and the design's gains (the relaxed one
    for the terminal weight)."""

    name = "mpc"

    def __init__(self, params: MpcParams, gains) -> None:
        self.params = params
        self.rate_hz = float(params.rate_hz)
        self.K_relaxed = find_gain(gains, "relaxed", "controller 'mpc' (terminal weight)")
        self.team: TeamDescription | None = None

    def __deepcopy__(self, memo) -> MpcController:
        """A fresh controller of the same parameters and gain, reset to the same team (the solver's workspace
        holds a compiled QP object that cannot be copied; a copy per robot, over a network, builds its own)."""
        twin = type(self)(self.params, {"relaxed": self.K_relaxed})
        if self.team is not None:
            twin.reset(self.team)
        return twin

    def reset(self, team: TeamDescription) -> None:
        """Build the prediction, the constant constraint matrix and the solver once for this team."""
        p = self.params
        self.team = team
        n = team.n_robots
        coupled = p.model == "paper" or (p.model == "auto" and team.object_mass > 0.0)
        model = build_team_model(team.imp_M, team.imp_D, team.imp_K, n, coupled=coupled)
        nx, nu = model.n_states, model.n_inputs
        if self.K_relaxed.shape != (nu, nx):
            raise ConfigError(f"controller 'mpc': the relaxed gain is {self.K_relaxed.shape}; the team needs "
                              f"{(nu, nx)}")
        if team.duration is not None and p.horizon > team.duration:
            raise ConfigError(f"mpc.horizon: expected at most the run's duration {team.duration:g} s; received "
                              f"{p.horizon:g} s")
        if team.limits is not None and team.duration is not None:  # said before the run, as for a governed gain
            least = compute_least_time(team.home, team.goal, _heading_weights(team), team.limits)
            if least > team.duration:
                raise ConfigError(f"limits: the goal cannot be reached under these limits within run.duration "
                                  f"{team.duration:g} s: it needs at least {least:.3g} s ({team.limits.describe()});"
                                  f" raise run.duration or the limits")
        h = 1.0 / p.rate_hz
        N = max(1, int(round(p.horizon / h)))
        self.h, self.N, self.n, self.nx, self.nu = h, N, n, nx, nu
        big = scipy.linalg.expm(np.block([[model.A, model.B], [np.zeros((nu, nx + nu))]]) * h)
        Ad, Bd = big[:nx, :nx], big[:nx, nx:]
        self.Phi, self.Gam = build_condensed_prediction(Ad, Bd, N)
        Q = p.q * np.eye(nx)
        R = p.r * np.eye(nu)
        A_cl = model.A - model.B @ self.K_relaxed
        P = scipy.linalg.solve_continuous_lyapunov(A_cl.T, -(Q + self.K_relaxed.T @ R @ self.K_relaxed))
        self.Q, self.R, self.P = Q, R, 0.5 * (P + P.T)
        self.x_e = np.asarray(team.x_e, float)
        e = np.asarray(team.edges, int).reshape(-1, 2)
        pos, vel = position_indices(n, DIM), position_indices(n, 2 * DIM)
        diff = np.zeros((DIM * len(e), DIM * n))
        for k, (i, j) in enumerate(e):
            diff[DIM * k : DIM * k + DIM, DIM * i : DIM * i + DIM] = -np.eye(DIM)
            diff[DIM * k : DIM * k + DIM, DIM * j : DIM * j + DIM] = np.eye(DIM)
        self.Dp = np.zeros((DIM * len(e), nx))
        self.Dp[:, pos] = diff
        self.Dv = np.zeros((DIM * len(e), nx))
        self.Dv[:, vel] = diff
        self.n_edges = len(e)
        self._edges = e
        self._relief = p.relieve_squeeze and len(e) > 0 and team.object_mass > 0.0  # only an object holds edges
        self.relief_time = 3.0 * h if p.relief_time is None else float(p.relief_time)
        self._Dp3, self._Dv3 = self.Dp.reshape(len(e), DIM, nx), self.Dv.reshape(len(e), DIM, nx)
        self._Gam_flat = self.Gam.reshape(-1, N * nu)
        # the constant part of the Hessian: Σ h (Γ_kᵀ Q Γ_k) + h R per step + Γ_Nᵀ P Γ_N
        G = self.Gam
        self.H_const = h * np.einsum("kai,ab,kbj->ij", G, Q, G) + G[-1].T @ self.P @ G[-1] + h * np.kron(
            np.eye(N), R)
        self.H_const -= h * G[-1].T @ Q @ G[-1]  # the last step's state weight is the terminal one
        self._build_constraints(team)
        H0 = 2.0 * (self.H_const + 1e-9 * np.eye(N * nu))
        self._offset, self._heading0 = np.zeros(2), 0.0
        home = np.asarray(team.home, float)
        x_home = np.concatenate([home, home, np.zeros_like(home)], axis=1).reshape(-1) - self.x_e
        C0, lo0, hi0 = self._assemble(self.fill_base_rows(x_home, np.zeros(N * nu)), np.zeros(nu))
        self.backend = _BACKENDS[p.solver][1](H0, C0.copy(), lo0, hi0, p.max_solver_iterations, self.C_pattern)
        self.U = np.zeros(N * nu)
        self.u_last = np.zeros(nu)
        self.updates, self.failures, self.seconds, self.worst, self.worst_cpu = 0, 0, 0.0, 0.0, 0.0
        # a first plan before the run, from the home formation at rest (the run starts there or near it): the
        # solver's first, cold solve is not the run's first update
        self._solve(x_home, np.zeros(nu))
        self.u_last = np.zeros(nu)
        self._base_last = np.zeros(self._axes)
        self._offset = None  # measured at the run's first update
        self.updates, self.failures, self.seconds, self.worst, self.worst_cpu = 0, 0, 0.0, 0.0, 0.0

    def _build_constraints(self, team: TeamDescription) -> None:
        """The rows of the constraints on U and their bounds. The base's rows (velocity x, y, yaw per step, and
        their rate; one base: :meth:`fill_base_rows`) change with the plan; the grip box is constant. A team on
        several bases keeps the centroid rows of its commanded ξ̇_d (x, y) as the base's velocity."""
        limits = team.limits
        N, nu, n = self.N, self.nu, self.n
        centroid = np.zeros((3, nu))  # x, y of the centroid of ξ̇_d; the yaw row is filled per update
        for i in range(n):
            centroid[0, INPUT_PER_ROBOT * i], centroid[1, INPUT_PER_ROBOT * i + 1] = 1.0 / n, 1.0 / n
        self._centroid = centroid
        self._one_base = team.n_bases == 1
        axes = 3 if self._one_base else 2
        blocks, lo, hi = [], [], []
        self._vel_rows = self._rate_rows = self._grip_rows = None
        inf = np.inf
        vel_cols = np.zeros(nu, bool)
        vel_cols[velocity_columns(n)] = True
        vel_cols[2::INPUT_PER_ROBOT] = False  # the base's rows read ξ̇_d's x and y only
        step_pattern = np.tile(vel_cols, (axes, 1))
        start = 0
        if limits is not None and limits.base_velocity is not None:
            v = np.array(limits.base_velocity[:axes], float)
            self._vel_rows = start
            blocks.append(np.kron(np.eye(N), step_pattern))
            lo.append(np.tile(-v, N))
            hi.append(np.tile(v, N))
            start += axes * N
        if limits is not None and limits.base_acceleration is not None:
            a = np.array(limits.base_acceleration[:axes], float) * self.h
            self._rate_rows = (start, a)  # the first step's bound holds the base's last commanded velocity
            blocks.append(np.kron(np.eye(N) + np.eye(N, k=-1), step_pattern))
            lo.append(np.tile(-a, N))
            hi.append(np.tile(a, N))
            start += axes * N
        self._axes = axes
        if limits is not None and limits.grip_speed is not None:
            g = limits.grip_speed / math.sqrt(3.0)
            sel = np.zeros((DIM * n, nu))
            for i in range(n):
                sel[DIM * i : DIM * i + DIM, INPUT_PER_ROBOT * i : INPUT_PER_ROBOT * i + DIM] = np.eye(DIM)
            self._grip_rows = (start, g, velocity_columns(n))
            blocks.append(np.kron(np.eye(N), sel) != 0)
            lo.append(np.full(N * DIM * n, -g))
            hi.append(np.full(N * DIM * n, g))
        if not blocks:  # OSQP needs a constraint matrix: one unbounded row
            blocks, lo, hi = [np.ones((1, N * nu), bool)], [np.array([-inf])], [np.array([inf])]
        self.C_pattern = np.vstack(blocks).astype(bool)
        self.C = np.zeros(self.C_pattern.shape)
        if self._grip_rows is not None:
            start = self._grip_rows[0]
            self.C[start : start + N * DIM * n] = np.kron(np.eye(N), sel)
        self._lo, self._hi = np.concatenate(lo), np.concatenate(hi)
        self._base_last = np.zeros(axes)
        w = _heading_weights(team)
        self._heading_weights = w[:, 0] + 1j * w[:, 1]  # complex w_i of h = Σ w_i z_i
        goal = np.asarray(team.goal, float)
        self._goal_heading = (goal[:, 0] + 1j * goal[:, 1]) @ self._heading_weights
        self._turn = None
        self._offset = None  # the centroid of ξ_d from the base (world, x y) [m], from the first observation

    def fill_base_rows(self, x_tilde0: np.ndarray, U_ref: np.ndarray) -> np.ndarray:
        """G (N, axes, nu): the base's commanded velocity at each step as rows on that step's input, linearised about
        the plan ``U_ref`` from ``x_tilde0``. The base follows the desired formation at its offset o (sim.platform:
        ṗ = ċ_d − ψ̇_d e_z × o, o = the centroid of ξ_d from the base, turning with the heading ψ_d):
        velocity x = ċ_x + ψ̇ o_y, y = ċ_y − ψ̇ o_x, yaw = ψ̇, with ψ̇ = Im(ḣ h̄) / |h|² of the formation's heading
        h = Σ w_i z_i (z = x + i y of ξ_d,i), h and o at the plan's state at the step's start."""
        N, nu, n, axes = self.N, self.nu, self.n, self._axes
        G = np.broadcast_to(self._centroid[:axes], (N, axes, nu)).copy()
        if not self._one_base:
            return G
        X = np.vstack([x_tilde0, (self.Phi @ x_tilde0 + self.Gam @ U_ref)[:-1]]) + self.x_e  # (N, nx) step starts
        z = X.reshape(N, n, 3, DIM)[:, :, 0, :2]  # ξ_d x, y
        zc = z[..., 0] + 1j * z[..., 1]
        h = zc @ self._heading_weights  # (N,)
        self._turn = float(np.angle(self._goal_heading / h[0]))  # what is left of the turn, the short way [rad]
        c = self._heading_weights[None, :] * np.conj(h)[:, None] / (np.abs(h) ** 2)[:, None]  # (N, n) = a + i b
        psi_row = np.zeros((N, nu))
        psi_row[:, INPUT_PER_ROBOT * np.arange(n)] = c.imag  # b_i on ẋ_d,i
        psi_row[:, INPUT_PER_ROBOT * np.arange(n) + 1] = c.real  # a_i on ẏ_d,i
        turn = np.exp(1j * (np.angle(h) - self._heading0))  # o turns with the heading since the first update
        o = (self._offset[0] + 1j * self._offset[1]) * turn  # (N,)
        G[:, 0] += o.imag[:, None] * psi_row
        G[:, 1] -= o.real[:, None] * psi_row
        G[:, 2] = psi_row
        return G

    def _assemble(self, G: np.ndarray, extra: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """C and its bounds for this update: the base's rows from G (:meth:`fill_base_rows`), the first step's
        rate bound about the base's last commanded velocity, every bound less the rows' share of ``extra`` (the
        relief added to the plan's first input)."""
        N, nu, axes = self.N, self.nu, self._axes
        C, lo, hi = self.C, self._lo.copy(), self._hi.copy()
        if self._vel_rows is not None:
            start = self._vel_rows
            for k in range(N):
                C[start + axes * k : start + axes * (k + 1), k * nu : (k + 1) * nu] = G[k]
        if self._rate_rows is not None:
            start, a = self._rate_rows
            for k in range(N):
                rows = slice(start + axes * k, start + axes * (k + 1))
                C[rows, k * nu : (k + 1) * nu] = G[k]
                if k:
                    C[rows, (k - 1) * nu : k * nu] = -G[k - 1]
            lo[start : start + axes] = -a + self._base_last
            hi[start : start + axes] = a + self._base_last
        if self._vel_rows is not None and self._one_base and self._turn is not None:
            # the formation turns the short way to its goal heading: a bound that let the plan turn the other way
            # (which eases the base's x, y rows early on) sent the slowest bases' formations round the long way
            start, w = self._vel_rows, self._hi[self._vel_rows + 2]
            yaw = slice(start + 2, start + axes * N, axes)
            if self._turn > TURN_DEADBAND:
                lo[yaw] = -WRONG_WAY * w
            elif self._turn < -TURN_DEADBAND:
                hi[yaw] = WRONG_WAY * w
        shift = C[:, :nu] @ extra
        return C, lo - shift, hi - shift

    def build_qp(self, x_tilde0: np.ndarray, U_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """H (N nu × N nu) and f of ½ Uᵀ H U + fᵀ U (times ½: OSQP's form), the rigidity term linearised about the
        plan ``U_ref`` from ``x_tilde0``."""
        h, qb2 = self.h, self.params.q_bar ** 2
        c = self.Phi @ x_tilde0  # (N, nx) the free response
        N, nx = c.shape
        X = c + self.Gam @ U_ref
        cQ = h * (c @ self.Q)
        cQ[-1] = c[-1] @ self.P  # the last step's state weight is the terminal one
        f = cQ.reshape(-1) @ self._Gam_flat
        H = self.H_const.copy()
        if self.n_edges and qb2:
            E = self.n_edges
            dp = ((X + self.x_e) @ self.Dp.T).reshape(N, E, DIM)  # edge vectors, absolute
            dv = (X @ self.Dv.T).reshape(N, E, DIM)
            g = np.einsum("kea,kea->ke", dp, dv)  # (N, E)
            # ∇g_e = dv_eᵀ D_p,e + dp_eᵀ D_v,e per step and edge: (N, E, nx)
            J = np.einsum("kea,eab->keb", dv, self._Dp3) + np.einsum("kea,eab->keb", dp, self._Dv3)
            JG = np.matmul(J, self.Gam)  # (N, E, N nu)
            r0 = g - JG @ U_ref  # g ≈ r0 + JG U
            JG2 = JG.reshape(-1, JG.shape[-1])
            H += (h * qb2) * (JG2.T @ JG2)
            f += (h * qb2) * (r0.reshape(-1) @ JG2)
        return 2.0 * H, 2.0 * f

    def compute_input(self, obs: TeamObservation) -> np.ndarray:
        """u (N, 6): the first step of the plan, plus the squeeze relief (module docstring)."""
        t0 = (time.perf_counter(), time.thread_time())
        x = np.array(obs.x, float)
        if self._offset is None and self._one_base:  # the base keeps the formation at this offset (sim.platform)
            self._offset = x[:, 0:2].mean(axis=0) - np.asarray(obs.platform_pose, float)[:2]
            self._heading0 = float(np.angle((x[:, 0] + 1j * x[:, 1]) @ self._heading_weights))
        extra = np.zeros(self.nu)
        if self._relief:
            r = compute_squeeze_offset(x, self._edges)
            x[:, 0:3] -= r  # the plan's state: the desired formation's edge lengths those of the grip formation
            extra[velocity_columns(self.n)] = -r.reshape(-1) / self.relief_time
        return self._solve(x.reshape(-1) - self.x_e, extra, t0).reshape(self.n, INPUT_PER_ROBOT)

    def _solve(self, x_tilde: np.ndarray, extra: np.ndarray, t0: tuple[float, float] | None = None) -> np.ndarray:
        """The plan from ``x_tilde`` (9N,); its first input plus ``extra`` (6N,: the relief) is returned and held as
        the last one; timed (from ``t0``: wall and this thread's CPU clock) and counted."""
        t0 = (time.perf_counter(), time.thread_time()) if t0 is None else t0
        nu = self.nu
        U_ref = np.concatenate([self.U[nu:], self.U[-nu:]])  # the last plan, shifted
        solved = False
        U = U_ref
        for _ in range(self.params.sqp_iterations):
            H, f = self.build_qp(x_tilde, U)
            G = self.fill_base_rows(x_tilde, U)
            C, lo, hi = self._assemble(G, extra)
            found = self.backend.solve(H, f, lo, hi, U, C)
            if found is None:
                break
            U, solved = found, True
        if solved:
            self.U = U
        else:
            self.failures += 1
            self.U = U_ref  # the last feasible plan, shifted
        u = self.U[:nu] + extra
        if not solved and self._grip_rows is not None:  # the kept plan plus the relief: within the grip box
            _, g, cols = self._grip_rows
            u[cols] = np.clip(u[cols], -g, g)
        self.u_last = u
        self._base_last = G[0] @ u  # the base's velocity this input commands (the next rate bound's centre)
        self.updates += 1
        dt = time.perf_counter() - t0[0]
        self.seconds += dt
        self.worst = max(self.worst, dt)
        self.worst_cpu = max(self.worst_cpu, time.thread_time() - t0[1])
        return u

    def describe_run(self) -> dict:
        """The run's figures: updates, failed solves (the last plan kept), mean and worst update time [ms] (wall
        clock), and the worst update's CPU time in this thread [ms] (a wall time far above it is the process
        waiting for a core, not the solver's own work)."""
        return {"updates": self.updates, "failed_solves": self.failures,
                "mean_update_ms": 1e3 * self.seconds / max(1, self.updates), "worst_update_ms": 1e3 * self.worst,
                "worst_update_cpu_ms": 1e3 * self.worst_cpu, "period_ms": 1e3 * self.h}


__all__ = ["MpcController", "MpcParams", "SOLVERS", "STATE_PER_ROBOT", "build_condensed_prediction",
           "compute_squeeze_offset", "velocity_columns"]
