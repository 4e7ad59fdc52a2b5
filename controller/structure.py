"""Decentralised gains: the design of Algorithm 1 restricted to a communication graph (a fixed zero pattern of K).

Robot i's command u_i (rows 6i…6i+6 of K) may use robot j's state x_j (columns 9j…9j+9) only if i = j or i and j
communicate. A structure names the communication graph:

- ``local``: no communication, each robot uses its own 9 states (K block-diagonal);
- ``formation``: the rigid edges of the problem (each robot uses its own and its formation neighbours' states);
- ``full``: everyone talks to everyone (the dense K of :func:`controller.design.design_gain`);
- an explicit graph: a sequence of undirected robot pairs (i, j) that communicate (an empty one is ``local``).

A communication graph need not contain the rigid edges. Two robots joined by a rigid edge but not by a link are still
coupled physically, through the object (A's off-diagonal blocks) and through the cost (the rigidity term still
penalises their g_ij): the design simply has fewer entries to act with. ``local`` is the extreme case, so the
behaviour is allowed rather than an error; :func:`list_unlinked_rigid_edges` says which rigid edges a graph leaves
out, for callers that want to warn.

Structured start (:func:`find_structured_start`): Algorithm 1 needs a gain in the pattern whose closed loop on the
coupled team has every eigenvalue left of −σ. The candidates, each checked on the team's A − BK:

- ``truncated_lqr``: the margin-σ LQR of the whole team (the unstructured design's start) with the entries outside
  the pattern set to zero (for ``full`` this is exactly that start);
- ``own_loop_lqr(σ')``: block-diagonal, each robot's margin-σ' LQR for its own loop without the object's spring
  (A_ii with the K/N terms removed), weights the diagonal blocks of the design's Q and R, σ' = σ, 2σ, 5σ, 10σ.
  Why that model: with identical robot gains the team's closed loop splits into N − 1 relative modes, which do not
  feel the object's spring (Σ_j (ξ_d,j − ξ_j) = 0), and one common mode, which feels the full K. The robot's own
  block of A (spring K/N) is neither, and an LQR on it leans on a spring that the relative modes do not have: on the
  ``fast`` preset it leaves a relative mode just left of 0 (tests/test_structure.py). Designed without the spring,
  the relative modes keep the margin by construction and only the common mode has to be checked.

Of the candidates that meet the margin, the one with the lowest J is returned (the design is local: a lower start
is closer to a good optimum); DesignError if none does. The truncated LQR is the usual winner, the own-loop LQR the
fallback (which won where: docs/decentralised.md).

A ``local`` design ends close to the margin: Algorithm 1 then crawls near the stability boundary and may end on
``max_iterations`` rather than on the gradient test (figures: docs/decentralised.md).

Size: a pattern has 54 N (``local``) to 54 N (1 + 2E/N) (``formation``) free entries instead of 54 N²; Algorithm 1
chooses its inverse-Hessian model by that count (dense BFGS up to ``BfgsSettings.dense_limit``, limited memory
beyond: :mod:`controller.design`), so a ``local`` design of up to 37 robots keeps the dense model.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from controller.cost import CostProblem, compute_closed_loop, compute_cost, compute_spectral_abscissa
from controller.design import BfgsSettings, DesignResult, design_gain, estimate_gain_design_memory
from controller.design_memory import check_design_memory
from controller.lqr import design_lqr
from controller.model import DIM, INPUT_PER_ROBOT, STATE_PER_ROBOT
from controller.rigidity import Edges, list_all_pairs, validate_edges
from coopsim.checks import check_n_robots
from coopsim.errors import ConfigError, DesignError

#: the named structures, in order of decreasing communication
STRUCTURE_NAMES = ("full", "formation", "local")

#: multiples of the margin σ tried for the per-robot LQR start
OWN_LOOP_MARGIN_FACTORS = (1.0, 2.0, 5.0, 10.0)

Structure = str | Sequence[tuple[int, int]]


def list_structure_names() -> tuple[str, ...]:
    """The names a structure may have (besides an explicit graph)."""
    return STRUCTURE_NAMES


def describe_structure(structure: Structure) -> str:
    """A short label: the name, or ``graph[(0, 1), …]`` for an explicit graph."""
    if isinstance(structure, str):
        return structure
    return "graph[" + ", ".join(f"({int(i)}, {int(j)})" for i, j in structure) + "]"


def build_communication_graph(structure: Structure, n_robots: int, edges) -> Edges:
    """The undirected links (i, j) of ``structure`` for N robots whose rigid edges are ``edges``.

    ``full``: all pairs; ``formation``: the rigid edges; ``local``: none; a sequence of pairs: those pairs, validated
    like rigid edges (robots 0…N−1, no self-loops or duplicates). ConfigError on an unknown name (listing the valid
    ones) or an invalid pair.
    """
    n = check_n_robots(n_robots)
    if isinstance(structure, str):
        if structure == "full":
            return list_all_pairs(n)
        if structure == "formation":
            return validate_edges(edges, n)
        if structure == "local":
            return ()
        raise ConfigError(
            f"unknown gain structure {structure!r}; valid structures: {', '.join(STRUCTURE_NAMES)}, "
            "or a list of robot pairs (i, j) that communicate"
        )
    try:
        pairs = list(structure)
    except TypeError as exc:
        raise ConfigError(
            f"gain structure: expected one of {', '.join(STRUCTURE_NAMES)} or a list of robot pairs (i, j); "
            f"received {structure!r}"
        ) from exc
    if not pairs:
        return ()
    try:
        return validate_edges(pairs, n)
    except ConfigError as exc:
        raise ConfigError(f"communication graph: {str(exc).removeprefix('edges: ')}") from exc


def build_gain_mask(structure: Structure, n_robots: int, edges) -> np.ndarray:
    """The zero pattern of K (bool, 6N × 9N): True where u_i may use x_j, i.e. i = j or (i, j) is a link."""
    n = check_n_robots(n_robots)
    links = build_communication_graph(structure, n, edges)
    talks = np.eye(n, dtype=bool)
    for i, j in links:
        talks[i, j] = talks[j, i] = True
    return np.kron(talks, np.ones((INPUT_PER_ROBOT, STATE_PER_ROBOT), dtype=bool))


def list_unlinked_rigid_edges(structure: Structure, n_robots: int, edges) -> Edges:
    """The rigid edges whose two robots do not communicate under ``structure`` (allowed; see the module docstring)."""
    links = {frozenset(e) for e in build_communication_graph(structure, n_robots, edges)}
    return tuple(e for e in validate_edges(edges, n_robots) if frozenset(e) not in links)


@dataclass(frozen=True, eq=False)
class StructuredStart:
    """A stabilising start in the pattern: K (exactly 0.0 outside it), how it was made, its J and slowest
    closed-loop eigenvalue's real part on the coupled team [1/s]."""

    K: np.ndarray
    method: str
    cost: float
    spectral_abscissa: float


@dataclass(frozen=True, eq=False)
class StructuredDesign:
    """A structured design: the structure's label, its links and mask, the start and Algorithm 1's result.

    ``result.K`` is exactly 0.0 where ``mask`` is False; ``start_time`` [s] is the time the start search took
    (``result.wall_time`` covers Algorithm 1 only).
    """

    structure: str
    links: Edges
    mask: np.ndarray
    start: StructuredStart
    result: DesignResult
    start_time: float


def _own_loop_gain(problem: CostProblem, sigma: float) -> np.ndarray:
    """blockdiag_i of the margin-σ LQR of robot i's loop without the object's spring (module docstring)."""
    m = problem.model
    K = np.zeros((m.n_inputs, m.n_states))
    for i in range(m.n_robots):
        x = slice(STATE_PER_ROBOT * i, STATE_PER_ROBOT * (i + 1))
        u = slice(INPUT_PER_ROBOT * i, INPUT_PER_ROBOT * (i + 1))
        A_i = m.A[x, x].copy()
        A_i[2 * DIM :, : 2 * DIM] = 0.0  # the (K/N)(ξ_d,i − ξ_i) terms: the object's spring
        K[u, x] = design_lqr(A_i, m.B[x, u], problem.Q[x, x], problem.R[u, u], margin=sigma).K
    return K


def list_start_candidates(
    problem: CostProblem, mask: np.ndarray, margin: float
) -> list[tuple[str, np.ndarray]]:
    """The structured start candidates (name, K in the pattern), not yet checked on the team."""
    m = problem.model
    full = design_lqr(m.A, m.B, problem.Q, problem.R, margin=margin).K
    out = [("truncated_lqr", np.where(mask, full, 0.0))]
    for factor in OWN_LOOP_MARGIN_FACTORS:
        sigma = factor * margin
        try:
            out.append((f"own_loop_lqr(sigma={sigma:g})", _own_loop_gain(problem, sigma)))
        except DesignError:
            continue
    return out


def find_structured_start(problem: CostProblem, mask: np.ndarray, margin: float) -> StructuredStart:
    """The lowest-J candidate of :func:`list_start_candidates` that meets the margin σ [1/s] on the coupled team.

    Raises DesignError, listing every candidate's slowest eigenvalue, if none does.
    """
    tried, best = [], None
    for method, K in list_start_candidates(problem, mask, margin):
        a = compute_spectral_abscissa(compute_closed_loop(problem, K))
        tried.append(f"{method}: {a:.3g}")
        if a <= -margin:
            cost = compute_cost(problem, K)
            if np.isfinite(cost) and (best is None or cost < best.cost):
                best = StructuredStart(K, method, cost, a)
    if best is None:
        raise DesignError(
            f"no structured start stabilises the team with margin σ = {margin:g} 1/s (slowest eigenvalue real "
            f"part needs <= {-margin:g}); candidates tried: {'; '.join(tried)}"
        )
    return best


def design_structured_gain(
    problem: CostProblem,
    structure: Structure,
    settings: BfgsSettings,
    K_start: np.ndarray | None = None,
    progress=None,
) -> StructuredDesign:
    """Algorithm 1 on the entries of K that ``structure`` allows (the problem's rigid edges define ``formation``).

    ``K_start``: a stabilising gain in the pattern (e.g. the ``local`` design for ``formation``); None searches one
    with :func:`find_structured_start`. Raises ConfigError on a bad structure, DesignError if no start is found, and
    DesignError before the start search if the design needs more memory than the machine has (or
    ``settings.memory_budget``: :func:`controller.design_memory.check_design_memory`).
    """
    n = problem.model.n_robots
    rigid = problem.edges.edges
    links = build_communication_graph(structure, n, rigid)
    mask = build_gain_mask(structure, n, rigid)
    check_design_memory(estimate_gain_design_memory(problem, settings, mask), settings.memory_budget)
    t0 = time.perf_counter()
    if K_start is None:
        start = find_structured_start(problem, mask, settings.margin)
    else:
        K_start = np.asarray(K_start, dtype=float)
        start = StructuredStart(
            K_start,
            "given",
            compute_cost(problem, K_start),
            compute_spectral_abscissa(compute_closed_loop(problem, K_start)),
        )
    start_time = time.perf_counter() - t0
    result = design_gain(problem, start.K, settings, progress=progress, mask=mask)
    label = structure if isinstance(structure, str) else describe_structure(links)
    return StructuredDesign(label, links, mask, start, result, start_time)
