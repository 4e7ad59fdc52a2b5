"""Rigidity terms (paper eqs. 15–21): Q_k, Q̄_k, the batched edge operator, edge-set validation."""

import numpy as np
import pytest

from controller.rigidity import (
    EdgeOperator,
    build_extended_rigidity_matrix,
    build_rigidity_matrix,
    list_all_pairs,
    validate_edges,
)
from coopsim.errors import ConfigError

N = 3
EDGES = list_all_pairs(N)


def _split(x):
    r = x.reshape(N, 9)
    return r[:, 3:6], r[:, 6:9]


def test_quadratic_form_is_position_times_velocity_difference():
    rng = np.random.default_rng(0)
    for edge in EDGES:
        Q = build_rigidity_matrix(edge, N)
        np.testing.assert_array_equal(Q, Q.T)
        eig = np.linalg.eigvalsh(Q)
        assert eig.min() < -0.1 and eig.max() > 0.1  # indefinite
        for _ in range(20):
            x = rng.standard_normal(9 * N)
            p, v = _split(x)
            i, j = edge
            assert x @ Q @ x == pytest.approx((p[i] - p[j]) @ (v[i] - v[j]), rel=1e-12, abs=1e-12)


def test_extended_form_sees_the_absolute_state():
    rng = np.random.default_rng(1)
    x_e = rng.standard_normal(9 * N)
    for edge in EDGES:
        Qb = build_extended_rigidity_matrix(edge, x_e, N)
        Q = build_rigidity_matrix(edge, N)
        for _ in range(10):
            xt = rng.standard_normal(9 * N)
            xbar = np.append(xt, 1.0)
            x = xt + x_e
            assert xbar @ Qb @ xbar == pytest.approx(x @ Q @ x, rel=1e-12, abs=1e-12)


def test_edge_operator_equals_dense_forms():
    # g_k = (diff ξ)_kᵀ (diff ξ̇)_k, the way the cost evaluates it, against xᵀ Q_k x with the dense Q_k
    rng = np.random.default_rng(2)
    op = EdgeOperator.build(EDGES, N)
    X = rng.standard_normal((50, 9 * N))
    dp = (X[:, op.pos_idx] @ op.diff.T).reshape(50, len(EDGES), 3)
    dv = (X[:, op.pos_idx + 3] @ op.diff.T).reshape(50, len(EDGES), 3)
    g_dense = np.stack([np.einsum("mi,ij,mj->m", X, build_rigidity_matrix(e, N), X) for e in EDGES], axis=1)
    np.testing.assert_allclose(np.einsum("mek,mek->me", dp, dv), g_dense, rtol=1e-12, atol=1e-12)
    p, _ = _split(X[0])
    np.testing.assert_array_equal(dp[0], [p[i] - p[j] for i, j in EDGES])


def test_edge_set_validation():
    assert validate_edges([[0, 1], (1, 2)], 3) == ((0, 1), (1, 2))
    assert list_all_pairs(4) == ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))
    with pytest.raises(
        ConfigError,
        match=r"edge \(0, 2\) refers to robot 2, which does not exist; robots are "
        r"numbered 0..1",
    ):
        validate_edges([(0, 2)], 2)
    with pytest.raises(ConfigError, match="refers to robot -1"):
        validate_edges([(-1, 0)], 2)
    with pytest.raises(ConfigError, match="joins a robot to itself"):
        validate_edges([(1, 1)], 2)
    with pytest.raises(ConfigError, match="appears twice"):
        validate_edges([(0, 1), (1, 0)], 2)
    with pytest.raises(ConfigError, match="empty edge set"):
        validate_edges([], 2)
    with pytest.raises(ConfigError, match="pair of integer robot indices"):
        validate_edges([(0, 1, 2)], 3)
