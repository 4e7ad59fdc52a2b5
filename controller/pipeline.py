"""From a DesignConfig to both gains: the margin-σ LQR start, Algorithm 1, and the standard LQR baseline.

:func:`run_design` is what ``coopsim design`` and the experiments call; :meth:`TeamDesign.to_design` gives the
:class:`~controller.io.Design` written to ``design.npz``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from threadpoolctl import threadpool_limits

from controller.config import DesignConfig
from controller.cost import CostProblem, compute_closed_loop, compute_cost, compute_spectral_abscissa
from controller.design import DesignResult, design_gain, estimate_gain_design_memory
from controller.design_memory import check_design_memory
from controller.io import Design
from controller.lqr import LqrResult, design_lqr
from controller.model import TeamModel
from controller.structure import StructuredDesign, design_structured_gain


@dataclass(frozen=True, eq=False)
class TeamDesign:
    """Everything one design run produced.

    ``start``: LQR with the design's own Q, R for A + σI (Algorithm 1's K_0). ``baseline``: standard LQR with
    baseline_Q, baseline_R, no margin. ``baseline_cost``: J(K_lqr) under the same J as the relaxed design.
    """

    config: DesignConfig
    problem: CostProblem
    start: LqrResult
    baseline: LqrResult
    result: DesignResult
    baseline_cost: float
    wall_time: float
    structured: StructuredDesign | None = None
    """The decentralised gain (``config.structure``), designed from a structured start; None without a structure."""

    @property
    def converged(self) -> bool:
        """Whether every gain designed by Algorithm 1 (the relaxed one, and the decentralised one if any) converged."""
        return self.result.converged and (self.structured is None or self.structured.result.converged)

    @property
    def model(self) -> TeamModel:
        """The team model (the cost problem's)."""
        return self.problem.model

    def to_design(self) -> Design:
        """The :class:`~controller.io.Design` written to ``design.npz`` (both gains, model, goal, ICs, edges)."""
        m, c = self.model, self.config
        return Design(
            gains={"relaxed": self.result.K, "lqr": self.baseline.K,
                   **({"decentralised": self.structured.result.K} if self.structured is not None else {})},
            A=m.A,
            B=m.B,
            x_e=self.problem.x_e,
            x0=self.problem.x0,
            edges=np.array(c.edges, dtype=np.int64),
            cost_history=self.result.cost_history,
            imp_M=m.imp_M,
            imp_D=m.imp_D,
            imp_K=m.imp_K,
            T=c.T,
            n_robots=c.n_robots,
        )

    def summary(self) -> dict:
        """JSON-ready figures of the run (design.json without versions and config)."""
        r = self.result
        return {
            "converged": r.converged,
            "stop_reason": r.stop_reason,
            "iterations": r.iterations,
            "cost_start": r.history[0].cost,
            "cost_final": r.cost,
            "grad_norm_start": r.history[0].grad_norm,
            "grad_norm_final": r.grad_norm,
            "baseline_cost": self.baseline_cost,
            "slowest_eigenvalue_real": {
                "relaxed": r.spectral_abscissa,
                "start": self.start.spectral_abscissa,
                "lqr_baseline": compute_spectral_abscissa(compute_closed_loop(self.problem, self.baseline.K)),
            },
            "riccati_residual": {
                "start": self.start.riccati_residual,
                "lqr_baseline": self.baseline.riccati_residual,
            },
            "evaluations": int(sum(h.evaluations for h in r.history)),
            "quadrature_intervals": self.problem.n_intervals,
            "design_time_s": r.wall_time,
            "wall_time_s": self.wall_time,
            "decentralised": None if self.structured is None else {
                "structure": self.structured.structure,
                "links": [list(e) for e in self.structured.links],
                "start_method": self.structured.start.method,
                "cost_start": self.structured.start.cost,
                "cost_final": self.structured.result.cost,
                "iterations": self.structured.result.iterations,
                "converged": self.structured.result.converged,
                "stop_reason": self.structured.result.stop_reason,
                "slowest_eigenvalue_real": self.structured.result.spectral_abscissa,
                "free_entries": int(self.structured.mask.sum()),
                "design_time_s": self.structured.start_time + self.structured.result.wall_time,
            },
            "history": {
                "cost": [h.cost for h in r.history],
                "grad_norm": [h.grad_norm for h in r.history],
                "step": [h.step for h in r.history],
                "evaluations": [h.evaluations for h in r.history],
                "time_s": [h.time for h in r.history],
            },
        }


def run_design(config: DesignConfig, progress=None) -> TeamDesign:
    """Design the relaxed gain (Algorithm 1 from the margin-σ LQR) and the LQR baseline for ``config``.

    Runs with one BLAS thread (restored after), whoever calls it (a command-line tool or a user's own script): its
    matrices are small (18 × 18 for two robots), and a threaded OpenBLAS spends more time waking its threads than
    multiplying (timings: docs/speed.md)."""
    with threadpool_limits(limits=1, user_api="blas"):
        return _run_design(config, progress)


def _run_design(config: DesignConfig, progress) -> TeamDesign:
    t0 = time.perf_counter()
    problem = config.build_cost_problem()
    model = problem.model
    settings = config.bfgs_settings()
    check_design_memory(estimate_gain_design_memory(problem, settings), settings.memory_budget)  # before any solve
    start = design_lqr(model.A, model.B, config.Q, config.R, margin=config.margin)
    baseline = design_lqr(model.A, model.B, config.baseline_Q, config.baseline_R)
    result = design_gain(problem, start.K, settings, progress=progress)
    baseline_cost = compute_cost(problem, baseline.K)
    structured = None
    if config.structure is not None:
        structured = design_structured_gain(problem, config.structure, config.bfgs_settings())
    return TeamDesign(config, problem, start, baseline, result, baseline_cost, time.perf_counter() - t0, structured)
