"""Finding and building team controllers: the built-ins by name, or a user's class by ``path/file.py:Class`` or
``module:Class``, each with its parameters validated in one place.

    entry = load_controller("lqr_force")                        # or "examples/my_controller.py:CentroidPD"
    controller = entry.build({"kp": 0.5}, gains=world_gains)    # a TeamController; reset(team) before a run

``gains`` is the design's named gains (``Design.gains``) **in the world frame** of the run (the loop maps them with
``FrameMap.gain_to_sim`` first): the linear built-ins are those gains, and ``lqr_force``/``rigidity_force`` take their
motion from one. Controllers that need no design ignore it.

Parameters: a controller class declares them as a frozen dataclass ``Params`` (validated in its ``__post_init__``,
e.g. with :func:`coopsim.checks.check_number`) and is built as ``cls(params)``; a class without ``Params`` takes no
parameters and is built as ``cls()``. Unknown keys are refused with the list of valid ones. A scenario's
``[controller]`` table is ``{name = "<built-in>" | target = "<file.py:Class | module:Class>", <parameters>}``
(:meth:`ControllerSpec.from_table`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.util
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from controller.baselines.common import find_gain
from controller.baselines.leader_follower import LeaderFollowerController, LeaderFollowerParams
from controller.baselines.lqr_force import LqrForceController, LqrForceParams
from controller.baselines.rigid import RigidController, RigidParams
from controller.baselines.rigidity_force import RigidityForceController, RigidityForceParams
from controller.mpc import MpcController, MpcParams
from controller.team import LinearGainController, TeamController
from coopsim.checks import check_table, freeze, read_table
from coopsim.errors import ConfigError
from coopsim.resources import ResourceNotFoundError, describe_builtins, find_example, list_builtin_names

Gains = Mapping[str, np.ndarray]


@dataclass(frozen=True)
class NoParams:
    """The parameters of a controller that has none."""


@dataclass(frozen=True)
class ControllerEntry:
    """A controller that can be built: its ``name`` (a built-in's, or the target string), its parameters' frozen
    dataclass ``params_type``, ``create(params, gains)`` → TeamController, a one-line ``summary``, and whether it
    ``reads_limits`` (plans with :attr:`controller.team.TeamDescription.limits`: ``coopsim bench`` tells such a
    controller the base's limits, as it tells a governed gain)."""

    name: str
    params_type: type
    create: Callable[[Any, Gains | None], TeamController]
    summary: str = ""
    reads_limits: bool = False

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(self.params_type))

    def parse_params(self, values: Mapping[str, Any] | Any | None = None) -> Any:
        """``values`` (a mapping of parameter → value, or already a ``params_type``) as a validated ``params_type``;
        ConfigError on an unknown or missing key (listing the valid or required ones) or a bad value (the
        dataclass's own message)."""
        if isinstance(values, self.params_type):
            return values
        return read_table({} if values is None else values, self.params_type, f"controller {self.name!r}",
                          noun="parameter", expected="a table of parameters (name = value)",
                          convert=lambda value, _where: freeze(value))

    def build(self, params: Mapping[str, Any] | Any | None = None, gains: Gains | None = None) -> TeamController:
        """A new controller with ``params`` (validated by :meth:`parse_params`) and the design's ``gains`` (world
        frame); ConfigError if what comes out is not a TeamController."""
        controller = self.create(self.parse_params(params), gains)
        check_controller(controller, self.name)
        return controller



def check_controller(controller: Any, who: str) -> None:
    """ConfigError naming ``who`` unless ``controller`` has a str ``name``, a ``rate_hz`` (None or > 0) and
    callable ``reset`` and ``compute_input``."""
    missing = [a for a in ("reset", "compute_input") if not callable(getattr(controller, a, None))]
    missing += [a for a in ("name", "rate_hz") if not hasattr(controller, a)]
    if missing:
        raise ConfigError(f"{who}: {type(controller).__name__} is not a TeamController: it lacks "
                          f"{', '.join(missing)} (a TeamController has name: str, rate_hz: float | None, "
                          "reset(team), compute_input(obs) -> u (N, 6))")
    if not isinstance(controller.name, str) or not controller.name:
        raise ConfigError(f"{who}: its name must be a non-empty string; received {controller.name!r}")
    rate = controller.rate_hz
    if rate is not None and (isinstance(rate, bool) or not isinstance(rate, int | float) or not rate > 0
                             or not np.isfinite(rate)):
        raise ConfigError(f"{who}: rate_hz must be None (every physics step) or a rate > 0 [1/s]; received "
                          f"{rate!r}")


def _linear(name: str) -> ControllerEntry:
    def create(_params, gains):
        return LinearGainController(find_gain(gains, name, f"controller {name!r}"), name=name)

    return ControllerEntry(name, NoParams, create, f"the design's gain K_{name}: u = −K (x − x_e)")


BUILT_IN: Mapping[str, ControllerEntry] = MappingProxyType({
    "relaxed": _linear("relaxed"),
    "lqr": _linear("lqr"),
    "decentralised": _linear("decentralised"),
    "lqr_force": ControllerEntry("lqr_force", LqrForceParams, LqrForceController.from_design,
                                 "the LQR's motion + P+I feedback of the internal force through f_d"),
    "rigidity_force": ControllerEntry("rigidity_force", RigidityForceParams, RigidityForceController.from_design,
                                      "the LQR's motion + P+I regulation of the edge tensions (rigidity matrix)"),
    "rigid": ControllerEntry("rigid", RigidParams, lambda p, _gains: RigidController(p),
                             "the desired grip points move as one rigid body, driven by an LQR on its pose"),
    "leader_follower": ControllerEntry("leader_follower", LeaderFollowerParams,
                                       lambda p, _gains: LeaderFollowerController(p),
                                       "robot 1 runs its own LQR; the others track its measured grip point"),
    "mpc": ControllerEntry("mpc", MpcParams, MpcController, "receding horizon on the linear team model with the "
                           "paper's cost, the limits as constraints (Gauss–Newton SQP on proxsuite)",
                           reads_limits=True),
})
"""The built-in controllers by name."""
LINEAR_GAINS = ("relaxed", "lqr", "decentralised")
"""The built-ins that are a design's linear gains (:class:`~controller.team.LinearGainController`)."""


def load_controller(target: str) -> ControllerEntry:
    """The controller named by ``target``: a built-in name (:data:`BUILT_IN`), ``path/to/file.py:Class`` or
    ``module:Class``. ConfigError: an unknown name (listing the built-ins), a file that does not exist or fails to
    import, a module not found, a class missing (listing the module's candidates), not a TeamController, or a
    ``Params`` that is not a dataclass."""
    if not isinstance(target, str) or not target:
        raise ConfigError(f"controller: expected a name or 'file.py:Class' / 'module:Class'; received {target!r}")
    if target in BUILT_IN:
        return BUILT_IN[target]
    if ":" not in target:
        raise ConfigError(f"unknown controller {target!r}; built-in controllers: {', '.join(BUILT_IN)}; or your "
                          "own as 'path/to/file.py:Class' or 'module:Class'")
    where, _, class_name = target.rpartition(":")
    if not where or not class_name.isidentifier():
        raise ConfigError(f"controller {target!r}: expected 'path/to/file.py:Class' or 'module:Class'")
    module = _import_file(where, target) if where.endswith(".py") or "/" in where or "\\" in where \
        else _import_module(where, target)
    cls = getattr(module, class_name, None)
    if not isinstance(cls, type):
        candidates = sorted(n for n, v in vars(module).items()
                            if isinstance(v, type) and callable(getattr(v, "compute_input", None)))
        raise ConfigError(f"controller {target!r}: {where} has no class {class_name!r}; classes there with a "
                          f"compute_input: {', '.join(candidates) or 'none'}")
    missing = [a for a in ("reset", "compute_input") if not callable(getattr(cls, a, None))]
    if missing:
        raise ConfigError(f"controller {target!r}: {class_name} is not a TeamController: it lacks "
                          f"{', '.join(missing)} (a TeamController has name: str, rate_hz: float | None, "
                          "reset(team), compute_input(obs) -> u (N, 6))")
    params_type = getattr(cls, "Params", None)
    if params_type is None:
        return ControllerEntry(target, NoParams, lambda _p, _gains: cls(), (cls.__doc__ or "").strip()[:80])
    if not (isinstance(params_type, type) and dataclasses.is_dataclass(params_type)):
        raise ConfigError(f"controller {target!r}: {class_name}.Params must be a dataclass of its parameters; "
                          f"received {params_type!r}")
    return ControllerEntry(target, params_type, lambda p, _gains: cls(p), (cls.__doc__ or "").strip()[:80])


def _import_file(where: str, target: str):
    try:  # an existing file wins, else a shipped example (examples/my_controller.py from outside the clone too)
        path = find_example(where).resolve()
    except ResourceNotFoundError as exc:
        raise ConfigError(f"controller {target!r}: the file {where!r} does not exist"
                          + (" (it is a directory)" if Path(where).is_dir() else "")
                          + f"; examples shipped with coopsim: {describe_builtins('example')}") from exc
    # one module per file, under a name of its own, registered so that dataclasses and pickling can find it
    name = f"_coopsim_controller_{path.stem}_{hashlib.sha256(str(path).encode()).hexdigest()[:10]}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ConfigError(f"controller {target!r}: {where!r} cannot be imported as a Python file")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[name]
        raise ConfigError(f"controller {target!r}: importing {where} raised {type(exc).__name__}: {exc}") from exc
    return module


def _import_module(where: str, target: str):
    try:
        return importlib.import_module(where)
    except ModuleNotFoundError as exc:
        if exc.name == where and where in list_builtin_names("example"):  # my_controller:CentroidPD
            return _import_file(f"{where}.py", target)
        raise ConfigError(f"controller {target!r}: no module named {exc.name!r} (for a file, give its path, "
                          "ending in .py)") from exc
    except Exception as exc:
        raise ConfigError(f"controller {target!r}: importing {where} raised {type(exc).__name__}: {exc}") from exc


@dataclass(frozen=True)
class ControllerSpec:
    """Which controller, with which parameters: hashable and picklable (a sweep axis, a scenario's field).
    ``target``: a built-in name or ``file.py:Class`` / ``module:Class``; ``params``: sorted (key, value) pairs.
    Built from code or from a ``[controller]`` table (:meth:`from_table`); both validate at once."""

    target: str
    params: tuple = ()

    def __post_init__(self) -> None:
        params = dict(self.params)
        object.__setattr__(self, "params", tuple(sorted((k, freeze(v)) for k, v in params.items())))
        load_controller(self.target).parse_params(params)

    @classmethod
    def from_table(cls, table: Mapping[str, Any], where: str = "controller") -> ControllerSpec:
        """From ``{name = "<built-in>", ...}`` or ``{target = "<file.py:Class>", ...}``; the other keys are the
        controller's parameters."""
        check_table(table, where, "a table (name or target, and parameters)")
        has = [k for k in ("name", "target") if k in table]
        if len(has) != 1:
            raise ConfigError(f"{where}: give exactly one of name (a built-in: {', '.join(BUILT_IN)}) or target "
                              f"('file.py:Class' or 'module:Class'); received {', '.join(has) or 'neither'}")
        key = has[0]
        target = table[key]
        if key == "name" and target not in BUILT_IN:
            raise ConfigError(f"{where}.name: unknown built-in controller {target!r}; built-ins: "
                              f"{', '.join(BUILT_IN)} (your own: target = 'file.py:Class')")
        if key == "target" and (not isinstance(target, str) or ":" not in target):
            raise ConfigError(f"{where}.target: expected 'path/to/file.py:Class' or 'module:Class'; received "
                              f"{target!r}")
        params = {k: v for k, v in table.items() if k != key}
        try:
            return cls(target, tuple(params.items()))
        except ConfigError as exc:
            raise ConfigError(f"{where}: {exc}") from exc

    @property
    def is_linear_gain(self) -> bool:
        """Whether this is one of the design's linear gains (the loop compiles those into its impedance map)."""
        return self.target in LINEAR_GAINS

    def build(self, gains: Gains | None = None) -> TeamController:
        """A new controller (see :meth:`ControllerEntry.build`)."""
        return load_controller(self.target).build(dict(self.params), gains)
