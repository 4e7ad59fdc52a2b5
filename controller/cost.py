"""The design cost J(K) and its exact gradient by a discrete adjoint (paper eqs. 22–27).

For u = −K x̃ (K is 6N × 9N; the column of K̄ on the constant state is zero) and x = x̃ + x_e,

    J(K) = (1/S) Σ_s [ x̃_s(T)ᵀ S x̃_s(T) + ∫₀ᵀ ℓ(x̃_s) dt ],   ℓ(x̃) = Σ_k (q̄_k g_k(x))² + x̃ᵀ (Q + KᵀRK) x̃,
    dx̃/dt = A_cl x̃,   A_cl = A − B K,

averaged over the S initial conditions, with g_k(x) = xᵀ Q_k x (:mod:`controller.rigidity`, q̄_k inside the square).

Discretisation. The closed loop is LTI, so it is propagated exactly on the uniform grid t_k = k h, h = T/n (n a
multiple of 4): x̃_{k+1} = Φ x̃_k, Φ = expm(A_cl h). The integral is composite Boole (5-point Newton–Cotes), error
O(h⁶); tested against :func:`compute_cost_reference` (solve_ivp, rtol 1e-12; the figures: docs/presets.md). Only
the quadrature is approximate; the propagation is exact to round-off.

Gradient. The code differentiates exactly this discretised J = Σ_k w_k ℓ(x̃_k) + x̃_nᵀ S x̃_n (per IC, then averaged):
λ_n = w_n ∇ℓ(x̃_n) + 2 S x̃_n, λ_k = w_k ∇ℓ(x̃_k) + Φᵀ λ_{k+1}; G = dJ/dΦ = Σ_k λ_{k+1} x̃_kᵀ;
dJ/dA_cl = h · L_expm(A_clᵀ h, G) (the adjoint of the Fréchet derivative of expm), and

    ∇_K J = −Bᵀ dJ/dA_cl + 2 R K Σ_k w_k x̃_k x̃_kᵀ.

This is the discrete counterpart of the paper's continuous adjoint (eqs. 23–25), whose eq. 25a is printed with both
signs of its right-hand side flipped (as printed it is unstable backward in time); test_cost.py checks it against central finite differences of J. All initial conditions travel together as rows of one array.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.integrate import solve_ivp

from controller.linear import propagate
from controller.model import TeamModel, position_indices
from controller.rigidity import EdgeOperator, build_extended_rigidity_matrix
from coopsim.checks import as_weight_matrix, check_positive, check_shape
from coopsim.errors import ConfigError

#: rows (grid points × initial conditions) per chunk of the integrand evaluation
_ROW_CHUNK = 1024


@dataclass(frozen=True, eq=False)
class _Grouped:
    """The problem in the grouped state order [ξ_d,0..N−1 | ξ_0..N−1 | ξ̇_0..N−1] (x_g = x[perm]).

    A permutation of the state is a similarity transform, so J is unchanged; in this order all positions (and all
    velocities) are one contiguous column range, so the hot path takes edge differences with plain matmuls on views.
    ``diff_T`` is the edge difference operator transposed (3N × 3E, contiguous); ``dp_goal`` the differences at the
    goal; ``row_weights`` the quadrature weight of every (grid point, initial condition) row, divided by S.
    """

    perm: np.ndarray
    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    S: np.ndarray
    X0: np.ndarray
    diff_T: np.ndarray
    dp_goal: np.ndarray
    row_weights: np.ndarray


@dataclass(frozen=True, eq=False)
class CostProblem:
    """Everything J needs: the team model, the goal, the initial conditions, the weights and the time grid.

    Build it with :func:`build_cost_problem`, which validates every input once.
    ``x0`` holds the initial conditions as rows (S × 9N); ``q_bar`` has one weight per edge.
    """

    model: TeamModel
    edges: EdgeOperator
    x_e: np.ndarray
    x0: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    S: np.ndarray
    q_bar: np.ndarray
    T: float
    n_intervals: int  # a multiple of 4
    grouped: _Grouped

    @property
    def h(self) -> float:
        """Quadrature / propagation step [s]."""
        return self.T / self.n_intervals

    @property
    def n_ics(self) -> int:
        """S, the number of initial conditions J averages over."""
        return self.x0.shape[0]

    @property
    def X0(self) -> np.ndarray:
        """The initial deviations x̃_s(0) = x0_s − x_e as rows (S × 9N) [m, m/s]."""
        return self.x0 - self.x_e

    def quadrature_weights(self) -> np.ndarray:
        """Composite Boole weights on the problem's n + 1 grid points (see :func:`compute_boole_weights`)."""
        return compute_boole_weights(self.n_intervals, self.h)


def compute_boole_weights(n: int, h: float) -> np.ndarray:
    """Composite Boole (5-point Newton–Cotes) weights on n + 1 points spaced h [s] (n a multiple of 4), O(h⁶):
    2h/45 · (7, 32, 12, 32, 14, 32, 12, 32, …, 14, 32, 12, 32, 7)."""
    w = np.empty(n + 1)
    w[0::4] = 14.0
    w[1::2] = 32.0
    w[2::4] = 12.0
    w[0] = w[-1] = 7.0
    return w * (2.0 * h / 45.0)


@dataclass(frozen=True)
class CostAndGradient:
    """J(K) (dimensionless, averaged over initial conditions) and ∇_K J (6N × 9N)."""

    cost: float
    gradient: np.ndarray


def check_assumption_2(x: np.ndarray, n_robots: int, name: str, atol: float = 1e-9) -> None:
    """Raise ConfigError unless ξ_d,i = ξ_i for every robot (Assumption 2: no internal stress at t0) [m]."""
    d = position_indices(n_robots, 0)
    p = position_indices(n_robots, 3)
    gap = float(np.max(np.abs(x[..., d] - x[..., p])))
    if gap > atol:
        raise ConfigError(
            f"{name} breaks Assumption 2: every robot must start at its desired position (ξ_d,i = ξ_i); "
            f"largest |ξ_d − ξ| is {gap:.3g} m"
        )


def build_cost_problem(
    model: TeamModel,
    edges,
    x_e,
    x0,
    Q,
    R,
    S,
    q_bar,
    T: float,
    step: float,
) -> CostProblem:
    """Validate and assemble a :class:`CostProblem`.

    ``x_e`` (9N,) is the goal, an equilibrium (ξ_d = ξ, ξ̇ = 0); ``x0`` (S × 9N) the initial conditions, each with
    ξ_d = ξ (Assumption 2); Q, S (9N × 9N, PSD), R (6N × 6N, SPD) are scalars (times I) or matrices; ``q_bar`` a
    scalar or one weight per edge; T [s] the horizon; ``step`` [s] the largest grid step (T/h is rounded up to a
    multiple of 4, as Boole's rule needs).
    """
    N, nx, nu = model.n_robots, model.n_states, model.n_inputs
    op = EdgeOperator.build(edges, N)
    x_e = check_shape(x_e, (nx,), "goal x_e")
    x0 = check_shape(np.atleast_2d(x0), ("S", nx), "initial conditions x0")
    if x0.shape[0] < 1:
        raise ConfigError("initial conditions x0: expected at least one row")
    check_assumption_2(x_e, N, "goal x_e")
    vel = float(np.max(np.abs(x_e[position_indices(N, 6)])))
    if vel > 1e-12:
        raise ConfigError(
            f"goal x_e must be at rest (ξ̇ = 0) to be an equilibrium; largest |ξ̇| is {vel:.3g} m/s"
        )
    check_assumption_2(x0, N, "initial conditions x0")
    Qm = as_weight_matrix(Q, nx, "state weight Q", definite=False)
    Rm = as_weight_matrix(R, nu, "input weight R", definite=True)
    Sm = as_weight_matrix(S, nx, "terminal weight S", definite=False)
    qb = np.asarray(q_bar, dtype=float)
    qb = np.full(len(op.edges), float(qb)) if qb.ndim == 0 else check_shape(qb, (len(op.edges),), "q_bar")
    if np.any(qb < 0):
        raise ConfigError(f"q_bar must be >= 0 for every edge; received {qb.tolist()}")
    T = check_positive(T, "horizon T [s]")
    step = check_positive(step, "quadrature step [s]")
    n = max(4, 4 * math.ceil(T / step / 4.0))
    perm = np.concatenate([position_indices(N, offset) for offset in (0, 3, 6)])
    grouped = _Grouped(
        perm=perm,
        A=model.A[np.ix_(perm, perm)],
        B=model.B[perm],
        Q=Qm[np.ix_(perm, perm)],
        S=Sm[np.ix_(perm, perm)],
        X0=(x0 - x_e)[:, perm],
        diff_T=np.ascontiguousarray(op.diff.T),
        dp_goal=op.diff @ x_e[op.pos_idx],
        row_weights=np.repeat(compute_boole_weights(n, T / n) / x0.shape[0], x0.shape[0]),
    )
    # the grouped copies are derived once, so nothing may change the inputs under them
    for arr in (x_e, x0, Qm, Rm, Sm, qb, *(getattr(grouped, f.name) for f in dataclasses.fields(grouped))):
        arr.setflags(write=False)
    return CostProblem(model, op, x_e, x0, Qm, Rm, Sm, qb, T, n, grouped)


def compute_closed_loop(problem: CostProblem, K: np.ndarray) -> np.ndarray:
    """A_cl = A − B K."""
    return problem.model.A - problem.model.B @ K


def compute_spectral_abscissa(A_cl: np.ndarray) -> float:
    """Largest real part of the eigenvalues of A_cl [1/s]; < 0 means asymptotically stable."""
    return float(np.max(np.linalg.eigvals(A_cl).real))


def _integrand(problem: CostProblem, Kg: np.ndarray, Xr: np.ndarray, need_grad: bool):
    """ℓ for every row of Xr (x̃ rows, grouped order) and, if asked, ∇ℓ (rows, grouped order).

    Rows are processed in chunks of :data:`_ROW_CHUNK` so that the temporaries stay in cache (docs/speed.md).
    """
    gp = problem.grouped
    m, nx = Xr.shape
    n3, E = nx // 3, len(problem.edges.edges)
    W = gp.Q + Kg.T @ problem.R @ Kg
    DT, diff = gp.diff_T, problem.edges.diff
    qb, qb2 = problem.q_bar, 2.0 * problem.q_bar**2
    ell = np.empty(m)
    grad = np.empty((m, nx)) if need_grad else None
    for a in range(0, m, _ROW_CHUNK):
        X = Xr[a : a + _ROW_CHUNK]
        r = X.shape[0]
        XW = X @ W
        dp = X[:, n3 : 2 * n3] @ DT  # ξ_i − ξ_j on the absolute state: x̃ part + goal part
        dp += gp.dp_goal
        dv = X[:, 2 * n3 :] @ DT  # the goal is at rest
        g = np.einsum("mek,mek->me", dp.reshape(r, E, 3), dv.reshape(r, E, 3))
        qg = g * qb
        ell[a : a + r] = np.einsum("mi,mi->m", XW, X) + np.einsum("me,me->m", qg, qg)
        if need_grad:
            c = np.repeat(g * qb2, 3, axis=1)  # dℓ/dg_k = 2 q̄_k² g_k, one column per coordinate
            G = grad[a : a + r]
            np.multiply(XW, 2.0, out=G)
            dv *= c
            dp *= c
            G[:, n3 : 2 * n3] += dv @ diff
            G[:, 2 * n3 :] += dp @ diff
    return ell, grad


def _evaluate(problem: CostProblem, K: np.ndarray, need_grad: bool):
    K = check_shape(K, (problem.model.n_inputs, problem.model.n_states), "gain K")
    gp = problem.grouped
    h, n, S = problem.h, problem.n_intervals, problem.n_ics
    Kg = K[:, gp.perm]
    A_cl = gp.A - gp.B @ Kg
    Phi = scipy.linalg.expm(A_cl * h)
    X = propagate(Phi, gp.X0, n)
    nx = X.shape[2]
    Xr = X.reshape(-1, nx)
    w = gp.row_weights  # one weight per row, rows ordered (k, s)
    ell, grad_ell = _integrand(problem, Kg, Xr, need_grad)
    XN = X[n]
    cost = float(w @ ell + np.einsum("si,ij,sj->", XN, gp.S, XN) / S)
    if not need_grad:
        return cost, None

    Lam = grad_ell.reshape(n + 1, S, nx)  # c_k, turned into λ_k in place
    Lam *= w.reshape(n + 1, S, 1)
    Lam[n] += (2.0 / S) * XN @ gp.S
    step = np.empty((S, nx))
    for k in range(n - 1, -1, -1):  # λ_k = c_k + Φᵀ λ_{k+1}, as rows: λ_kᵀ = c_kᵀ + λ_{k+1}ᵀ Φ
        np.matmul(Lam[k + 1], Phi, out=step)
        Lam[k] += step
    G = Lam[1:].reshape(-1, nx).T @ X[:-1].reshape(-1, nx)  # dJ/dΦ
    dA = h * scipy.linalg.expm_frechet(A_cl.T * h, G, compute_expm=False)
    gram = (Xr * w[:, None]).T @ Xr  # Σ_k w_k x̃_k x̃_kᵀ (already averaged over ICs)
    grad = np.empty_like(K)
    grad[:, gp.perm] = -gp.B.T @ dA + 2.0 * problem.R @ Kg @ gram
    return cost, grad


def compute_cost(problem: CostProblem, K: np.ndarray) -> float:
    """J(K) on the problem's grid (see the module docstring for its accuracy)."""
    return _evaluate(problem, K, need_grad=False)[0]


def compute_cost_and_gradient(problem: CostProblem, K: np.ndarray) -> CostAndGradient:
    """J(K) and its exact gradient ∇_K J (6N × 9N) on the problem's grid."""
    cost, grad = _evaluate(problem, K, need_grad=True)
    return CostAndGradient(cost, grad)


def compute_cost_reference(
    problem: CostProblem, K: np.ndarray, rtol: float = 1e-12, atol: float = 1e-14
) -> float:
    """J(K) by an independent route: solve_ivp (DOP853) on [x̃ ; ∫ℓ dt] with the dense Q̄_k of eq. 21, per IC.

    Slow and readable; the reference the fast grid evaluation is tested against.
    """
    K = check_shape(K, (problem.model.n_inputs, problem.model.n_states), "gain K")
    nx = problem.model.n_states
    A_cl = compute_closed_loop(problem, K)
    Qbars = [
        build_extended_rigidity_matrix(e, problem.x_e, problem.model.n_robots) for e in problem.edges.edges
    ]
    W = problem.Q + K.T @ problem.R @ K

    def rhs(_t, z):
        x = z[:nx]
        xbar = np.append(x, 1.0)
        ell = x @ W @ x + sum(
            (q * (xbar @ Qb @ xbar)) ** 2 for q, Qb in zip(problem.q_bar, Qbars, strict=True)
        )
        return np.append(A_cl @ x, ell)

    total = 0.0
    for x0 in problem.X0:
        sol = solve_ivp(rhs, (0.0, problem.T), np.append(x0, 0.0), method="DOP853", rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"reference integration failed: {sol.message}")
        xT = sol.y[:nx, -1]
        total += sol.y[nx, -1] + xT @ problem.S @ xT
    return float(total / problem.n_ics)
