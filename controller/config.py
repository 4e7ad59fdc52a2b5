"""The design configuration: one frozen dataclass, every default in one place, two presets, TOML files.

Defaults are the paper's values (Section IV). Where the paper is silent (horizon T, margin σ, the five initial
conditions "around x0") the defaults are the ``paper`` preset's choices. Presets (why two, and their results:
``docs/presets.md``):

- ``paper``: Q = 0.01 I, T = 45 s, σ = 0.001 1/s  (the paper's weights as printed; the defaults below)
- ``fast``:  Q = I,      T = 20 s, σ = 0.01 1/s   (quick runs and tests; the command-line default)

A TOML file holds any subset of the fields below at top level (plus optionally ``preset = "fast"`` choosing the base
the file's values override); unknown keys are rejected with the list of valid ones. Matrices are written as nested
arrays, scalars mean "times the identity".
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np

from controller.cost import CostProblem, build_cost_problem
from controller.design import BfgsSettings
from controller.model import DIM, STATE_PER_ROBOT, TeamModel, build_team_model
from controller.rigidity import list_all_pairs, validate_edges
from coopsim import paper
from coopsim.checks import (
    as_weight_matrix,
    check_n_robots,
    check_positive,
    freeze,
    read_table,
    read_toml_file,
)
from coopsim.errors import ConfigError, ShapeError


def _team_state_at_rest(*positions: tuple[float, float, float]) -> tuple[float, ...]:
    """The team state [ξ_d, ξ, ξ̇] robot after robot, each robot at rest on its desired position (Assumption 2)."""
    return tuple(v for p in positions for v in (*p, *p, 0.0, 0.0, 0.0))


def build_state_at_rest(positions) -> tuple[float, ...]:
    """The team state (9N,) of robots at rest on ``positions`` (N, 3) [m] with ξ_d = ξ (Assumption 2)."""
    return _team_state_at_rest(*(tuple(float(v) for v in p) for p in positions))


#: paper, Section IV: x0 and x_e (robot 1 at the first position, robot 2 at the second) [m]
PAPER_START = build_state_at_rest(paper.START_POSITIONS)
PAPER_GOAL = build_state_at_rest(paper.GOAL_POSITIONS)
#: the five initial conditions: the whole formation shifted by these offsets [m], in this order
PAPER_IC_SHIFTS = paper.IC_SHIFTS

Matrix = float | tuple[tuple[float, ...], ...]


def _freeze(value):
    """Nested lists/arrays -> nested tuples of floats (hashable, comparable); scalars -> float."""
    return freeze(value, numeric=True)


@dataclass(frozen=True)
class DesignConfig:
    """A design problem and how to solve it. Units: [kg], [N·s/m], [N/m], [m], [s], [1/s].

    Attributes:
        n_robots: N ≥ 2.
        imp_M, imp_D, imp_K: impedance inertia, damping, stiffness (3 × 3 SPD, or a scalar times I).
        goal: x_e (9N), an equilibrium: ξ_d = ξ, ξ̇ = 0. ``None`` only for N = 2 (the paper's goal).
        start: nominal initial state x0 (9N) with ξ_d = ξ (Assumption 2). ``None`` only for N = 2 (the paper's x0).
        ic_shifts: the initial conditions are ``start`` with every ξ_d and ξ shifted by each of these (S × 3).
        edges: rigid edges (i, j), 0-based robots; ``None`` means all pairs.
        q_bar: rigidity weight q̄_k (inside the square), scalar or one per edge.
        Q, R, S: state (9N × 9N, PSD), input (6N × 6N, SPD) and terminal (9N × 9N, PSD) weights of J.
        T: horizon [s]. quadrature_step: largest grid step h [s] of the cost (T/h rounded up to a multiple of 4).
        margin: stability margin σ [1/s] for the start LQR and every trial gain.
        c1, c2: Wolfe constants. grad_rtol, cost_rtol, max_iterations, max_time [s], first_step: see BfgsSettings.
        baseline_Q, baseline_R: weights of the standard LQR baseline (MATLAB ``lqr``, no margin).
        structure: None, or the communication structure of a third, decentralised gain designed beside the two
            (``local`` | ``formation`` | ``full`` | an explicit graph of robot pairs; :mod:`controller.structure`).
    """

    n_robots: int = 2
    imp_M: Matrix = 10.0
    imp_D: Matrix = 80.0
    imp_K: Matrix = 120.0
    goal: tuple[float, ...] | None = None
    start: tuple[float, ...] | None = None
    ic_shifts: tuple[tuple[float, float, float], ...] = PAPER_IC_SHIFTS
    edges: tuple[tuple[int, int], ...] | None = None
    q_bar: float | tuple[float, ...] = 1000.0
    Q: Matrix = 0.01
    R: Matrix = 20.0
    S: Matrix = 1.0
    T: float = 45.0
    quadrature_step: float = 0.02
    margin: float = 0.001
    # the solver's defaults live in BfgsSettings
    c1: float = BfgsSettings.c1
    c2: float = BfgsSettings.c2
    grad_rtol: float = BfgsSettings.grad_rtol
    cost_rtol: float = BfgsSettings.cost_rtol
    max_iterations: int = BfgsSettings.max_iterations
    max_time: float = BfgsSettings.max_time
    first_step: float = BfgsSettings.first_step
    baseline_Q: Matrix = 1.0
    baseline_R: Matrix = 1000.0
    structure: str | tuple[tuple[int, int], ...] | None = None
    name: str = field(default="custom", compare=False)

    def __post_init__(self) -> None:
        N = check_n_robots(self.n_robots)
        set_ = object.__setattr__
        for key in ("imp_M", "imp_D", "imp_K", "Q", "R", "S", "baseline_Q", "baseline_R", "q_bar"):
            set_(self, key, _freeze(getattr(self, key)))
        for key, paper_value in (("goal", PAPER_GOAL), ("start", PAPER_START)):
            value = getattr(self, key)
            if value is None:
                if N != 2:
                    raise ConfigError(
                        f"{key}: the paper's {key} is for 2 robots; give a {9 * N}-vector for N = {N}"
                    )
                value = paper_value
            try:
                shape = np.shape(value)
            except ValueError:  # a ragged nested list
                shape = "a ragged nesting"
            if shape != (STATE_PER_ROBOT * N,):
                raise ShapeError(
                    f"{key}: expected shape ({STATE_PER_ROBOT * N},) ({STATE_PER_ROBOT} values [ξ_d, ξ, ξ̇] per "
                    f"robot, n_robots = {N}) but received {shape}; a configuration that changes n_robots must "
                    "also give start and goal for that many robots"
                )
            set_(self, key, _freeze(value))
        shifts = np.asarray(self.ic_shifts, dtype=float)
        if shifts.ndim != 2 or shifts.shape[1] != DIM or shifts.shape[0] < 1:
            raise ConfigError(f"ic_shifts: expected shape (S, 3) with S >= 1 but received {shifts.shape}")
        set_(self, "ic_shifts", _freeze(shifts))
        set_(self, "edges", validate_edges(list_all_pairs(N) if self.edges is None else self.edges, N))
        for key in ("T", "quadrature_step"):
            set_(self, key, check_positive(getattr(self, key), key))
        # everything below raises a ConfigError naming the field if it is wrong
        bfgs = self.bfgs_settings()  # validates the solver's fields, which are stored as it normalised them
        for key in _shared_bfgs_fields():
            set_(self, key, getattr(bfgs, key))
        self.build_cost_problem()
        nx, nu = STATE_PER_ROBOT * N, 6 * N
        as_weight_matrix(self.baseline_Q, nx, "baseline_Q", definite=False)
        as_weight_matrix(self.baseline_R, nu, "baseline_R", definite=True)
        if self.structure is not None:
            from controller.structure import build_gain_mask

            if not isinstance(self.structure, str):
                set_(self, "structure", tuple(tuple(int(v) for v in e) for e in self.structure))
            build_gain_mask(self.structure, N, self.edges)  # raises, listing the structures, if unknown

    def build_model(self) -> TeamModel:
        """The team model ẋ = A x + B u of N robots with this impedance (M [kg], D [N·s/m], K [N/m])."""
        M, D, K = (
            np.asarray(v) if np.ndim(v) else float(v) * np.eye(DIM)
            for v in (self.imp_M, self.imp_D, self.imp_K)
        )
        return build_team_model(M, D, K, self.n_robots)

    def initial_conditions(self) -> np.ndarray:
        """x0 (S × 9N): ``start`` with the ξ_d and ξ of every robot shifted by each row of ``ic_shifts``."""
        x = np.tile(np.asarray(self.start, dtype=float), (len(self.ic_shifts), 1))
        shifts = np.asarray(self.ic_shifts, dtype=float)
        for r in range(self.n_robots):
            for offset in (0, DIM):
                c = STATE_PER_ROBOT * r + offset
                x[:, c : c + DIM] += shifts
        return x

    def build_cost_problem(self) -> CostProblem:
        """The cost J(K) of this configuration: model, edges, goal, initial conditions, weights, horizon, grid."""
        return build_cost_problem(
            self.build_model(),
            self.edges,
            np.asarray(self.goal),
            self.initial_conditions(),
            self.Q,
            self.R,
            self.S,
            self.q_bar,
            self.T,
            self.quadrature_step,
        )

    def bfgs_settings(self) -> BfgsSettings:
        """The solver settings: every BfgsSettings field this config has (the others keep their defaults)."""
        return BfgsSettings(**{key: getattr(self, key) for key in _shared_bfgs_fields()})

    def to_dict(self) -> dict:
        """Plain JSON/TOML-ready values (nested lists), with ``name``."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "structure" and v is None:
                continue  # no decentralised gain: the same configuration (and hash) as before the field existed
            out[f.name] = np.asarray(v).tolist() if isinstance(v, tuple) else v
        return out


def _shared_bfgs_fields() -> tuple[str, ...]:
    """The BfgsSettings fields that DesignConfig also has (c1, c2, margin, tolerances, caps, first_step)."""
    own = {f.name for f in dataclasses.fields(DesignConfig)}
    return tuple(f.name for f in dataclasses.fields(BfgsSettings) if f.name in own)


#: the named presets (read-only: a preset is changed here, in one place, never by a caller)
PRESETS: Mapping[str, DesignConfig] = MappingProxyType(
    {
        "paper": DesignConfig(name="paper"),
        "fast": DesignConfig(Q=1.0, T=20.0, margin=0.01, name="fast"),
    }
)


def preset(name: str) -> DesignConfig:
    """The named preset; ConfigError listing the presets if unknown."""
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; available presets: {', '.join(PRESETS)}")
    return PRESETS[name]


def list_field_names() -> tuple[str, ...]:
    """The keys a configuration file may set (every DesignConfig field but ``name``), in declaration order."""
    return tuple(f.name for f in dataclasses.fields(DesignConfig) if f.name != "name")


def build_config_from_mapping(values: dict, base: DesignConfig | None = None) -> DesignConfig:
    """``base`` (or the preset named by ``values["preset"]``, else the defaults) with ``values`` replacing fields."""
    values = read_table(values, ("preset", *list_field_names()), "", noun="configuration key")
    preset_name = values.pop("preset", None)
    if preset_name is not None:
        base = preset(str(preset_name))
    base = DesignConfig() if base is None else base
    return dataclasses.replace(base, **values)


def load_config(path: str | Path, base: DesignConfig | None = None) -> DesignConfig:
    """Read a TOML file into a DesignConfig (see the module docstring); ConfigError on unknown keys or bad values."""
    path = Path(path)
    values = read_toml_file(path, "configuration file")
    try:
        cfg = build_config_from_mapping(values, base)
    except ConfigError as exc:
        raise type(exc)(f"configuration file {str(path)!r}: {exc}") from exc
    except TypeError as exc:  # a value of the wrong kind that a check did not name (e.g. a table for a number)
        raise ConfigError(f"configuration file {str(path)!r}: {exc}") from exc
    return dataclasses.replace(cfg, name=f"{cfg.name}+{path.name}")


def hash_config(config: DesignConfig) -> str:
    """SHA-256 of the configuration's canonical JSON: a cached design is reused only for the same configuration
    (the design-relevant hash of a scenario is that of its DesignConfig)."""
    return hashlib.sha256(json.dumps(config.to_dict(), sort_keys=True, default=str).encode()).hexdigest()
