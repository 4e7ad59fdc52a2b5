"""``rigidity_force``: the LQR's motion plus regulation of the edge tensions of the internal force (P + I).

The virtual-linkage view of internal forces (Williams & Khatib, "The virtual linkage: a model for internal forces in
multi-grasp manipulation", ICRA 1993), taken up for cooperative manipulators by Erhart & Hirche ("Internal force
analysis and load distribution for cooperative multi-robot manipulation", IEEE T-RO 31(5), 2015) and in the
rigidity-theory view of formations (e.g. arXiv:1911.01297): the internal forces that stress an object are tensions
t_k along the edges k = (i, j) between grip points, f_int = R̂ᵀ t, with R̂ (E × 3N) the unit rigidity matrix of the
measured grip points — row k holds −ê_ij at robot i and +ê_ij at robot j, ê_ij = (ξ_j − ξ_i)/‖ξ_j − ξ_i‖. Per update:

    t = (R̂ R̂ᵀ)⁺ R̂ f_int                        edge tensions [N], + = stretch (least squares; eq. 6's f_int)
    c = −k_p t − k_i ∫ t dt                       per edge, |k_i ∫ t| ≤ max_integral [N] (anti-wind-up)
    u = −K_motion (x − x_e) + [0 ; R̂ᵀ c]          the correction enters f_d

For two robots t is the force along the bar, as in the record's f_axial, and this is ``lqr_force`` restricted to the
bar's axis: sideways and vertical internal components, which a bar on yaw joints does not resist or which only hold
its orientation, are left alone. For N ≥ 3 the tensions are the least-squares ones (the minimum-norm choice for a
formation with self-stresses, e.g. four coplanar points on all six pairs). Sign as in ``lqr_force``: a desired force
adds to the grip force at rest, so c cancels the tension. It is ``lqr_force``'s module with a different force
vector; it fits the seam as is: the edges and the measured grip points are all it needs.

Gains: ``kp`` [N/N], ``ki`` [1/s], ``max_integral`` [N], ``motion_gain``, ``rate_hz`` [1/s] (0: every step); the
defaults are ``lqr_force``'s (k_p = 2, k_i = 80 1/s, 20 N, every step; the same MuJoCo sweep gives the same figures
for two robots: ``docs/baselines.md``). The tensions are scalars: their integral needs no
frame. Leaving force couples alone, it reaches the goal on the engine-free three-robot plate where ``lqr_force``,
which cancels them, stays off (``python -m controller.baselines.compare``; docs/baselines.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from controller.baselines.common import (
    ForceFeedbackParams,
    ForceRegulator,
    find_gain,
    rate_or_none,
    regulator_gains,
)
from controller.compiled import CompiledTeamController, ControlKernel
from controller.model import DIM, INPUT_PER_ROBOT, STATE_PER_ROBOT
from controller.team import TeamDescription, TeamObservation
from coopsim.errors import ConfigError, ShapeError


@dataclass(frozen=True)
class RigidityForceParams(ForceFeedbackParams):
    """``motion_gain``, ``kp`` [−], ``ki`` [1/s], ``max_integral`` [N] (per edge), ``rate_hz`` [1/s]: as
    ``lqr_force``'s, the P and I gains acting on the edge tensions."""

    who: ClassVar[str] = "rigidity_force"


def build_unit_rigidity_matrix(xi: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """R̂ (E × 3N) of grip points ``xi`` (N, 3) [m]: row k = −ê_ij at robot i, +ê_ij at robot j."""
    n, E = len(xi), len(edges)
    i, j = edges[:, 0], edges[:, 1]
    d = xi[j] - xi[i]
    e = d / np.linalg.norm(d, axis=1, keepdims=True)
    R = np.zeros((E, n, DIM))
    rows = np.arange(E)
    R[rows, i] = -e
    R[rows, j] = e
    return R.reshape(E, n * DIM)


def solve_edge_tensions(R: np.ndarray, f_int: np.ndarray) -> np.ndarray:
    """The least-squares (minimum-norm) edge tensions t (E,) [N] with f_int ≈ R̂ᵀ t: t = (R̂ R̂ᵀ)⁺ R̂ f_int, as the
    limit of the Tikhonov solution (R̂ R̂ᵀ + ε I)⁻¹ R̂ f_int, ε = 1e-12 · tr(R̂ R̂ᵀ) (one small solve per update; a
    formation with self-stresses, e.g. four coplanar points on six edges, makes R̂ R̂ᵀ singular)."""
    G = R @ R.T
    G[np.diag_indices_from(G)] += 1e-12 * np.trace(G)
    return np.linalg.solve(G, R @ np.reshape(f_int, -1))


def compute_edge_tensions(f_int: np.ndarray, xi: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """The least-squares edge tensions t (E,) [N] of internal forces ``f_int`` (N, 3) at grip points ``xi``."""
    return solve_edge_tensions(build_unit_rigidity_matrix(np.asarray(xi, float), np.asarray(edges)), f_int)


class RigidityForceController(CompiledTeamController):
    """See the module docstring. :meth:`compute_input` is the reference; the loop runs :meth:`compile_kernel`'s
    kernel (:func:`controller.baselines.kernels.rigidity_force_update`, the same bits:
    tests/test_compiled_controllers.py)."""

    Params = RigidityForceParams

    def __init__(self, params: RigidityForceParams, K_motion: np.ndarray) -> None:
        self.params = params
        self.name = "rigidity_force"
        self.rate_hz = rate_or_none(params.rate_hz)
        self.K = np.asarray(K_motion, float)
        self.regulator = ForceRegulator(params.kp, params.ki, params.max_integral, 0)
        self.x_e: np.ndarray | None = None

    @classmethod
    def from_design(cls, params: RigidityForceParams, gains) -> RigidityForceController:
        """The controller with the design gain ``params.motion_gain`` of ``gains`` (world frame)."""
        return cls(params, find_gain(gains, params.motion_gain, "rigidity_force"))

    def reset(self, team: TeamDescription) -> None:
        n = team.n_robots
        # the signed incidence B (E × N: −1 at i, +1 at j): R̂ f = rows ê_k·(B f)_k, R̂ R̂ᵀ = (B Bᵀ) ∘ (ê êᵀ),
        # R̂ᵀ c = Bᵀ (c ê): the tensions without forming R̂ (build_unit_rigidity_matrix is the reference)
        B = np.zeros((len(team.edges), n))
        B[np.arange(len(team.edges)), team.edges[:, 0]] = -1.0
        B[np.arange(len(team.edges)), team.edges[:, 1]] = 1.0
        # diag(R̂ R̂ᵀ) = diag(B Bᵀ) = 2 (unit rows): the Tikhonov ε I of solve_edge_tensions is a constant
        self._B, self._BBt = B, B @ B.T
        self._eps = 1e-12 * np.trace(self._BBt) * np.eye(len(team.edges))
        if self.K.shape != (INPUT_PER_ROBOT * n, STATE_PER_ROBOT * n):
            raise ShapeError(f"rigidity_force: the motion gain {self.params.motion_gain!r} has shape "
                             f"{self.K.shape}; the team of {n} robots needs ({INPUT_PER_ROBOT * n}, "
                             f"{STATE_PER_ROBOT * n})")
        self.x_e, self.edges = team.x_e, team.edges
        self.regulator.reset(len(team.edges))

    def compute_input(self, obs: TeamObservation) -> np.ndarray:
        x = obs.x
        u = (self.K @ (self.x_e - x.reshape(-1))).reshape(-1, INPUT_PER_ROBOT)
        B = self._B
        d = B @ x[:, DIM : 2 * DIM]
        e = d / np.sqrt((d * d).sum(axis=1))[:, None]
        t = np.linalg.solve(self._BBt * (e @ e.T) + self._eps, (e * (B @ obs.f_int)).sum(axis=1))
        c = self.regulator.update(obs.t, t)
        u[:, DIM:] += B.T @ (c[:, None] * e)
        return u

    def compile_kernel(self) -> ControlKernel:
        """The compiled update from a fresh regulator (after :meth:`reset`)."""
        if self.x_e is None:
            raise ConfigError("rigidity_force: reset(team) must come before compile_kernel")
        # numba: imported with the first compiled run, not with the registry
        from controller.baselines import kernels

        arrays = kernels.new_force_feedback_arrays(
            K=self.K, x_e=self.x_e, gains=regulator_gains(self.regulator), integral=np.zeros(len(self.edges)),
            clock=np.zeros(2), edges=self.edges, BBt=self._BBt, eps=self._eps)
        return ControlKernel(kernels.rigidity_force_update, (arrays,), "rigidity_force_update")
