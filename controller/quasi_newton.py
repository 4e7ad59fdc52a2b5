"""The inverse-Hessian models of Algorithm 1: the paper's dense BFGS matrix D, and limited-memory BFGS for large teams.

Both give a search direction d = −H g from the gradient g of the n free gain entries, are updated with a step
p = Δk and the gradient change q = Δg after every accepted Wolfe step, and start (and restart) unscaled, where
d = −g and the caller shortens the first trial step (controller/design.py).

Dense (:class:`DenseInverseHessian`, Algorithm 1 as printed): D (n × n), D ← (pᵀq / qᵀq) I before its first update
(Nocedal & Wright eq. 6.20), then the BFGS update of :func:`update_inverse_hessian`. Memory 8 n² bytes for D plus
8 n² for the outer product its update forms; n = 54 N² for a full gain, so 2 GiB at N ≈ 17.

Limited memory (:class:`LimitedMemoryInverseHessian`, Nocedal & Wright Algorithm 7.4): the last m pairs (p_i, q_i)
with pᵢᵀqᵢ > 0, H_0 = γ I with γ = pᵀq / qᵀq of the newest pair, and the two-loop recursion

    r ← g;  for i newest … oldest: a_i = ρ_i p_iᵀ r,  r ← r − a_i q_i          (ρ_i = 1 / p_iᵀ q_i)
    r ← γ r; for i oldest … newest: b = ρ_i q_iᵀ r,  r ← r + (a_i − b) p_i;     d = −r

H r is exactly the dense BFGS matrix built from H_0 = γ I by the same m updates. Memory 16 m n bytes.
"""

from __future__ import annotations

from collections import deque

import numpy as np

#: the names of the two models (DesignResult.solver, BfgsSettings.solver)
SOLVER_DENSE = "bfgs"
SOLVER_LIMITED = "lbfgs"
SOLVER_NAMES = (SOLVER_DENSE, SOLVER_LIMITED)


def update_inverse_hessian(D: np.ndarray, p: np.ndarray, q: np.ndarray) -> None:
    """In place: D ← D + ((p − Dq)pᵀ + p(p − Dq)ᵀ)/(pᵀq) − ((p − Dq)ᵀq)/(pᵀq)² ppᵀ (Algorithm 1; needs pᵀq > 0).

    Written as v pᵀ + p vᵀ with v = r/(pᵀq) − (rᵀq / 2(pᵀq)²) p, r = p − Dq: two rank-1 updates instead of the three
    outer products (docs/speed.md). Afterwards D q = p (the secant condition).
    """
    pq = float(p @ q)
    r = p - D @ q
    v = r / pq - (0.5 * float(r @ q) / pq**2) * p
    D += np.outer(v, p)
    D += np.outer(p, v)


class DenseInverseHessian:
    """Algorithm 1's D over n free entries; None until the first update (D_0 = I, the first step shortened)."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.D: np.ndarray | None = None

    @property
    def is_scaled(self) -> bool:
        """Whether D has been put on the problem's scale (False: the direction is −g, the first step is shortened)."""
        return self.D is not None

    def reset(self) -> None:
        """Back to D_0 = I (steepest descent)."""
        self.D = None

    def compute_direction(self, g: np.ndarray) -> np.ndarray:
        """d = −D g."""
        return -g if self.D is None else -(self.D @ g)

    def update(self, p: np.ndarray, q: np.ndarray) -> None:
        """Scale D on the first call, then the BFGS update with (p, q) if pᵀq > 0 (a guard against round-off)."""
        pq = float(p @ q)
        if self.D is None:
            self.D = (pq / float(q @ q)) * np.eye(self.n)
        if pq > 0.0:
            update_inverse_hessian(self.D, p, q)


class LimitedMemoryInverseHessian:
    """The last ``memory`` curvature pairs and the two-loop recursion (module docstring); empty: d = −g."""

    def __init__(self, n: int, memory: int) -> None:
        self.n, self.memory = n, memory
        self.pairs: deque[tuple[np.ndarray, np.ndarray, float]] = deque(maxlen=memory)

    @property
    def is_scaled(self) -> bool:
        """Whether at least one pair is stored (False: the direction is −g, the first step is shortened)."""
        return bool(self.pairs)

    def reset(self) -> None:
        """Forget every pair (steepest descent)."""
        self.pairs.clear()

    def compute_direction(self, g: np.ndarray) -> np.ndarray:
        """d = −H g by the two-loop recursion."""
        if not self.pairs:
            return -g
        r = g.copy()
        a = []
        for p, q, rho in reversed(self.pairs):
            a.append(rho * float(p @ r))
            r -= a[-1] * q
        p_new, q_new, rho_new = self.pairs[-1]
        r *= 1.0 / (rho_new * float(q_new @ q_new))  # γ = pᵀq / qᵀq of the newest pair
        for (p, q, rho), a_i in zip(self.pairs, reversed(a), strict=True):
            r += (a_i - rho * float(q @ r)) * p
        return -r

    def update(self, p: np.ndarray, q: np.ndarray) -> None:
        """Store (p, q) if pᵀq > 0 (the oldest pair drops out beyond ``memory``)."""
        pq = float(p @ q)
        if pq > 0.0:
            self.pairs.append((p.copy(), q.copy(), 1.0 / pq))


def build_inverse_hessian(
    solver: str, n: int, memory: int
) -> DenseInverseHessian | LimitedMemoryInverseHessian:
    """The model named ``solver`` (:data:`SOLVER_DENSE` or :data:`SOLVER_LIMITED`) for n free entries."""
    if solver == SOLVER_DENSE:
        return DenseInverseHessian(n)
    return LimitedMemoryInverseHessian(n, memory)
