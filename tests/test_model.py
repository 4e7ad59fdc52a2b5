"""The team model (paper eqs. 1–14): blocks, equilibrium, layout, bad input."""

import numpy as np
import pytest

from controller.model import build_team_model
from coopsim.errors import ConfigError, ShapeError


def _spd(rng, scale):
    X = rng.standard_normal((3, 3))
    return scale * (np.eye(3) + 0.2 * (X @ X.T))


@pytest.fixture
def imp():
    rng = np.random.default_rng(7)
    return _spd(rng, 10.0), _spd(rng, 80.0), _spd(rng, 120.0)


@pytest.mark.parametrize("n", [2, 3])
def test_blocks_equal_notes_formulas(imp, n):
    M, D, K = imp
    model = build_team_model(M, D, K, n)
    Mi = np.linalg.inv(M)
    Z, I = np.zeros((3, 3)), np.eye(3)
    A_ii = np.block([[Z, Z, Z], [Z, Z, I], [Mi @ K / n, -Mi @ K / n, -Mi @ D]])
    A_ij = np.block([[Z, Z, Z], [Z, Z, Z], [Mi @ K / n, -Mi @ K / n, Z]])
    B_ii = np.block([[I, Z], [Z, Z], [Mi @ D, Mi]])
    assert model.A.shape == (9 * n, 9 * n) and model.B.shape == (9 * n, 6 * n)
    for i in range(n):
        for j in range(n):
            blk = model.A[9 * i : 9 * i + 9, 9 * j : 9 * j + 9]
            np.testing.assert_allclose(blk, A_ii if i == j else A_ij, rtol=0, atol=1e-14)
            bblk = model.B[9 * i : 9 * i + 9, 6 * j : 6 * j + 6]
            np.testing.assert_allclose(bblk, B_ii if i == j else np.zeros((9, 6)), rtol=0, atol=1e-14)


@pytest.mark.parametrize("n", [2, 3])
def test_any_goal_at_rest_with_xi_d_equal_xi_is_an_equilibrium(imp, n):
    model = build_team_model(*imp, n)
    rng = np.random.default_rng(1)
    x_e = np.zeros(9 * n)
    for i in range(n):
        p = rng.standard_normal(3)
        x_e[model.xi_d_index(i)] = p
        x_e[model.xi_index(i)] = p
    np.testing.assert_allclose(model.A @ x_e, 0.0, atol=1e-13)
    x_e[model.xi_dot_index(0)] = 1.0  # a moving robot is not at rest: the check can fail
    assert np.linalg.norm(model.A @ x_e) > 1e-3


def test_paper_goal_is_an_equilibrium():
    from controller.config import PAPER_GOAL

    model = build_team_model(10 * np.eye(3), 80 * np.eye(3), 120 * np.eye(3), 2)
    np.testing.assert_allclose(model.A @ np.array(PAPER_GOAL), 0.0, atol=1e-13)


def test_layout_indices():
    model = build_team_model(np.eye(3), np.eye(3), np.eye(3), 3)
    assert model.xi_d_index(1).tolist() == [9, 10, 11]
    assert model.xi_index(1).tolist() == [12, 13, 14]
    assert model.xi_dot_index(2).tolist() == [24, 25, 26]
    assert model.xi_d_dot_input_index(1).tolist() == [6, 7, 8]
    assert model.f_d_input_index(1).tolist() == [9, 10, 11]
    assert model.xi_indices.tolist() == [3, 4, 5, 12, 13, 14, 21, 22, 23]
    all_idx = np.concatenate([model.xi_d_indices, model.xi_indices, model.xi_dot_indices])
    assert sorted(all_idx.tolist()) == list(range(27))
    with pytest.raises(ConfigError, match="robot index 3 out of range"):
        model.xi_index(3)


@pytest.mark.parametrize("which", [0, 1, 2])
def test_every_impedance_matrix_must_be_symmetric_positive_definite(imp, which):
    name = "MDK"[which]
    mats = list(imp)
    skew = mats[which].copy()
    skew[0, 2] += 0.5  # ‖X − Xᵀ‖_F = 0.5·√2
    with pytest.raises(
        ConfigError, match=rf"impedance {name} must be symmetric; expected ‖X − Xᵀ‖ <= .*, received 0\.707"
    ):
        build_team_model(*[skew if k == which else m for k, m in enumerate(mats)], 2)
    indefinite = np.diag([1.0, 1.0, -1.0])
    with pytest.raises(
        ConfigError,
        match=rf"impedance {name} must be symmetric positive definite; expected every eigenvalue > 0, "
        r"received smallest eigenvalue -1",
    ):
        build_team_model(*[indefinite if k == which else m for k, m in enumerate(mats)], 2)


def test_bad_impedance_and_team_size(imp):
    M, D, K = imp
    bad = M.copy()
    bad[0, 1] += 1.0
    with pytest.raises(ConfigError, match="impedance M must be symmetric"):
        build_team_model(bad, D, K, 2)
    with pytest.raises(ConfigError, match="impedance D must be symmetric positive definite"):
        build_team_model(M, -D, K, 2)
    with pytest.raises(ConfigError, match="impedance K must be symmetric positive definite"):
        build_team_model(M, D, np.diag([1.0, 1.0, 0.0]), 2)
    with pytest.raises(ShapeError, match=r"impedance K: expected shape \(3, 3\) but received \(2, 2\)"):
        build_team_model(M, D, np.eye(2), 2)
    with pytest.raises(ConfigError, match="n_robots must be an integer >= 2"):
        build_team_model(M, D, K, 1)
