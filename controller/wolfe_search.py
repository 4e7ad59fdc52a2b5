"""The line search of Algorithm 1: weak-Wolfe steps on the free gain entries, with the stability guard.

:class:`GainObjective` is J and ∇J on the free entries z of K (all of vec(K), or those of a pattern), counting
evaluations; :func:`find_wolfe_step` finds γ along a direction d with (eq. 26)

    J(k + γd) − J(k) ≤ c1 γ gᵀd   and   ∇J(k + γd)ᵀd ≥ c2 gᵀd,

by bracketing with safeguarded quadratic interpolation. A trial gain whose closed loop A − BK has an eigenvalue with
real part > −σ is rejected like an Armijo failure (the unconstrained optimum is unstable: docs/presets.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from controller.cost import (
    CostProblem,
    compute_closed_loop,
    compute_cost,
    compute_cost_and_gradient,
    compute_spectral_abscissa,
)

if TYPE_CHECKING:
    from controller.design import BfgsSettings


@dataclass(frozen=True)
class WolfeStep:
    """An accepted step: γ, J and ∇J (free entries) there, and the evaluations the search took."""

    alpha: float
    cost: float
    grad: np.ndarray
    evaluations: int


class GainObjective:
    """J and ∇J on the free entries z of K, with the stability guard; counts evaluations.

    ``free`` None: z = vec(K), every entry free. Otherwise ``free`` holds the flat (row-major) indices of the free
    entries: K = mat(z) with exact zeros elsewhere and the gradient is ∇J at those indices only.
    """

    def __init__(
        self, problem: CostProblem, shape: tuple[int, int], margin: float, free: np.ndarray | None = None
    ) -> None:
        self.problem, self.shape, self.margin, self.free = problem, shape, margin, free
        self.evaluations = 0

    def gain(self, k: np.ndarray) -> np.ndarray:
        """K (shape) from the free entries k."""
        if self.free is None:
            return k.reshape(self.shape)
        K = np.zeros(self.shape)
        K.flat[self.free] = k
        return K

    def free_entries(self, K: np.ndarray) -> np.ndarray:
        """The free entries of K, as a fresh vector."""
        return K.ravel().copy() if self.free is None else K.ravel()[self.free]

    def stable(self, k: np.ndarray) -> bool:
        return compute_spectral_abscissa(compute_closed_loop(self.problem, self.gain(k))) <= -self.margin

    def cost(self, k: np.ndarray) -> float:
        self.evaluations += 1
        return compute_cost(self.problem, self.gain(k))

    def cost_and_grad(self, k: np.ndarray) -> tuple[float, np.ndarray]:
        self.evaluations += 1
        cg = compute_cost_and_gradient(self.problem, self.gain(k))
        g = cg.gradient.ravel()
        return cg.cost, g if self.free is None else g[self.free]


def find_wolfe_step(
    obj: GainObjective, k, f0, g0, d, alpha, s: BfgsSettings, with_gradient: bool = False
) -> WolfeStep | None:
    """Weak-Wolfe step along d from k, or None if none was found within ``s.max_trials`` evaluations.

    ``with_gradient``: evaluate J and ∇J together at every stable trial (one evaluation where the first trial is
    accepted, as it mostly is for limited-memory BFGS) instead of J first and ∇J only once the Armijo test holds.
    """
    slope0 = float(g0 @ d)
    lo, hi = 0.0, np.inf
    start = obj.evaluations
    for _ in range(s.max_trials):
        trial = k + alpha * d
        if not obj.stable(trial):
            hi = alpha
            alpha = 0.5 * (lo + hi)
            continue
        f, g = obj.cost_and_grad(trial) if with_gradient else (obj.cost(trial), None)
        if not np.isfinite(f) or f > f0 + s.c1 * alpha * slope0:
            hi = alpha
            # minimiser of the quadratic through f0, slope0 and f(alpha), kept well inside [lo, hi]
            denom = 2.0 * (f - f0 - slope0 * alpha) if np.isfinite(f) else np.inf
            a_q = -slope0 * alpha * alpha / denom if denom > 0 else 0.5 * (lo + hi)
            alpha = float(np.clip(a_q, lo + 0.1 * (hi - lo), lo + 0.5 * (hi - lo)))
            continue
        if g is None:
            f, g = obj.cost_and_grad(trial)
        if g @ d < s.c2 * slope0:
            lo = alpha
            alpha = 4.0 * alpha if np.isinf(hi) else 0.5 * (lo + hi)
            continue
        return WolfeStep(alpha, f, g, obj.evaluations - start)
    return None
