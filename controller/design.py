"""Algorithm 1 of the paper: BFGS on J(K) with a Wolfe line search and a stability guard.

With k = vec(K) (row-major) and g = vec(∇J):

    s = −D g,   K ← K + γ mat(s),   p = Δk, q = Δg,
    D ← D + ((p − Dq) pᵀ + p (p − Dq)ᵀ) / (pᵀq) − ((p − Dq)ᵀ q) / (pᵀq)² p pᵀ

γ satisfies the (weak) Wolfe conditions of eq. 26, J(K + γs) − J(K) ≤ c1 γ gᵀs and g(K + γs)ᵀs ≥ c2 gᵀs, found by
bracketing with safeguarded quadratic interpolation (:mod:`controller.wolfe_search`). A trial gain whose closed loop
A − BK has an eigenvalue with real part > −σ is rejected like an Armijo failure (the unconstrained optimum is
unstable: docs/presets.md).

Structured gains: with a ``mask`` (bool, the shape of K) only the entries where it is True are free. The same
algorithm then runs on the vector z of the free entries (row-major order): K = mat(z) with zeros elsewhere, the
gradient is the free entries of ∇J (the gradient projected on the pattern) and D is the inverse Hessian of z only,
so every gain tried and returned has exactly 0.0 outside the pattern (:mod:`controller.structure` builds masks).

Scaling: the raw gradient is about 1e5 times the gain entries, so with D_0 = I the first trial step is shortened to
‖ΔK‖ = ``first_step``·‖K‖; after that first step D is replaced by (pᵀq / qᵀq) I before its first update (Nocedal &
Wright eq. 6.20), which puts D on the problem's scale. If D ever gives an ascent direction, it is reset the same way.

Large teams: D has n² entries for n free gain entries (n = 54 N² for a full gain: 136 GiB at N = 50). Up to
``dense_limit`` free entries the design is Algorithm 1 with the dense D; beyond it, limited-memory BFGS
(:mod:`controller.quasi_newton`): the same line search, stability guard, scaling, resets and stopping rules, with D
replaced by the two-loop recursion over the last ``lbfgs_pairs`` steps (and J, ∇J evaluated together at each trial,
since its unit step is mostly accepted). The switch is a fixed count of free entries,
not the machine's memory, so that a configuration gives the same gain on every machine (the design cache keys on the
configuration). Before anything is allocated, the design's memory need (:mod:`controller.design_memory`) is checked
against the machine's available memory (or ``memory_budget``): beyond it, a DesignError naming N, the need and the
budget (docs/large_teams.md).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from controller.cost import CostProblem, compute_closed_loop, compute_spectral_abscissa
from controller.design_memory import DesignMemory, check_design_memory, estimate_design_memory
from controller.quasi_newton import SOLVER_DENSE, SOLVER_LIMITED, SOLVER_NAMES, build_inverse_hessian
from controller.wolfe_search import GainObjective, find_wolfe_step
from coopsim.checks import check_integer, check_nonnegative, check_positive, check_shape
from coopsim.errors import ConfigError, DesignError

#: why a design stopped (DesignResult.stop_reason)
STOP_GRADIENT = "gradient_norm"
STOP_COST_CHANGE = "relative_cost_change"
STOP_MAX_ITERATIONS = "max_iterations"
STOP_TIME = "time_cap"
STOP_LINE_SEARCH = "line_search_failed"
#: the stop reasons that mean the design converged (DesignResult.converged)
CONVERGED_STOPS = frozenset({STOP_GRADIENT, STOP_COST_CHANGE})

#: free gain entries up to which the dense inverse Hessian is used (54 N² for a full gain: N ≤ 6; why: docs/large_teams.md)
DENSE_LIMIT = 2048
#: curvature pairs kept by limited-memory BFGS (docs/large_teams.md)
LBFGS_PAIRS = 100
#: BfgsSettings.solver: the dense or limited-memory model by the number of free entries, or one of them always
SOLVER_AUTO = "auto"


@dataclass(frozen=True)
class BfgsSettings:
    """Settings of Algorithm 1.

    c1, c2: Wolfe constants, 0 < c1 < c2 < 1. margin: σ [1/s], trial gains need slowest eigenvalue real part ≤ −σ.
    grad_rtol: stop when ‖∇J‖_F ≤ grad_rtol·‖∇J(K_0)‖_F. cost_rtol: stop when an accepted step changes J by less
    than cost_rtol·|J|. max_iterations, max_time [s]: caps. first_step: relative length of the first trial step.
    max_trials: function evaluations per line search.
    solver: ``auto`` (dense BFGS up to ``dense_limit`` free gain entries, limited-memory BFGS with ``lbfgs_pairs``
    pairs beyond), ``bfgs`` or ``lbfgs`` (always that one). memory_budget [bytes]: the most a design may need; None:
    the machine's available memory (:func:`controller.design_memory.read_available_memory`).
    """

    c1: float = 1e-4
    c2: float = 0.9
    margin: float = 0.0
    grad_rtol: float = 1e-6
    cost_rtol: float = 1e-12
    max_iterations: int = 1000
    max_time: float = 600.0
    first_step: float = 1e-3
    max_trials: int = 50
    solver: str = SOLVER_AUTO
    dense_limit: int = DENSE_LIMIT
    lbfgs_pairs: int = LBFGS_PAIRS
    memory_budget: int | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        c1, c2 = check_positive(self.c1, "c1"), check_positive(self.c2, "c2")
        if not c1 < c2 < 1.0:
            raise ConfigError(f"Wolfe constants need 0 < c1 < c2 < 1; received c1={self.c1}, c2={self.c2}")
        set_(self, "c1", c1)
        set_(self, "c2", c2)
        set_(self, "margin", check_nonnegative(self.margin, "margin σ [1/s]"))
        for name in ("grad_rtol", "cost_rtol", "max_time", "first_step"):
            set_(self, name, check_positive(getattr(self, name), name))
        for name in ("max_iterations", "max_trials", "dense_limit", "lbfgs_pairs"):
            set_(self, name, check_integer(getattr(self, name), name, 1))
        if self.solver not in (SOLVER_AUTO, *SOLVER_NAMES):
            raise ConfigError(
                f"solver: expected one of {', '.join((SOLVER_AUTO, *SOLVER_NAMES))}; received {self.solver!r}"
            )
        if self.memory_budget is not None:
            set_(self, "memory_budget", check_integer(self.memory_budget, "memory_budget [bytes]", 1))

    def choose_solver(self, n_free: int) -> str:
        """The inverse-Hessian model for ``n_free`` free gain entries: ``solver``, or for ``auto`` dense BFGS up to
        ``dense_limit`` entries and limited-memory BFGS beyond."""
        if self.solver != SOLVER_AUTO:
            return self.solver
        return SOLVER_DENSE if n_free <= self.dense_limit else SOLVER_LIMITED


@dataclass(frozen=True)
class IterationRecord:
    """One accepted BFGS step: cost and gradient norm after it, step γ·‖s‖ [gain units], evaluations, time [s]."""

    iteration: int
    cost: float
    grad_norm: float
    step: float
    evaluations: int
    time: float


@dataclass(frozen=True, eq=False)
class DesignResult:
    """The relaxed gain K and how it was found. ``history[0]`` is the start (iteration 0), ``history[-1]`` the gain
    returned; ``spectral_abscissa`` is the slowest closed-loop eigenvalue's real part of K [1/s]. ``solver``: the
    inverse-Hessian model used (``bfgs`` dense, ``lbfgs`` limited memory); ``memory``: the need estimated before the
    design started (:class:`~controller.design_memory.DesignMemory`, bytes)."""

    K: np.ndarray
    K_start: np.ndarray
    stop_reason: str
    history: tuple[IterationRecord, ...]
    wall_time: float
    spectral_abscissa: float
    solver: str = SOLVER_DENSE
    memory: DesignMemory | None = None

    @property
    def converged(self) -> bool:
        """Whether a convergence test stopped the design (gradient norm or relative cost change); False when a cap
        (iterations, time) or a failed line search did."""
        return self.stop_reason in CONVERGED_STOPS

    @property
    def cost(self) -> float:
        """J(K), the final cost."""
        return self.history[-1].cost

    @property
    def grad_norm(self) -> float:
        """‖∇J(K)‖_F at the final gain."""
        return self.history[-1].grad_norm

    @property
    def iterations(self) -> int:
        """Accepted BFGS steps."""
        return len(self.history) - 1

    @property
    def cost_history(self) -> np.ndarray:
        """J after each accepted step, entry 0 the start."""
        return np.array([r.cost for r in self.history])


def _first_step(settings: BfgsSettings, k: np.ndarray, d: np.ndarray) -> float:
    """The trial step γ along an unscaled direction d that gives ‖ΔK‖ = first_step·‖K‖."""
    return settings.first_step * float(np.linalg.norm(k)) / float(np.linalg.norm(d))


def _free_indices(mask, shape: tuple[int, int], K_start: np.ndarray) -> np.ndarray:
    """Flat indices of the True entries of ``mask``; ConfigError if it is not a bool array of ``shape`` with at
    least one True entry, or if ``K_start`` is not exactly 0.0 outside it."""
    mask = np.asarray(mask)
    if mask.dtype != np.bool_ or mask.shape != shape:
        raise ConfigError(
            f"gain mask: expected a bool array of shape {shape} but received dtype {mask.dtype}, shape {mask.shape}"
        )
    if not mask.any():
        raise ConfigError("gain mask: expected at least one free entry; received an all-False mask")
    outside = int(np.count_nonzero(K_start[~mask]))
    if outside:
        raise ConfigError(
            f"start gain K: expected exactly 0.0 outside the gain mask; {outside} entries outside it are nonzero"
        )
    return np.flatnonzero(mask)


def estimate_gain_design_memory(problem: CostProblem, settings: BfgsSettings, mask=None) -> DesignMemory:
    """The memory need of :func:`design_gain` on ``problem`` with ``settings`` (and the pattern ``mask``, bool, the
    shape of K, if any) [bytes, by part], known before the design starts (:mod:`controller.design_memory`)."""
    shape = (problem.model.n_inputs, problem.model.n_states)
    n_free = shape[0] * shape[1] if mask is None else int(np.count_nonzero(mask))
    return estimate_design_memory(problem, n_free, settings.choose_solver(n_free), settings.lbfgs_pairs)


def design_gain(
    problem: CostProblem, K_start: np.ndarray, settings: BfgsSettings, progress=None, mask=None
) -> DesignResult:
    """Minimise J from the stabilising ``K_start`` by Algorithm 1; ``progress(record)`` is called per iteration.

    ``mask`` (bool, the shape of K, optional): the gain's structure; only its True entries are optimised and the
    returned K (every trial too) is exactly 0.0 elsewhere, ``K_start`` must already be 0.0 there, and ``grad_norm``
    in the history is the norm of the projected gradient. None: every entry is free (the unstructured design).

    The inverse-Hessian model is ``settings.choose_solver(free entries)`` (module docstring).

    Raises DesignError, before anything is allocated, if the design needs more memory than ``settings.memory_budget``
    or the machine has; DesignError if K_start does not place every closed-loop eigenvalue left of −σ; ConfigError on
    a bad mask.
    """
    shape = (problem.model.n_inputs, problem.model.n_states)
    K_start = check_shape(K_start, shape, "start gain K")
    free = None if mask is None else _free_indices(mask, shape, K_start)
    memory = estimate_gain_design_memory(problem, settings, mask)
    check_design_memory(memory, settings.memory_budget)
    solver = memory.solver
    t0 = time.perf_counter()
    obj = GainObjective(problem, shape, settings.margin, free)
    abscissa = compute_spectral_abscissa(compute_closed_loop(problem, K_start))
    if abscissa > -settings.margin:
        raise DesignError(
            f"the start gain does not stabilise the team with margin σ = {settings.margin:g} 1/s: "
            f"slowest closed-loop eigenvalue has real part {abscissa:.6g} (needs <= {-settings.margin:g})"
        )
    k = obj.free_entries(K_start)
    f, g = obj.cost_and_grad(k)
    g0_norm = float(np.linalg.norm(g))
    history = [IterationRecord(0, f, g0_norm, 0.0, obj.evaluations, time.perf_counter() - t0)]
    if progress is not None:
        progress(history[-1])
    H = build_inverse_hessian(solver, k.size, settings.lbfgs_pairs)  # unscaled: D_0 = I
    fused = solver == SOLVER_LIMITED  # its unit step is mostly accepted: J and ∇J in one evaluation
    stop = STOP_MAX_ITERATIONS
    for it in range(1, settings.max_iterations + 1):
        if time.perf_counter() - t0 > settings.max_time:
            stop = STOP_TIME
            break
        d = H.compute_direction(g)
        if H.is_scaled and g @ d >= 0.0:
            H.reset()
            d = -g
        alpha = 1.0 if H.is_scaled else _first_step(settings, k, d)
        trial = find_wolfe_step(obj, k, f, g, d, alpha, settings, fused)
        if trial is None and H.is_scaled:  # the quasi-Newton model went bad: restart from steepest descent
            H.reset()
            d = -g
            trial = find_wolfe_step(obj, k, f, g, d, _first_step(settings, k, d), settings, fused)
        if trial is None:
            stop = STOP_LINE_SEARCH
            break
        p = trial.alpha * d
        q = trial.grad - g
        H.update(p, q)  # the curvature condition holds after a Wolfe step; H guards against round-off anyway
        f_old = f
        k, f, g = k + p, trial.cost, trial.grad
        gn = float(np.linalg.norm(g))
        history.append(
            IterationRecord(it, f, gn, float(np.linalg.norm(p)), trial.evaluations, time.perf_counter() - t0)
        )
        if progress is not None:
            progress(history[-1])
        if gn <= settings.grad_rtol * g0_norm:
            stop = STOP_GRADIENT
            break
        if abs(f_old - f) <= settings.cost_rtol * abs(f):
            stop = STOP_COST_CHANGE
            break
    K = obj.gain(k)
    return DesignResult(
        K=K,
        K_start=K_start,
        stop_reason=stop,
        history=tuple(history),
        wall_time=time.perf_counter() - t0,
        spectral_abscissa=compute_spectral_abscissa(compute_closed_loop(problem, K)),
        solver=solver,
        memory=memory,
    )
