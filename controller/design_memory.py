"""The memory a design needs, said before it starts, and the refusal when the machine does not have it.

For N robots (n_x = 9N states, n_u = 6N inputs), E rigid edges, S initial conditions, n grid intervals, n_f free
gain entries and m limited-memory pairs, in bytes (8 per float64):

    problem         = 8 (10 n_x² + 2 · 3E · 3N)                  the model, the weights, their grouped copies, the edge
                                                                 difference operator and its transpose
    lqr             = 8 · 10 (2 n_x + n_u)²                      the start LQR: the CARE's Hamiltonian pencil, its QZ
                                                                 factors and the Newton–Kleinman Lyapunov solve
    evaluation      = 8 (3 (n + 17) S n_x + 20 n_x² + C (12 E + n_x))
                                                                 one J and ∇J: the states x̃_k, the adjoint λ_k and the
                                                                 weighted copy of the Gramian Σ w_k x̃_k x̃_kᵀ; the
                                                                 expm, Fréchet-adjoint and propagation matrices; the
                                                                 integrand's chunk of C = min(1024, (n + 1) S) rows
    inverse_hessian = 8 · 2 n_f²    (dense BFGS: D and the outer product of its update)
                    = 8 · 2 m n_f   (limited memory: m pairs (p, q))
    vectors         = 8 · 12 n_f                                 the gain, gradient, direction, trial and step vectors

    total = problem + max(lqr, evaluation + inverse_hessian + vectors)

(the start LQR is solved and freed before Algorithm 1 starts). The coefficients are counts of the arrays the code
allocates, rounded up; each part is checked against a tracemalloc peak in tests/test_design_scale.py (the figures:
docs/large_teams.md). BLAS/LAPACK's own small buffers and the interpreter are not counted.

The machine's available memory is MemAvailable of /proc/meminfo (what Linux can give without swapping), else
os.sysconf's available physical pages; :func:`check_design_memory` refuses a need beyond it (or beyond a given
budget) with a DesignError naming N, the need, its largest part and the budget.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from controller.cost import CostProblem
from controller.quasi_newton import SOLVER_DENSE, SOLVER_NAMES
from coopsim.checks import check_integer
from coopsim.errors import ConfigError, DesignError

#: bytes per float64 entry
FLOAT_BYTES = 8
#: rows of the integrand's chunk (controller.cost._ROW_CHUNK)
CHUNK_ROWS = 1024
#: steps the forward propagation pads its state array with (controller.linear.PROPAGATION_BLOCK + 1)
PROPAGATION_PAD = 17
MEMINFO = Path("/proc/meminfo")


@dataclass(frozen=True)
class DesignMemory:
    """The estimated memory need of one design [bytes], by part (module docstring), for N robots, ``n_free`` free
    gain entries and the inverse-Hessian model ``solver``."""

    n_robots: int
    n_free: int
    solver: str
    problem: int
    lqr: int
    evaluation: int
    inverse_hessian: int
    vectors: int

    def __post_init__(self) -> None:
        for name in ("n_robots", "n_free", "problem", "lqr", "evaluation", "inverse_hessian", "vectors"):
            check_integer(getattr(self, name), name, 0)
        if self.solver not in SOLVER_NAMES:
            raise ConfigError(f"solver: expected one of {', '.join(SOLVER_NAMES)}; received {self.solver!r}")

    @property
    def total(self) -> int:
        """problem + max(lqr, evaluation + inverse_hessian + vectors) [bytes]."""
        return self.problem + max(self.lqr, self.evaluation + self.inverse_hessian + self.vectors)

    def largest_part(self) -> tuple[str, int]:
        """The name and size [bytes] of the largest part."""
        parts = {k: getattr(self, k) for k in ("problem", "lqr", "evaluation", "inverse_hessian", "vectors")}
        name = max(parts, key=parts.__getitem__)
        return name, parts[name]

    def describe(self) -> str:
        """One line: the total, the sizes and every part, in binary units."""
        return (
            f"{format_bytes(self.total)} for N = {self.n_robots} ({self.n_free} free gain entries, {self.solver}): "
            f"{self.describe_parts()}"
        )

    def describe_parts(self) -> str:
        """Every part, largest first, in binary units."""
        parts = {
            "inverse Hessian": self.inverse_hessian,
            "cost evaluation": self.evaluation,
            "problem": self.problem,
            "start LQR": self.lqr,
            "vectors": self.vectors,
        }
        return ", ".join(f"{k} {format_bytes(v)}" for k, v in sorted(parts.items(), key=lambda kv: -kv[1]))


def format_bytes(n: float) -> str:
    """``n`` bytes in KiB/MiB/GiB/TiB with three significant digits."""
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{int(n)} B"


def compute_design_memory(
    n_robots: int, n_edges: int, n_ics: int, n_intervals: int, n_free: int, solver: str, lbfgs_pairs: int
) -> DesignMemory:
    """The parts of the module docstring's formula for these sizes [bytes]."""
    N, E, S, n = n_robots, n_edges, n_ics, n_intervals
    nx, nu = 9 * N, 6 * N
    chunk = min(CHUNK_ROWS, (n + 1) * S)
    hessian = 2 * n_free * n_free if solver == SOLVER_DENSE else 2 * lbfgs_pairs * n_free
    return DesignMemory(
        n_robots=N,
        n_free=n_free,
        solver=solver,
        problem=FLOAT_BYTES * (10 * nx * nx + 2 * (3 * E) * (3 * N)),
        lqr=FLOAT_BYTES * 10 * (2 * nx + nu) ** 2,
        evaluation=FLOAT_BYTES * (3 * (n + PROPAGATION_PAD) * S * nx + 20 * nx * nx + chunk * (12 * E + nx)),
        inverse_hessian=FLOAT_BYTES * hessian,
        vectors=FLOAT_BYTES * 12 * n_free,
    )


def estimate_design_memory(problem: CostProblem, n_free: int, solver: str, lbfgs_pairs: int) -> DesignMemory:
    """:func:`compute_design_memory` for ``problem``'s sizes."""
    return compute_design_memory(
        problem.model.n_robots,
        len(problem.edges.edges),
        problem.n_ics,
        problem.n_intervals,
        n_free,
        solver,
        lbfgs_pairs,
    )


def read_available_memory() -> tuple[int, str] | None:
    """The memory this machine can give now [bytes] and where that was read; None if it cannot be read."""
    try:
        for line in MEMINFO.read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024, f"MemAvailable in {MEMINFO}"
    except (OSError, ValueError, IndexError):
        pass
    try:
        pages, size = os.sysconf("SC_AVPHYS_PAGES"), os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None
    return (pages * size, "os.sysconf(SC_AVPHYS_PAGES × SC_PAGE_SIZE)") if pages > 0 and size > 0 else None


def check_design_memory(memory: DesignMemory, budget: int | None = None) -> None:
    """Raise DesignError if ``memory.total`` exceeds ``budget`` [bytes] (None: :func:`read_available_memory`; a
    machine whose memory cannot be read is not refused). The message names N, the need by part and the budget."""
    if budget is None:
        found = read_available_memory()
        if found is None:
            return
        budget, source = found
        where = f"this machine has {format_bytes(budget)} available ({source})"
    else:
        where = f"the memory budget is {format_bytes(budget)}"
    if memory.total <= budget:
        return
    hint = (
        "the limited-memory solver (solver 'lbfgs' or 'auto'), a structured gain with fewer entries, or fewer robots"
        if memory.solver == SOLVER_DENSE
        else "fewer robots, fewer rigid edges, fewer initial conditions or a coarser quadrature_step"
    )
    solver = "dense BFGS" if memory.solver == SOLVER_DENSE else "limited-memory BFGS"
    raise DesignError(
        f"the design of N = {memory.n_robots} robots ({memory.n_free} free gain entries, {solver}) needs "
        f"{format_bytes(memory.total)} ({memory.describe_parts()}) but {where}; refused before it started: use {hint}"
    )
