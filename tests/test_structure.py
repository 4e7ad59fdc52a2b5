"""Decentralised gains (controller.structure and design_gain's mask): patterns, start, projected gradient, design."""

import dataclasses

import numpy as np
import pytest

from controller.config import preset
from controller.cost import compute_closed_loop, compute_cost, compute_spectral_abscissa
from controller.design import BfgsSettings, design_gain
from controller.lqr import design_lqr
from controller.structure import (
    OWN_LOOP_MARGIN_FACTORS,
    build_communication_graph,
    build_gain_mask,
    design_structured_gain,
    find_structured_start,
    list_start_candidates,
    list_structure_names,
    list_unlinked_rigid_edges,
)
from controller.wolfe_search import GainObjective
from coopsim.errors import ConfigError, DesignError
from experiments.threads import limit_blas_threads

PATH3 = ((0, 1), (1, 2))


@pytest.fixture(scope="module", autouse=True)
def _one_blas_thread():
    limit_blas_threads(1)


@pytest.fixture(scope="module")
def fast():
    cfg = preset("fast")
    return cfg.build_cost_problem(), cfg.bfgs_settings()


@pytest.fixture(scope="module")
def fast_designs(fast):
    problem, settings = fast
    return {name: design_structured_gain(problem, name, settings) for name in ("full", "local")}


def _line_of_three(T=5.0, max_iterations=40):
    """N = 3 in a 0.6 m line along x, moving 1 m and turning 90°; rigid edges (0, 1), (1, 2) (a path)."""

    def state(center, angle):
        pts = np.asarray(center) + 0.3 * np.outer(np.arange(-1, 2), [np.cos(angle), np.sin(angle), 0.0])
        return tuple(np.concatenate([np.concatenate([p, p, np.zeros(3)]) for p in pts]).tolist())

    return dataclasses.replace(
        preset("fast"),
        n_robots=3,
        edges=PATH3,
        T=T,
        max_iterations=max_iterations,
        start=state((1.0, 0.5, 1.0), 0.0),
        goal=state((0.2, -0.1, 1.0), np.pi / 2),
    )


def test_masks_follow_the_communication_graph():
    local = build_gain_mask("local", 3, PATH3)
    assert local.shape == (18, 27) and local.dtype == np.bool_
    np.testing.assert_array_equal(local, np.kron(np.eye(3, dtype=bool), np.ones((6, 9), dtype=bool)))
    assert build_gain_mask("full", 3, PATH3).all()
    formation = build_gain_mask("formation", 3, PATH3)
    talks = formation[::6, ::9]  # one entry per (robot i's command, robot j's state) block
    np.testing.assert_array_equal(talks, [[1, 1, 0], [1, 1, 1], [0, 1, 1]])
    assert all(
        np.all(formation[6 * i : 6 * i + 6, 9 * j : 9 * j + 9] == talks[i, j])
        for i in range(3)
        for j in range(3)
    )
    np.testing.assert_array_equal(build_gain_mask([(2, 1), (0, 1)], 3, [(0, 2)]), formation)
    np.testing.assert_array_equal(build_gain_mask([], 3, PATH3), local)
    assert build_communication_graph("formation", 3, PATH3) == PATH3
    for name in list_structure_names():  # every name listed is one the mask builder takes
        assert build_gain_mask(name, 3, PATH3).shape == (18, 27)


def test_unknown_structure_and_bad_links_are_config_errors():
    with pytest.raises(
        ConfigError,
        match=f"unknown gain structure 'ring'; valid structures: {', '.join(list_structure_names())}",
    ):
        build_gain_mask("ring", 3, PATH3)
    with pytest.raises(
        ConfigError,
        match=r"communication graph: edge \(0, 3\) refers to robot 3, which does not exist; robots are numbered 0\.\.2",
    ):
        build_gain_mask([(0, 3)], 3, PATH3)
    with pytest.raises(ConfigError, match=r"communication graph: edge \(1, 1\) joins a robot to itself"):
        build_gain_mask([(1, 1)], 3, PATH3)
    with pytest.raises(
        ConfigError, match=f"expected one of {', '.join(list_structure_names())} or a list of robot"
    ):
        build_gain_mask(7, 3, PATH3)


def test_design_gain_rejects_a_bad_mask(fast):
    problem, settings = fast
    m = problem.model
    K = design_lqr(m.A, m.B, 1.0, 20.0, margin=0.01).K
    with pytest.raises(ConfigError, match=r"gain mask: expected a bool array of shape \(12, 18\)"):
        design_gain(problem, K, settings, mask=np.ones((12, 18)))
    with pytest.raises(ConfigError, match="all-False mask"):
        design_gain(problem, K, settings, mask=np.zeros((12, 18), dtype=bool))
    with pytest.raises(ConfigError, match=r"expected exactly 0\.0 outside the gain mask; 108 entries"):
        design_gain(problem, K, settings, mask=build_gain_mask("local", 2, [(0, 1)]))


def test_full_mask_gives_the_unstructured_gain(fast):
    problem, _ = fast
    m = problem.model
    K = design_lqr(m.A, m.B, 1.0, 20.0, margin=0.01).K
    settings = BfgsSettings(margin=0.01, max_iterations=30)
    plain = design_gain(problem, K, settings)
    masked = design_gain(problem, K, settings, mask=np.ones(K.shape, dtype=bool))
    np.testing.assert_allclose(masked.K, plain.K, rtol=1e-12, atol=1e-12 * np.abs(plain.K).max())
    np.testing.assert_allclose(masked.cost_history, plain.cost_history, rtol=1e-12)


def test_projected_gradient_matches_central_differences_on_the_pattern(fast):
    problem, _ = fast
    mask = build_gain_mask("local", 2, [(0, 1)])
    free = np.flatnonzero(mask)
    K = find_structured_start(problem, mask, 0.01).K
    rng = np.random.default_rng(7)
    K = np.where(mask, K + 0.05 * np.abs(K).max() * rng.standard_normal(K.shape), 0.0)
    obj = GainObjective(problem, K.shape, 0.01, free)
    k = obj.free_entries(K)
    assert k.size == 108 and obj.gain(k)[~mask].tolist() == [0.0] * (12 * 18 - 108)
    cost, g = obj.cost_and_grad(k)
    assert cost == compute_cost(problem, K)
    fd = np.empty_like(k)
    for a in range(k.size):
        e = np.zeros_like(k)
        e[a] = 1e-6 * max(1.0, abs(k[a]))
        fd[a] = (obj.cost(k + e) - obj.cost(k - e)) / (2 * e[a])
    assert np.linalg.norm(fd - g) / np.linalg.norm(fd) < 1e-5


def test_local_design_keeps_the_pattern_the_margin_and_sits_between_full_and_its_start(fast, fast_designs):
    problem, settings = fast
    local, full = fast_designs["local"], fast_designs["full"]
    r = local.result
    assert r.K[~local.mask].tolist() == [0.0] * int((~local.mask).sum())  # exactly zero, not merely small
    assert np.all(r.K[local.mask] != 0.0)
    assert local.links == () and r.stop_reason == "gradient_norm"
    a = compute_spectral_abscissa(compute_closed_loop(problem, r.K))  # on the coupled team
    assert a == r.spectral_abscissa and a <= -settings.margin
    assert np.all(np.diff(r.cost_history) < 0)
    assert r.cost >= full.result.cost - 1e-6 * full.result.cost
    assert r.cost <= local.start.cost and local.start.cost == r.history[0].cost
    # the full structure starts where the unstructured design does and ends at its golden cost (test_design.py)
    assert full.start.method == "truncated_lqr" and full.mask.all()
    assert full.result.cost == pytest.approx(186.795, abs=0.01)


def test_own_block_lqr_on_the_team_model_leaves_a_slow_shared_mode(fast):
    # the figures: each robot's own block of (A, B), Q = I, R = 1000 I, σ = 0.01, block-diagonal on the team
    problem, _ = fast
    m = problem.model

    def own_block_lqr(R, sigma):
        K = np.zeros((12, 18))
        for i in range(2):
            x, u = slice(9 * i, 9 * i + 9), slice(6 * i, 6 * i + 6)
            K[u, x] = design_lqr(m.A[x, x], m.B[x, u], 1.0, R, margin=sigma).K
        return compute_spectral_abscissa(compute_closed_loop(problem, K))

    assert -1e-6 < own_block_lqr(1000.0, 0.01) < 0.0
    assert own_block_lqr(1.0, 1.0) == pytest.approx(-0.0343, abs=5e-4)
    # the start's per-robot LQR designs each loop without the object's spring: the relative modes keep the margin
    mask = build_gain_mask("local", 2, [(0, 1)])
    candidates = dict(list_start_candidates(problem, mask, 0.01))
    own_loops = {f"own_loop_lqr(sigma={0.01 * factor:g})" for factor in OWN_LOOP_MARGIN_FACTORS}
    assert set(candidates) == {"truncated_lqr", *own_loops}
    for K in candidates.values():
        assert np.all(K[~mask] == 0.0)
    own = compute_spectral_abscissa(compute_closed_loop(problem, candidates["own_loop_lqr(sigma=0.01)"]))
    assert own <= -0.01


def test_no_structured_start_is_a_design_error(fast, monkeypatch):
    # a block-diagonal start exists even for σ = 30 1/s (each robot's actuation dominates the object's coupling),
    # so the failure is forced: the only candidate is K = 0, whose closed loop A has zero eigenvalues
    import controller.structure

    problem, _ = fast
    mask = build_gain_mask("local", 2, [(0, 1)])
    assert find_structured_start(problem, mask, 30.0).spectral_abscissa <= -30.0
    monkeypatch.setattr(
        controller.structure, "list_start_candidates", lambda *a: [("zero", np.zeros((12, 18)))]
    )
    with pytest.raises(
        DesignError,
        match=r"no structured start stabilises the team with margin σ = 0\.01 .*candidates tried: zero: ",
    ):
        design_structured_gain(problem, "local", BfgsSettings(margin=0.01))


def test_a_graph_that_leaves_out_a_rigid_edge_is_allowed_and_formation_improves_on_local():
    cfg = _line_of_three()
    problem, settings = cfg.build_cost_problem(), cfg.bfgs_settings()
    # robots 1 and 2 are joined by a rigid edge but do not communicate: allowed, the object couples them
    assert list_unlinked_rigid_edges([(0, 1)], 3, PATH3) == ((1, 2),)
    assert list_unlinked_rigid_edges("formation", 3, PATH3) == ()
    partial = design_structured_gain(problem, [(0, 1)], settings)
    assert partial.structure == "graph[(0, 1)]" and partial.links == ((0, 1),)
    K = partial.result.K
    assert np.all(K[12:18, 0:9] == 0.0) and np.all(K[6:12, 18:27] == 0.0) and np.all(K[0:6, 18:27] == 0.0)
    assert partial.result.spectral_abscissa <= -settings.margin
    assert partial.result.cost < partial.start.cost
    # formation from the local design: a valid structured start (local ⊂ formation), and it can only improve
    local = design_structured_gain(problem, "local", settings)
    formation = design_structured_gain(problem, "formation", settings, K_start=local.result.K)
    assert formation.start.method == "given" and formation.start.cost == local.result.cost
    assert formation.result.cost < local.result.cost
    assert np.all(formation.result.K[~formation.mask] == 0.0)
    assert formation.result.spectral_abscissa <= -settings.margin
