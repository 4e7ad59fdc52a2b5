"""Infinite-horizon continuous LQR: the baseline gain and the design's stabilising start.

For ẋ = A x + B u and J = ∫₀^∞ xᵀQx + uᵀRu dt, the optimal u = −K x has K = R⁻¹BᵀP with P the stabilising
solution of the CARE AᵀP + PA − PBR⁻¹BᵀP + Q = 0 (scipy.linalg.solve_continuous_are, as MATLAB ``lqr``).
The CARE solution is refined by one Newton–Kleinman step (a Lyapunov solve) and its residual checked.
With a margin σ ≥ 0 [1/s] the CARE is solved for A + σI instead, which places every closed-loop eigenvalue of
A − BK left of −σ (the "prescribed degree of stability" LQR).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from coopsim.checks import as_weight_matrix, check_nonnegative, check_shape
from coopsim.errors import DesignError

#: largest accepted relative Riccati residual ‖res‖_F / (‖Q‖_F + ‖AᵀP + PA‖_F + ‖PBR⁻¹BᵀP‖_F)
RICCATI_RTOL = 1e-9


@dataclass(frozen=True, eq=False)
class LqrResult:
    """K (m × n), the CARE solution P (n × n), the relative Riccati residual and the closed-loop spectral abscissa."""

    K: np.ndarray
    P: np.ndarray
    riccati_residual: float
    spectral_abscissa: float


def compute_riccati_residual(
    A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, P: np.ndarray
) -> float:
    """Relative residual of AᵀP + PA − PBR⁻¹BᵀP + Q = 0 (see :data:`RICCATI_RTOL`)."""
    AP = A.T @ P + P @ A
    PBRBP = P @ B @ np.linalg.solve(R, B.T @ P)
    res = AP - PBRBP + Q
    scale = np.linalg.norm(Q) + np.linalg.norm(AP) + np.linalg.norm(PBRBP)
    return float(np.linalg.norm(res) / scale)


def design_lqr(A, B, Q, R, margin: float = 0.0) -> LqrResult:
    """The LQR gain K = R⁻¹BᵀP for (A + margin·I, B, Q, R); Q, R scalars (times I) or matrices.

    Raises DesignError if the CARE has no stabilising solution or its residual exceeds :data:`RICCATI_RTOL`.
    """
    n = check_shape(A, ("n", "n"), "A").shape[0]
    A = check_shape(A, (n, n), "A")
    B = check_shape(B, (n, "m"), "B")
    m = B.shape[1]
    Qm = as_weight_matrix(Q, n, "LQR state weight Q", definite=False)
    Rm = as_weight_matrix(R, m, "LQR input weight R", definite=True)
    sigma = check_nonnegative(margin, "LQR margin σ [1/s]")
    As = A + sigma * np.eye(n)
    try:
        P = scipy.linalg.solve_continuous_are(As, B, Qm, Rm)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise DesignError(
            f"the CARE has no stabilising solution for this (A + {sigma}·I, B, Q, R): {exc}"
        ) from exc
    # one Newton–Kleinman step: P solves (A − BK)ᵀP + P(A − BK) + Q + KᵀRK = 0 for the CARE's K. Without it the CARE
    # solver's residual exceeds RICCATI_RTOL for larger teams with R = 1000 I (a near-integrator mode; docs/presets.md).
    K = np.linalg.solve(Rm, B.T @ (0.5 * (P + P.T)))
    P = scipy.linalg.solve_continuous_lyapunov((As - B @ K).T, -(Qm + K.T @ Rm @ K))
    P = 0.5 * (P + P.T)
    res = compute_riccati_residual(As, B, Qm, Rm, P)
    if not res <= RICCATI_RTOL:
        raise DesignError(f"the CARE solution is inaccurate: relative residual {res:.3g} > {RICCATI_RTOL:g}")
    K = np.linalg.solve(Rm, B.T @ P)
    abscissa = float(np.max(np.linalg.eigvals(A - B @ K).real))
    if abscissa > -sigma + 1e-9 * max(1.0, sigma):
        raise DesignError(
            f"the LQR gain does not reach the margin: slowest eigenvalue {abscissa:.6g} > −{sigma:g}"
        )
    return LqrResult(K, P, res, abscissa)
