"""Algorithm 1 on the two presets: convergence, monotone cost, stability guard, formation error, determinism.

The formation error is measured on the linear closed loop (controller.linear, exact propagation, dt = 0.01 s over
0–600 s, long enough for both gains to reach the goal): the largest |‖ξ_1 − ξ_2‖ − 0.56 m| over the grid and over the
five initial conditions. Golden costs (regenerate with ``coopsim design --preset fast|paper``, see design.json).
"""

import dataclasses

import numpy as np
import pytest

from controller.config import preset
from controller.cost import (
    compute_closed_loop,
    compute_cost,
    compute_cost_and_gradient,
    compute_spectral_abscissa,
)
from controller.design import (
    STOP_COST_CHANGE,
    STOP_GRADIENT,
    STOP_LINE_SEARCH,
    STOP_MAX_ITERATIONS,
    STOP_TIME,
    BfgsSettings,
    design_gain,
)
from controller.linear import formation_error, simulate_linear
from controller.lqr import design_lqr
from controller.pipeline import run_design
from controller.quasi_newton import update_inverse_hessian
from controller.wolfe_search import GainObjective, find_wolfe_step
from coopsim.errors import ConfigError, DesignError
from experiments.threads import limit_blas_threads

GOLDEN_COST = {"fast": (186.795, 0.01), "paper": (19.462, 0.01)}
MIN_FORMATION_RATIO = {"fast": 20.0, "paper": 5.0}


@pytest.fixture(scope="module", autouse=True)
def _one_blas_thread():
    limit_blas_threads(1)


def _fast_start(margin=0.01):
    """The fast preset's cost problem and its margin-σ LQR start (Q = I, R = 20 I, as run_design makes it)."""
    problem = preset("fast").build_cost_problem()
    return problem, design_lqr(problem.model.A, problem.model.B, 1.0, 20.0, margin=margin).K


@pytest.fixture(scope="module")
def designs():
    return {name: run_design(preset(name)) for name in ("fast", "paper")}


@pytest.mark.parametrize("name", ["fast", "paper"])
def test_design_converges_with_monotone_cost(designs, name):
    team = designs[name]
    r = team.result
    assert r.stop_reason == STOP_GRADIENT
    assert r.grad_norm <= r.history[0].grad_norm / 100
    costs = r.cost_history
    assert np.all(np.diff(costs) < 0), "every accepted BFGS step lowers the cost"
    assert r.cost == pytest.approx(GOLDEN_COST[name][0], abs=GOLDEN_COST[name][1])
    assert r.cost < team.baseline_cost
    assert r.spectral_abscissa <= -team.config.margin
    # the recorded final figures are those of the returned gain
    cg = compute_cost_and_gradient(team.problem, r.K)
    assert cg.cost == r.cost and np.linalg.norm(cg.gradient) == r.grad_norm


@pytest.mark.parametrize("name", ["fast", "paper"])
def test_relaxed_design_keeps_the_formation_far_better_than_lqr(designs, name):
    team = designs[name]
    c = team.config
    errors = {}
    for label, K in (("relaxed", team.result.K), ("lqr", team.baseline.K)):
        traj = simulate_linear(
            team.model.A, team.model.B, K, c.goal, team.problem.x0, duration=600.0, dt=0.01
        )
        errors[label] = formation_error(traj, c.edges, c.goal)
    assert errors["lqr"] == pytest.approx(0.164, abs=0.002)  # docs/presets.md: 164 mm on the linear model
    assert errors["lqr"] / errors["relaxed"] >= MIN_FORMATION_RATIO[name], errors


def test_identical_inputs_give_an_identical_gain():
    cfg = dataclasses.replace(preset("fast"), max_iterations=15)
    a, b = run_design(cfg), run_design(cfg)
    assert a.result.K.tobytes() == b.result.K.tobytes()
    assert a.result.cost_history.tobytes() == b.result.cost_history.tobytes()


def test_caps_and_stop_reasons():
    problem, start = _fast_start()
    r = design_gain(problem, start, BfgsSettings(margin=0.01, max_iterations=3))
    assert (r.stop_reason, r.iterations, len(r.history)) == (STOP_MAX_ITERATIONS, 3, 4)
    assert all(h.step > 0 and h.evaluations >= 1 and h.time >= 0 for h in r.history[1:])
    r = design_gain(problem, start, BfgsSettings(margin=0.01, max_time=1e-9))
    assert (r.stop_reason, r.iterations) == (STOP_TIME, 0)


def test_non_stabilising_start_is_rejected():
    problem = preset("fast").build_cost_problem()
    with pytest.raises(DesignError, match=r"does not stabilise the team with margin σ = 0\.01"):
        design_gain(problem, np.zeros((12, 18)), BfgsSettings(margin=0.01))


def test_stability_guard_uses_the_margin_not_zero():
    # LQR for A + 0.004 I leaves the slowest mode at about −0.008 1/s: stable, but inside the margin σ = 0.01
    problem, K_in = _fast_start(margin=0.004)
    _, K_out = _fast_start(margin=0.01)
    a_in, a_out = (compute_spectral_abscissa(compute_closed_loop(problem, K)) for K in (K_in, K_out))
    assert -0.01 < a_in < 0.0 and a_out <= -0.01
    obj = GainObjective(problem, K_in.shape, margin=0.01)
    assert not obj.stable(K_in.ravel()) and obj.stable(K_out.ravel())
    with pytest.raises(DesignError, match=r"real part -0\.00[0-9]+ \(needs <= -0\.01\)"):
        design_gain(problem, K_in, BfgsSettings(margin=0.01))


def test_line_search_rejects_gains_without_margin_and_returns_a_wolfe_step():
    problem, K = _fast_start()
    settings = BfgsSettings(margin=0.01)
    obj = GainObjective(problem, K.shape, margin=settings.margin)
    evaluated = []  # the slowest eigenvalue of every gain whose cost the line search asked for
    cost, cost_and_grad = obj.cost, obj.cost_and_grad

    def spy(fn):
        def wrapped(k):
            evaluated.append(compute_spectral_abscissa(compute_closed_loop(problem, k.reshape(K.shape))))
            return fn(k)

        return wrapped

    obj.cost, obj.cost_and_grad = spy(cost), spy(cost_and_grad)
    cg = compute_cost_and_gradient(problem, K)
    g0 = cg.gradient.ravel()
    d = -g0
    huge = 10.0 * np.linalg.norm(K) / np.linalg.norm(d)  # a step 10× the gain itself: unstable
    assert compute_spectral_abscissa(compute_closed_loop(problem, K + huge * d.reshape(K.shape))) > 0.0
    trial = find_wolfe_step(obj, K.ravel(), cg.cost, g0, d, huge, settings)
    assert trial is not None and evaluated
    assert max(evaluated) <= -settings.margin, "a gain inside the margin was evaluated, not rejected"
    K_new = K + trial.alpha * d.reshape(K.shape)
    assert compute_spectral_abscissa(compute_closed_loop(problem, K_new)) <= -settings.margin
    # weak Wolfe (eq. 26): sufficient decrease and curvature, at the returned step
    assert compute_cost(problem, K_new) == trial.cost
    assert trial.cost <= cg.cost + settings.c1 * trial.alpha * (g0 @ d)
    assert trial.grad @ d >= settings.c2 * (g0 @ d)
    assert trial.evaluations == len(evaluated)
    # a far too short first trial passes Armijo but not the curvature condition: the step must grow
    tiny = 1e-9 * np.linalg.norm(K) / np.linalg.norm(d)
    short = find_wolfe_step(obj, K.ravel(), cg.cost, g0, d, tiny, settings)
    assert short is not None and short.alpha >= 4 * tiny
    assert short.grad @ d >= settings.c2 * (g0 @ d)


def test_stops_on_relative_cost_change():
    problem, K = _fast_start()
    r = design_gain(problem, K, BfgsSettings(margin=0.01, grad_rtol=1e-30, cost_rtol=1e-3))
    assert r.stop_reason == STOP_COST_CHANGE and 1 <= r.iterations < 1000
    last, before = r.history[-1].cost, r.history[-2].cost
    assert abs(before - last) <= 1e-3 * abs(last)
    earlier = [
        abs(a.cost - b.cost) / abs(b.cost) for a, b in zip(r.history[:-2], r.history[1:-1], strict=True)
    ]
    assert min(earlier) > 1e-3


def test_stops_when_the_line_search_fails():
    # one trial per line search and a first step 100× the gain: the only trial is unstable, nothing is accepted
    problem, K = _fast_start()
    r = design_gain(problem, K, BfgsSettings(margin=0.01, first_step=100.0, max_trials=1))
    assert (r.stop_reason, r.iterations) == (STOP_LINE_SEARCH, 0)
    np.testing.assert_array_equal(r.K, K)


def test_bad_settings():
    with pytest.raises(ConfigError, match="0 < c1 < c2 < 1"):
        BfgsSettings(c1=0.9, c2=0.1)
    with pytest.raises(ConfigError, match="max_iterations must be an integer >= 1"):
        BfgsSettings(max_iterations=0)


def test_three_robot_design_descends_and_keeps_the_margin():
    def triangle(center, angle):
        a = angle + 2 * np.pi * np.arange(3) / 3
        pts = 0.3 * np.stack([np.cos(a), np.sin(a), np.zeros(3)], axis=1) + np.asarray(center)
        return tuple(np.concatenate([np.concatenate([p, p, np.zeros(3)]) for p in pts]).tolist())

    cfg = dataclasses.replace(
        preset("fast"),
        n_robots=3,
        edges=None,
        T=10.0,
        max_iterations=30,
        goal=triangle((0.0, 0.0, 1.0), np.pi / 2),
        start=triangle((1.0, 0.5, 1.0), 0.0),
    )
    team = run_design(cfg)
    assert cfg.edges == ((0, 1), (0, 2), (1, 2))
    assert np.all(np.diff(team.result.cost_history) < 0)
    assert team.result.cost < 0.2 * team.result.history[0].cost
    assert team.result.spectral_abscissa <= -cfg.margin
    assert team.to_design().gains["relaxed"].shape == (18, 27)


def test_inverse_hessian_update_is_the_papers_formula_and_meets_the_secant_condition():
    rng = np.random.default_rng(0)
    X = rng.standard_normal((6, 6))
    D = X @ X.T + np.eye(6)
    p, q = rng.standard_normal(6), rng.standard_normal(6)
    q = q if p @ q > 0 else -q
    r = p - D @ q
    pq = p @ q
    expected = D + (np.outer(r, p) + np.outer(p, r)) / pq - (r @ q) / pq**2 * np.outer(p, p)
    update_inverse_hessian(D, p, q)
    np.testing.assert_allclose(D, expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(D @ q, p, rtol=1e-10)
    np.testing.assert_allclose(D, D.T, atol=1e-12)


def test_run_design_uses_one_blas_thread_and_gives_the_threads_back():
    """run_design limits BLAS to one thread while it runs (a user's own script is not limited by the commands'
    start-up; a threaded OpenBLAS made the fast design ~4× slower on 2 cores) and restores the caller's setting."""
    from threadpoolctl import threadpool_info, threadpool_limits

    def blas_threads() -> set[int]:
        return {lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"}

    seen: list[set[int]] = []
    cfg = dataclasses.replace(preset("fast"), max_iterations=3)
    with threadpool_limits(limits=2, user_api="blas"):
        before = blas_threads()
        run_design(cfg, progress=lambda record: seen.append(blas_threads()))
        after = blas_threads()
    assert seen and all(s == {1} for s in seen)
    assert after == before and before  # (2 where the machine has 2 cores or more)
