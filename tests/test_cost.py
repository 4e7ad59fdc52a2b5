"""The cost J and its discrete-adjoint gradient (paper eqs. 22–27): against an independent evaluation and finite differences."""

import numpy as np
import pytest

from controller.config import preset
from controller.cost import (
    build_cost_problem,
    compute_cost,
    compute_cost_and_gradient,
    compute_cost_reference,
    compute_spectral_abscissa,
)
from controller.lqr import design_lqr
from controller.model import build_team_model
from coopsim.errors import ConfigError, ShapeError
from experiments.threads import limit_blas_threads


def _triangle_problem(T=5.0):
    """N = 3 robots in a 0.5 m triangle moving 1 m and turning; all three edges rigid."""
    model = build_team_model(10 * np.eye(3), 80 * np.eye(3), 120 * np.eye(3), 3)
    corners = (
        0.5 / np.sqrt(3) * np.array([[np.cos(a), np.sin(a), 0.0] for a in (0, 2 * np.pi / 3, 4 * np.pi / 3)])
    )
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])

    def state(points):
        return np.concatenate([np.concatenate([p, p, np.zeros(3)]) for p in points])

    x_e = state(corners @ rot.T + np.array([1.0, 0.3, 1.0]))
    x0 = np.stack([state(corners + np.array([0.0, 0.0, 1.0]) + s) for s in ([0, 0, 0], [0.05, 0, 0])])
    return build_cost_problem(model, [(0, 1), (1, 2), (0, 2)], x_e, x0, 1.0, 20.0, 1.0, 1000.0, T, 0.01)


def _perturbed_start(problem, sigma, seed):
    """A non-optimal stabilising gain: the margin-σ LQR plus a 5 % random perturbation."""
    m = problem.model
    K = design_lqr(m.A, m.B, problem.Q, problem.R, sigma).K
    rng = np.random.default_rng(seed)
    K = K + 0.05 * np.abs(K).max() * rng.standard_normal(K.shape)
    assert compute_spectral_abscissa(m.A - m.B @ K) < 0
    return K


def _central_differences(problem, K):
    G = np.zeros_like(K)
    for idx in np.ndindex(K.shape):
        E = np.zeros_like(K)
        e = 1e-6 * max(1.0, abs(K[idx]))
        E[idx] = e
        G[idx] = (compute_cost(problem, K + E) - compute_cost(problem, K - E)) / (2 * e)
    return G


@pytest.fixture(scope="module", autouse=True)
def _one_blas_thread():
    limit_blas_threads(1)  # small matrices: several times faster single-threaded (experiments/threads.py)


@pytest.fixture(scope="module")
def fast_problem():
    return preset("fast").build_cost_problem()


def test_cost_matches_independent_fine_evaluation(fast_problem):
    # Boole quadrature on the exact-propagation grid vs solve_ivp (DOP853, rtol 1e-12) with dense Q̄_k, per IC
    K = design_lqr(fast_problem.model.A, fast_problem.model.B, 1.0, 20.0, 0.01).K
    for gain in (K, _perturbed_start(fast_problem, 0.01, 3)):
        fast, ref = compute_cost(fast_problem, gain), compute_cost_reference(fast_problem, gain)
        assert abs(fast - ref) / ref < 1e-6
    tri = _triangle_problem()
    K3 = _perturbed_start(tri, 0.01, 4)
    assert compute_cost(tri, K3) == pytest.approx(compute_cost_reference(tri, K3), rel=1e-6)


def test_cost_check_can_fail(fast_problem):
    # the same reference with g evaluated on x̃ instead of x = x̃ + x_e (the mistake eq. 21 avoids: g is a function of the absolute state) disagrees
    K = design_lqr(fast_problem.model.A, fast_problem.model.B, 1.0, 20.0, 0.01).K
    p = fast_problem
    wrong = build_cost_problem(
        p.model, p.edges.edges, np.zeros_like(p.x_e), p.X0, p.Q, p.R, p.S, p.q_bar, p.T, 0.01
    )
    assert abs(compute_cost(wrong, K) - compute_cost_reference(p, K)) / compute_cost_reference(p, K) > 1e-3


def test_gradient_matches_central_differences_two_robots(fast_problem):
    K = _perturbed_start(fast_problem, 0.01, 1)
    cg = compute_cost_and_gradient(fast_problem, K)
    assert cg.cost == compute_cost(fast_problem, K)
    G = _central_differences(fast_problem, K)
    assert np.linalg.norm(G - cg.gradient) / np.linalg.norm(G) < 1e-5


def test_gradient_matches_central_differences_three_robots():
    problem = _triangle_problem()
    K = _perturbed_start(problem, 0.01, 2)
    G = _central_differences(problem, K)
    grad = compute_cost_and_gradient(problem, K).gradient
    assert np.linalg.norm(G - grad) / np.linalg.norm(G) < 1e-5


def test_problem_arrays_are_read_only(fast_problem):
    for arr in (fast_problem.x_e, fast_problem.x0, fast_problem.Q, fast_problem.R, fast_problem.grouped.X0):
        with pytest.raises(ValueError, match="read-only"):
            arr[0] = 1.0


def test_bad_input_is_rejected(fast_problem):
    p = fast_problem
    args = dict(
        model=p.model,
        edges=[(0, 1)],
        x_e=p.x_e,
        x0=p.x0,
        Q=1.0,
        R=20.0,
        S=1.0,
        q_bar=1000.0,
        T=20.0,
        step=0.01,
    )

    def build(**kw):
        return build_cost_problem(**{**args, **kw})

    with pytest.raises(ConfigError, match="state weight Q must be symmetric positive semi-definite"):
        build(Q=-np.eye(18))
    with pytest.raises(ConfigError, match="terminal weight S must be symmetric positive semi-definite"):
        build(S=np.diag([-1.0] + [1.0] * 17))
    with pytest.raises(ConfigError, match="input weight R must be symmetric positive definite"):
        build(R=0.0)
    R = np.eye(12)
    R[0, 1] = 0.5
    with pytest.raises(ConfigError, match="input weight R must be symmetric"):
        build(R=R)
    with pytest.raises(ShapeError, match=r"state weight Q: expected shape \(18, 18\) but received \(9, 9\)"):
        build(Q=np.eye(9))
    with pytest.raises(
        ShapeError, match=r"input weight R: expected shape \(12, 12\) but received \(18, 18\)"
    ):
        build(R=np.eye(18))
    with pytest.raises(
        ShapeError, match=r"terminal weight S: expected shape \(18, 18\) but received \(12, 12\)"
    ):
        build(S=np.eye(12))
    with pytest.raises(ConfigError, match="initial conditions x0: expected at least one row"):
        build(x0=np.zeros((0, 18)))
    with pytest.raises(ConfigError, match=r"q_bar must be >= 0 for every edge; received \[-1\.0\]"):
        build(q_bar=-1.0)
    with pytest.raises(ConfigError, match="initial conditions x0: every entry must be finite"):
        build(x0=np.full((1, 18), np.nan))
    with pytest.raises(
        ShapeError, match=r"initial conditions x0: expected shape \(S, 18\) but received \(5, 9\)"
    ):
        build(x0=p.x0[:, :9])
    with pytest.raises(ShapeError, match=r"goal x_e: expected shape \(18,\) but received \(17,\)"):
        build(x_e=p.x_e[:17])
    bad = p.x0.copy()
    bad[2, 0] += 0.01  # robot 0's desired position 1 cm away from its position
    with pytest.raises(ConfigError, match=r"initial conditions x0 breaks Assumption 2.*0\.01 m"):
        build(x0=bad)
    moving = p.x_e.copy()
    moving[6] = 0.1
    with pytest.raises(ConfigError, match="goal x_e must be at rest"):
        build(x_e=moving)
    with pytest.raises(ConfigError, match="refers to robot 2, which does not exist"):
        build(edges=[(0, 2)])
    for T in (0.0, -1.0):
        with pytest.raises(ConfigError, match=r"horizon T \[s\] must be > 0"):
            build(T=T)
    with pytest.raises(ShapeError, match=r"gain K: expected shape \(12, 18\) but received \(18, 12\)"):
        compute_cost(p, np.zeros((18, 12)))


def _discrete_cost_readable(problem, K):
    """The same discretised J, written plainly: state order of the model, dense Q̄_k on x̄ = [x̃; 1], one step at a
    time (slow, readable reference for the grouped, chunked implementation)."""
    import scipy.linalg

    from controller.rigidity import build_extended_rigidity_matrix

    A_cl = problem.model.A - problem.model.B @ K
    Phi = scipy.linalg.expm(A_cl * problem.h)
    Qbars = [
        build_extended_rigidity_matrix(e, problem.x_e, problem.model.n_robots) for e in problem.edges.edges
    ]
    w = problem.quadrature_weights()
    total = 0.0
    for x in problem.X0:
        for k in range(problem.n_intervals + 1):
            xbar = np.append(x, 1.0)
            rig = sum((q * (xbar @ Qb @ xbar)) ** 2 for q, Qb in zip(problem.q_bar, Qbars, strict=True))
            u = -K @ x
            total += w[k] * (rig + u @ problem.R @ u + x @ problem.Q @ x)
            if k < problem.n_intervals:
                x = Phi @ x
        total += x @ problem.S @ x
    return total / problem.n_ics


def test_fast_evaluation_equals_a_readable_reference():
    problem = _triangle_problem(T=2.0)
    K = _perturbed_start(problem, 0.01, 5)
    assert compute_cost(problem, K) == pytest.approx(_discrete_cost_readable(problem, K), rel=1e-10)
