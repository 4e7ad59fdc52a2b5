"""The LQR baseline and the margin-σ start: Riccati residual, optimality via a Lyapunov equation, bad input."""

import numpy as np
import pytest
import scipy.linalg

from controller.lqr import RICCATI_RTOL, compute_riccati_residual, design_lqr
from controller.model import build_team_model
from coopsim.errors import ConfigError, DesignError, ShapeError


@pytest.fixture(scope="module")
def model():
    return build_team_model(10 * np.eye(3), 80 * np.eye(3), 120 * np.eye(3), 2)


def test_baseline_riccati_residual_and_gain(model):
    res = design_lqr(model.A, model.B, 1.0, 1000.0)
    assert res.riccati_residual < 1e-10
    np.testing.assert_allclose(res.K, model.B.T @ res.P / 1000.0, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(res.P, res.P.T, atol=0)
    assert np.linalg.eigvalsh(res.P).min() > 0
    assert res.spectral_abscissa < 0
    # independent route: the LQR cost-to-go of u = −Kx solves (A−BK)ᵀP + P(A−BK) + Q + KᵀRK = 0
    A_cl = model.A - model.B @ res.K
    P_lyap = scipy.linalg.solve_continuous_lyapunov(A_cl.T, -(np.eye(18) + 1000.0 * res.K.T @ res.K))
    np.testing.assert_allclose(P_lyap, res.P, rtol=1e-8, atol=1e-8 * np.abs(res.P).max())


def test_residual_check_can_fail(model, monkeypatch):
    res = design_lqr(model.A, model.B, 1.0, 1000.0)
    P_bad = res.P * (1 + 1e-6)
    assert compute_riccati_residual(model.A, model.B, np.eye(18), 1000.0 * np.eye(12), P_bad) > RICCATI_RTOL
    # design_lqr itself refuses an inaccurate solution: spoil the Newton–Kleinman refinement by 1e-6
    solve = scipy.linalg.solve_continuous_lyapunov
    monkeypatch.setattr(scipy.linalg, "solve_continuous_lyapunov", lambda a, q: (1 + 1e-6) * solve(a, q))
    with pytest.raises(DesignError, match=r"the CARE solution is inaccurate: relative residual .* > 1e-09"):
        design_lqr(model.A, model.B, 1.0, 1000.0)


@pytest.mark.parametrize("sigma", [0.001, 0.01, 0.5])
def test_margin_places_every_eigenvalue_left_of_minus_sigma(model, sigma):
    res = design_lqr(model.A, model.B, 1.0, 20.0, margin=sigma)
    assert res.spectral_abscissa <= -sigma
    assert res.riccati_residual < RICCATI_RTOL


def test_bad_input(model):
    with pytest.raises(ShapeError, match=r"B: expected shape \(18, m\) but received \(17, 12\)"):
        design_lqr(model.A, model.B[:17], 1.0, 1.0)
    with pytest.raises(
        ShapeError, match=r"LQR input weight R: expected shape \(12, 12\) but received \(6, 6\)"
    ):
        design_lqr(model.A, model.B, 1.0, np.eye(6))
    with pytest.raises(ConfigError, match="LQR input weight R must be symmetric positive definite"):
        design_lqr(model.A, model.B, 1.0, -1.0)
    with pytest.raises(ConfigError, match="LQR state weight Q must be symmetric positive semi-definite"):
        design_lqr(model.A, model.B, -1.0, 1.0)
    with pytest.raises(ConfigError, match=r"LQR margin σ \[1/s\] must be >= 0; received -0\.1"):
        design_lqr(model.A, model.B, 1.0, 1.0, margin=-0.1)
    with pytest.raises(DesignError, match="no stabilising solution"):
        design_lqr(model.A, np.zeros_like(model.B), 1.0, 1.0)  # uncontrollable integrators
