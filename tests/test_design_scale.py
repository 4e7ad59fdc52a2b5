"""Designs for large teams: limited-memory BFGS against the dense one, the memory estimate, the refusal.

Teams are regular polygons on the linear model (no MuJoCo), the ``fast`` weights; a short horizon keeps them quick.
"""

import dataclasses
import tracemalloc

import numpy as np
import pytest

from controller.config import preset
from controller.cost import compute_cost_and_gradient
from controller.design import (
    DENSE_LIMIT,
    STOP_GRADIENT,
    BfgsSettings,
    design_gain,
    estimate_gain_design_memory,
)
from controller.design_memory import (
    FLOAT_BYTES,
    DesignMemory,
    check_design_memory,
    compute_design_memory,
    format_bytes,
    read_available_memory,
)
from controller.lqr import design_lqr
from controller.quasi_newton import (
    SOLVER_DENSE,
    SOLVER_LIMITED,
    DenseInverseHessian,
    LimitedMemoryInverseHessian,
)
from controller.structure import build_gain_mask, design_structured_gain
from coopsim.errors import ConfigError, DesignError
from experiments.threads import limit_blas_threads


@pytest.fixture(scope="module", autouse=True)
def _one_blas_thread():
    limit_blas_threads(1)


def _polygon(n: int, center, angle: float, radius: float = 0.3) -> tuple[float, ...]:
    a = angle + 2 * np.pi * np.arange(n) / n
    pts = radius * np.stack([np.cos(a), np.sin(a), np.zeros(n)], axis=1) + np.asarray(center)
    return tuple(np.concatenate([np.concatenate([p, p, np.zeros(3)]) for p in pts]).tolist())


def _ring(n: int, T: float = 5.0, **changes):
    """N robots on a 0.3 m N-gon moving 1.1 m and turning 90°; all pairs rigid for N ≤ 3, else the ring."""
    edges = None if n <= 3 else tuple(sorted(tuple(sorted((i, (i + 1) % n))) for i in range(n)))
    cfg = dataclasses.replace(
        preset("fast"),
        n_robots=n,
        edges=edges,
        T=T,
        start=_polygon(n, (1.0, 0.5, 1.0), 0.0),
        goal=_polygon(n, (0.0, 0.0, 1.0), np.pi / 2),
        **changes,
    )
    problem = cfg.build_cost_problem()
    K0 = design_lqr(problem.model.A, problem.model.B, cfg.Q, cfg.R, margin=cfg.margin).K
    return cfg, problem, K0


@pytest.fixture(scope="module")
def three():
    cfg, problem, K0 = _ring(3, max_iterations=3000)
    designs = {
        s: design_gain(problem, K0, dataclasses.replace(cfg.bfgs_settings(), solver=s))
        for s in (SOLVER_DENSE, SOLVER_LIMITED)
    }
    return cfg, problem, K0, designs


def test_limited_memory_reaches_the_dense_cost_with_the_same_stopping_rule(three):
    """Same start, line search, margin and stopping rule (‖∇J‖ ≤ grad_rtol·‖∇J(K_0)‖): J within 0.1 %."""
    cfg, problem, _, designs = three
    dense, limited = designs[SOLVER_DENSE], designs[SOLVER_LIMITED]
    assert (dense.solver, limited.solver) == (SOLVER_DENSE, SOLVER_LIMITED)
    for r in (dense, limited):
        assert r.stop_reason == STOP_GRADIENT
        assert r.spectral_abscissa <= -cfg.margin
        assert np.all(np.diff(r.cost_history) < 0)
    assert limited.cost == pytest.approx(dense.cost, rel=1e-3)
    assert limited.cost < 0.5 * limited.history[0].cost  # it did descend: the tolerance is not what passes it
    assert not np.array_equal(limited.K, dense.K)


def test_the_gradient_stopping_test_holds_at_the_returned_gain(three):
    cfg, problem, _, designs = three
    for r in designs.values():
        cg = compute_cost_and_gradient(problem, r.K)
        assert cg.cost == r.cost
        assert np.linalg.norm(cg.gradient) <= cfg.grad_rtol * r.history[0].grad_norm


def test_auto_uses_the_dense_model_up_to_the_limit_and_limited_memory_beyond():
    s = BfgsSettings()
    assert s.choose_solver(DENSE_LIMIT) == SOLVER_DENSE
    assert s.choose_solver(DENSE_LIMIT + 1) == SOLVER_LIMITED
    assert BfgsSettings(solver=SOLVER_LIMITED).choose_solver(1) == SOLVER_LIMITED
    assert BfgsSettings(solver=SOLVER_DENSE).choose_solver(10**9) == SOLVER_DENSE
    # every built-in team (N ≤ 4: 864 entries) and N = 6 (1944) keep the dense design, N = 7 (2646) does not
    assert 54 * 6**2 <= DENSE_LIMIT < 54 * 7**2
    cfg, problem, K0 = _ring(2, max_iterations=3)
    r = design_gain(problem, K0, dataclasses.replace(cfg.bfgs_settings(), dense_limit=215))
    assert r.solver == SOLVER_LIMITED and r.memory.solver == SOLVER_LIMITED
    assert (
        design_gain(problem, K0, dataclasses.replace(cfg.bfgs_settings(), dense_limit=216)).solver
        == SOLVER_DENSE
    )


def test_bad_solver_settings_are_config_errors():
    with pytest.raises(ConfigError, match="solver: expected one of auto, bfgs, lbfgs; received 'newton'"):
        BfgsSettings(solver="newton")
    with pytest.raises(ConfigError, match="lbfgs_pairs must be an integer >= 1"):
        BfgsSettings(lbfgs_pairs=0)
    with pytest.raises(ConfigError, match=r"memory_budget \[bytes\] must be an integer >= 1"):
        BfgsSettings(memory_budget=0)


def test_two_loop_recursion_is_the_dense_bfgs_matrix_built_from_the_same_pairs():
    """H g by the two-loop recursion equals the dense BFGS inverse built from H_0 = γ I by the same m updates."""
    rng = np.random.default_rng(3)
    n, m = 12, 5
    X = rng.standard_normal((n, n))
    A = X @ X.T + n * np.eye(n)  # the Hessian of a quadratic: every pair has pᵀq > 0
    limited = LimitedMemoryInverseHessian(n, m)
    pairs = []
    for _ in range(m + 3):  # more pairs than the memory: the oldest drop out
        p = rng.standard_normal(n)
        limited.update(p, A @ p)
        pairs.append((p, A @ p))
    kept = pairs[-m:]
    p_new, q_new = kept[-1]
    D = (p_new @ q_new) / (q_new @ q_new) * np.eye(n)
    for p, q in kept:
        rho = 1.0 / (p @ q)
        V = np.eye(n) - rho * np.outer(q, p)
        D = V.T @ D @ V + rho * np.outer(p, p)
    g = rng.standard_normal(n)
    np.testing.assert_allclose(limited.compute_direction(g), -D @ g, rtol=1e-10, atol=1e-12)
    # a pair without positive curvature is not stored
    limited.update(np.ones(n), -np.ones(n))
    assert len(limited.pairs) == m and limited.pairs[-1][0] is not None
    np.testing.assert_allclose(limited.compute_direction(g), -D @ g, rtol=1e-10, atol=1e-12)


def test_dense_model_is_scaled_on_its_first_update_and_reset_to_steepest_descent():
    rng = np.random.default_rng(4)
    H = DenseInverseHessian(4)
    g = rng.standard_normal(4)
    np.testing.assert_array_equal(H.compute_direction(g), -g)
    p, q = rng.standard_normal(4), rng.standard_normal(4)
    q = q if p @ q > 0 else -q
    H.update(p, q)
    assert H.is_scaled
    np.testing.assert_allclose(H.D @ q, p, rtol=1e-12)  # the secant condition
    H.reset()
    assert not H.is_scaled


def test_memory_estimate_parts_follow_the_formula():
    m = compute_design_memory(50, 50, 5, 1000, 54 * 50**2, SOLVER_DENSE, 10)
    nx, nu, n_free = 450, 300, 135_000
    assert m.inverse_hessian == FLOAT_BYTES * 2 * n_free**2  # 272 GiB: D and its update's outer product
    assert m.vectors == FLOAT_BYTES * 12 * n_free
    assert m.lqr == FLOAT_BYTES * 10 * (2 * nx + nu) ** 2
    assert m.problem == FLOAT_BYTES * (10 * nx**2 + 2 * 150 * 150)
    assert m.evaluation == FLOAT_BYTES * (3 * 1017 * 5 * nx + 20 * nx**2 + 1024 * (12 * 50 + nx))
    assert m.total == m.problem + m.evaluation + m.inverse_hessian + m.vectors
    assert m.largest_part() == ("inverse_hessian", m.inverse_hessian)
    limited = compute_design_memory(50, 50, 5, 1000, n_free, SOLVER_LIMITED, 10)
    assert limited.inverse_hessian == FLOAT_BYTES * 2 * 10 * n_free
    assert limited.total < 2**30 < m.total / 100
    assert format_bytes(m.inverse_hessian) == "272 GiB"
    with pytest.raises(ConfigError, match="solver: expected one of bfgs, lbfgs"):
        DesignMemory(2, 1, "auto", 0, 0, 0, 0, 0)


@pytest.mark.parametrize(("n", "solver"), [(4, SOLVER_DENSE), (8, SOLVER_LIMITED)])
def test_memory_estimate_bounds_the_measured_peak_within_a_factor_of_1_6(n, solver):
    """tracemalloc peak of building the problem, the start LQR and a short design against the estimate."""
    tracemalloc.start()
    try:
        cfg, problem, K0 = _ring(n, T=20.0, max_iterations=4)
        # two pairs, four steps: the limited memory is full, as it is for the rest of a long design
        settings = dataclasses.replace(cfg.bfgs_settings(), solver=solver, lbfgs_pairs=2)
        r = design_gain(problem, K0, settings)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert r.memory.solver == solver
    assert peak <= r.memory.total <= 1.6 * peak, (format_bytes(peak), r.memory.describe())


def test_a_design_beyond_the_budget_is_refused_before_anything_is_allocated():
    cfg, problem, _ = _ring(4)
    need = estimate_gain_design_memory(problem, cfg.bfgs_settings())
    assert need.solver == SOLVER_DENSE and need.total > 10 * 2**20
    settings = dataclasses.replace(cfg.bfgs_settings(), memory_budget=need.total - 1)
    unstable = np.zeros((problem.model.n_inputs, problem.model.n_states))  # would fail the margin check next
    tracemalloc.start()
    try:
        with pytest.raises(DesignError) as info:
            design_gain(problem, unstable, settings)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    message = str(info.value)
    assert "N = 4 robots" in message and format_bytes(need.total) in message
    assert (
        f"the memory budget is {format_bytes(need.total - 1)}" in message
        and "refused before it started" in message
    )
    assert peak < 2**20  # nothing of the need (≥ 10 MiB) was allocated
    design_gain(
        problem,
        design_lqr(problem.model.A, problem.model.B, 1.0, 20.0, margin=0.01).K,
        dataclasses.replace(settings, memory_budget=need.total, max_iterations=1),
    )  # exactly the need: runs


def test_a_fifty_robot_dense_design_is_refused_on_this_machine_and_auto_chooses_limited_memory():
    """Issue 28: N = 50 died with a MemoryError (dense D over 135,000 entries); now a clear error, or L-BFGS."""
    cfg, problem, _ = _ring(50)
    zeros = np.zeros((problem.model.n_inputs, problem.model.n_states))
    with pytest.raises(
        DesignError,
        match=r"N = 50 robots \(135000 free gain entries, dense BFGS\) needs 272 GiB \(inverse Hessian 272 GiB, .*available",
    ):
        design_gain(problem, zeros, dataclasses.replace(cfg.bfgs_settings(), solver=SOLVER_DENSE))
    auto = estimate_gain_design_memory(problem, cfg.bfgs_settings())
    assert auto.solver == SOLVER_LIMITED and auto.total < 2**30
    check_design_memory(auto)  # fits this machine


def test_the_structured_gain_counts_only_its_free_entries_and_is_refused_before_its_start_search(monkeypatch):
    import controller.structure as structure

    cfg, problem, _ = _ring(12)
    mask = build_gain_mask("local", 12, cfg.edges)
    need = estimate_gain_design_memory(problem, cfg.bfgs_settings(), mask)
    assert need.n_free == 12 * 54 and need.solver == SOLVER_DENSE
    assert estimate_gain_design_memory(problem, cfg.bfgs_settings()).solver == SOLVER_LIMITED

    def no_start_search(*_args):
        raise AssertionError("the start search ran before the memory check")

    monkeypatch.setattr(structure, "find_structured_start", no_start_search)
    settings = dataclasses.replace(cfg.bfgs_settings(), memory_budget=need.total - 1)
    with pytest.raises(DesignError, match=r"N = 12 robots \(648 free gain entries, dense BFGS\)"):
        design_structured_gain(problem, "local", settings)


def test_available_memory_is_read_from_proc_meminfo_or_sysconf(monkeypatch, tmp_path):
    import controller.design_memory as dm

    found = read_available_memory()
    assert found is not None and found[0] > 0
    meminfo = tmp_path / "meminfo"
    meminfo.write_text("MemTotal:       1000 kB\nMemAvailable:    2048 kB\n")
    monkeypatch.setattr(dm, "MEMINFO", meminfo)
    assert read_available_memory() == (2048 * 1024, f"MemAvailable in {meminfo}")
    monkeypatch.setattr(dm, "MEMINFO", tmp_path / "missing")
    fallback = read_available_memory()
    assert fallback is not None and fallback[1].startswith("os.sysconf")
