"""What is not ideal about a run — the descriptions (the scenario's ``[imperfections.*]`` tables): each one small
frozen piece, off by default, validated here, found through one table (:class:`Imperfections`); the engine side of
each (what acts on the run at one of the step's stages) is its piece in :mod:`sim.pieces`, found through
:data:`sim.pieces.PIECES`.

Each description is read by its piece, which acts at one of the step's stages (:mod:`sim.stages`): the sense
stage — what the controller reads of the wrist F/T sensors (:class:`SensorModel`: white noise σ per axis, a
constant bias, a first-order low-pass as real F/T pipelines run, a delay of k steps; noise from the run's generator);
the actuate stage — when the computed torques reach the motors
(:class:`TorqueDelay`) and pushes on the object before the physics step (:class:`Push`, :class:`RandomPushes`:
wrench pulses at a point of the object, fixed or drawn from the run's generator); the platform stage — what the base
does with its velocity command (:class:`PlatformModel`: a following lag, acceleration and velocity limits). Two
change the run's models once, before it starts: friction (:class:`Friction`: Coulomb ``frictionloss`` and viscous
damping on the arm joints and the object's passive yaw hinges, in MuJoCo only — the controller does not know them)
and wrong knowledge (:class:`ModelError`: the payload the controller feeds forward vs the true one, the arms' link
masses in the Pinocchio twin vs MuJoCo's, a base acceleration it is not told). The smooth start
(``RunSettings.ramp_time``) is a run setting, not an imperfection. One that is off costs nothing: the ideal run
takes exactly the ideal path. Four more are the hardware's suspects (issue 21): load-dependent friction in the
object's passive hinges (:class:`LoadFriction`: a bearing's Coulomb torque μ r |F| under the force F it
transmits), a safety monitor that brakes the team (:class:`SafetyMonitor`), a grasp that can slip along the bar
(:class:`GraspSlip`), and a base pose the controller believes from odometry (:class:`Odometry`).

Units: SI — forces [N], torques [N·m], times [s], velocities [m/s] and [rad/s], accelerations [m/s²], [rad/s²].
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from coopsim.checks import check_number, read_table
from coopsim.errors import ConfigError
from coopsim.scenario.localisation import Localisation, Odometry


def _number(value: Any, name: str, minimum: float = 0.0, strict: bool = False) -> float:
    return check_number(value, f"imperfections.{name}", minimum, strict)


def _steps(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise ConfigError(f"imperfections.{name} must be a whole number of 1 ms steps >= 0 (a delay that is not a "
                          f"whole number of steps cannot be applied); received {value!r}")
    return int(value)


def _vector(value: Any, name: str, size: int, minimum: float | None = None, strict: bool = False) -> tuple:
    arr = np.asarray(value, dtype=float) if not isinstance(value, int | float) else np.full(size, float(value))
    if arr.shape != (size,) or not np.all(np.isfinite(arr)) or (minimum is not None and (
            np.any(arr <= minimum) if strict else np.any(arr < minimum))):
        bound = "" if minimum is None else f" each {'>' if strict else '>='} {minimum:g}"
        raise ConfigError(f"imperfections.{name} must be {size} finite numbers{bound} (or one for all); received "
                          f"{value!r}")
    return tuple(float(v) for v in arr)


@dataclass(frozen=True)
class SensorModel:
    """The controller's reading of each wrist sensor: r = LPF(s + b + n) delayed ``delay_steps``; n ~ N(0, σ²) per
    axis, each step. ``noise_force`` σ [N], ``noise_torque`` σ [N·m], ``bias_force`` (3,) [N] and ``bias_torque``
    (3,) [N·m] in the sensor frame (every arm the same), ``filter_time_constant`` τ [s] of a first-order low-pass
    (y ← y + (Δt/(τ+Δt)) (x − y), backward Euler; 0: none), ``delay_steps`` k (readings k steps old besides
    MuJoCo's own one step)."""

    noise_force: float = 0.0
    noise_torque: float = 0.0
    bias_force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    bias_torque: tuple[float, float, float] = (0.0, 0.0, 0.0)
    filter_time_constant: float = 0.0
    delay_steps: int = 0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "noise_force", _number(self.noise_force, "sensor.noise_force"))
        set_(self, "noise_torque", _number(self.noise_torque, "sensor.noise_torque"))
        set_(self, "bias_force", _vector(self.bias_force, "sensor.bias_force", 3))
        set_(self, "bias_torque", _vector(self.bias_torque, "sensor.bias_torque", 3))
        set_(self, "filter_time_constant", _number(self.filter_time_constant, "sensor.filter_time_constant"))
        set_(self, "delay_steps", _steps(self.delay_steps, "sensor.delay_steps"))

    @property
    def active(self) -> bool:
        return bool(self.noise_force or self.noise_torque or any(self.bias_force) or any(self.bias_torque)
                    or self.filter_time_constant or self.delay_steps)


@dataclass(frozen=True)
class TorqueDelay:
    """``delay_steps`` k: the torques computed at step j reach the motors at step j + k (the motors hold the home's
    holding torques until the first arrives)."""

    delay_steps: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "delay_steps", _steps(self.delay_steps, "actuation.delay_steps"))

    @property
    def active(self) -> bool:
        return self.delay_steps > 0


@dataclass(frozen=True)
class Friction:
    """Joint friction MuJoCo applies and the controller does not know: ``arm_coulomb`` [N·m] (frictionloss) and
    ``arm_viscous`` [N·m·s/rad] (added to the joints' damping) on every arm joint; ``grip_coulomb`` and
    ``grip_viscous`` on the object's passive yaw hinges."""

    arm_coulomb: float = 0.0
    arm_viscous: float = 0.0
    grip_coulomb: float = 0.0
    grip_viscous: float = 0.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _number(getattr(self, f.name), f"friction.{f.name}"))

    @property
    def active(self) -> bool:
        return any(getattr(self, f.name) for f in dataclasses.fields(self))


@dataclass(frozen=True)
class PlatformModel:
    """A base that cannot follow perfectly: the velocity command v_c passes a first-order lag ``lag`` τ [s]
    (v ← v + (Δt/(τ+Δt))(v_c − v)), then is rate-limited to ``max_acceleration`` and clipped to ``max_velocity``
    per axis (x [m/s], y [m/s], yaw [rad/s]; accelerations [m/s²], [rad/s²]; None: unlimited), before MuJoCo's
    velocity servo (kv 2000 N·s/m) realises it."""

    max_velocity: tuple[float, float, float] | None = None
    max_acceleration: tuple[float, float, float] | None = None
    lag: float = 0.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("max_velocity", "max_acceleration"):
            value = getattr(self, name)
            if value is not None:
                set_(self, name, _vector(value, f"platform.{name}", 3, minimum=0.0, strict=True))
        set_(self, "lag", _number(self.lag, "platform.lag"))

    @property
    def active(self) -> bool:
        return self.max_velocity is not None or self.max_acceleration is not None or self.lag > 0


@dataclass(frozen=True)
class Push:
    """One wrench pulse on the object: from ``start`` [s] for ``duration`` [s], force (3,) [N] (world frame) applied
    at ``point`` (3,) [m] in the object's root frame (default its origin, grip 1) and torque (3,) [N·m]."""

    start: float
    duration: float
    force: tuple[float, float, float]
    point: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "start", _number(self.start, "pushes.start"))
        set_(self, "duration", _number(self.duration, "pushes.duration", strict=True))
        for name in ("force", "point", "torque"):
            set_(self, name, _vector(getattr(self, name), f"pushes.{name}", 3))


@dataclass(frozen=True)
class RandomPushes:
    """``count`` pushes drawn from the run's generator: start uniform in ``window`` (t0, t1) [s], horizontal force of
    magnitude uniform in [0, ``force_max``] [N] and uniform direction, at the object's origin, ``duration`` [s]."""

    count: int = 0
    window: tuple[float, float] = (1.0, 10.0)
    force_max: float = 10.0
    duration: float = 0.2

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "count", _steps(self.count, "random_pushes.count"))
        w = _vector(self.window, "random_pushes.window", 2, minimum=0.0)
        if w[1] < w[0]:
            raise ConfigError(f"imperfections.random_pushes.window must be (t0, t1) with t0 <= t1; received {w}")
        set_(self, "window", w)
        set_(self, "force_max", _number(self.force_max, "random_pushes.force_max"))
        set_(self, "duration", _number(self.duration, "random_pushes.duration", strict=True))

    def draw(self, rng: np.random.Generator) -> tuple[Push, ...]:
        out = []
        for _ in range(self.count):
            start = float(rng.uniform(*self.window))
            magnitude = float(rng.uniform(0.0, self.force_max))
            angle = float(rng.uniform(-math.pi, math.pi))
            out.append(Push(start, self.duration, (magnitude * math.cos(angle), magnitude * math.sin(angle), 0.0)))
        return tuple(out)


@dataclass(frozen=True)
class ModelError:
    """Wrong knowledge: the controller feeds forward the weight of ``true payload + payload_mass_error`` [kg] (the
    true object is MuJoCo's); its Pinocchio twin has every arm link's mass (and inertia, com kept) scaled by
    (1 + ε), ε ~ N(0, ``link_mass_error``²) per link from the run's generator (relative, ≥ 0; clipped at −0.9);
    ``platform_acceleration_known`` false: the arms' inverse dynamics take the base's acceleration as zero (an arm
    controller that is not told how its base moves; by default it is estimated from the base's velocity)."""

    payload_mass_error: float = 0.0
    link_mass_error: float = 0.0
    platform_acceleration_known: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "payload_mass_error",
                           check_number(self.payload_mass_error, "imperfections.model.payload_mass_error [kg]"))
        object.__setattr__(self, "link_mass_error", _number(self.link_mass_error, "model.link_mass_error"))
        if not isinstance(self.platform_acceleration_known, bool):
            raise ConfigError(f"imperfections.model.platform_acceleration_known must be true or false; received "
                              f"{self.platform_acceleration_known!r}")

    @property
    def active(self) -> bool:
        return bool(self.payload_mass_error or self.link_mass_error or not self.platform_acceleration_known)


@dataclass(frozen=True)
class LoadFriction:
    """Load-dependent Coulomb friction in the object's passive yaw hinges (a plain or rolling bearing under load):
    each hinge's friction torque limit is τ_f = μ r |F| [N·m], with F [N] the force the hinge transmitted in the last
    physics step (MuJoCo's ``cfrc_int`` of the hinge's child body: the squeeze, the weight share and the inertia
    through that joint), ``coefficient`` μ the bearing's friction coefficient (dimensionless; plain bearings
    0.05–0.2, rolling bearings ~0.002) and ``radius`` r [m] the bearing's friction radius (half its bore). It adds to
    ``friction.grip_coulomb``; in MuJoCo only (the controller does not know it)."""

    coefficient: float = 0.0
    radius: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "coefficient", _number(self.coefficient, "load_friction.coefficient"))
        object.__setattr__(self, "radius", _number(self.radius, "load_friction.radius [m]"))

    @property
    def active(self) -> bool:
        return self.coefficient * self.radius > 0.0


@dataclass(frozen=True)
class SafetyMonitor:
    """A safety monitor as the LWR's controller runs one: when a monitored quantity stays above its threshold for
    longer than ``over_time`` [s], the team stops as KUKA's STOP 0 does (drives off, brakes applied at once: every
    arm's motor torque becomes 0 and each arm joint is held by a brake of ``brake_torque_ratio`` × its rated torque,
    MuJoCo's dry friction; the base's velocity command becomes 0) and, ``brake_time`` [s] later, the run ends with
    the stop reason ``safety_stop`` and a message naming the quantity, its value and the time.

    Quantities (None: not monitored): ``max_wrist_force`` [N] on |f| of each wrist sensor's force on what lies
    beyond its tool (the reading less the tool's and grip's weight, as a sensor tared with its tool reads it; world
    frame, MuJoCo's reading, one step old), ``max_torque_ratio`` on max_j |τ_j| / τ_max,j of the torques that reach
    each arm's motors (the LWR 4+'s rated 176/176/100/100/100/38/38 N·m)."""

    max_wrist_force: float | None = None
    max_torque_ratio: float | None = None
    over_time: float = 0.01
    brake_time: float = 0.5
    brake_torque_ratio: float = 1.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.max_wrist_force is not None:
            set_(self, "max_wrist_force", _number(self.max_wrist_force, "safety.max_wrist_force [N]", strict=True))
        if self.max_torque_ratio is not None:
            set_(self, "max_torque_ratio", _number(self.max_torque_ratio, "safety.max_torque_ratio", strict=True))
        set_(self, "over_time", _number(self.over_time, "safety.over_time [s]"))
        set_(self, "brake_time", _number(self.brake_time, "safety.brake_time [s]"))
        set_(self, "brake_torque_ratio", _number(self.brake_torque_ratio, "safety.brake_torque_ratio",
                                                  strict=True))

    @property
    def active(self) -> bool:
        return self.max_wrist_force is not None or self.max_torque_ratio is not None


@dataclass(frozen=True)
class GraspSlip:
    """A grasp that can slip along the bar: each grip's connection transmits a force along the bar's axis F_t [N]
    (the stiff connection itself: arm 1's hinge, the others' connects), and where |F_t| exceeds μ f_grip the grip
    slides along the bar at ṡ = sign(F_t) (|F_t| − μ f_grip) / c (a regularised Coulomb law: the force stays within
    c ṡ of its limit while sliding). ``friction_coefficient`` μ (dimensionless; None: no slip, the stiff
    connection, the limit μ → ∞), ``grip_force`` f_grip [N] (the gripper's normal force; μ f_grip is the total
    tangential capacity of its jaws), ``slip_damping`` c [N·s/m]. Each grip's slip distance s_k [m] (+ along the
    bar's axis, from grip 1 towards grip 2) is recorded (``grip_slip``). Bars only; in MuJoCo only."""

    friction_coefficient: float | None = None
    grip_force: float = 50.0
    slip_damping: float = 100.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.friction_coefficient is not None:
            set_(self, "friction_coefficient", _number(self.friction_coefficient, "grasp.friction_coefficient"))
        set_(self, "grip_force", _number(self.grip_force, "grasp.grip_force [N]", strict=True))
        set_(self, "slip_damping", _number(self.slip_damping, "grasp.slip_damping [N·s/m]", strict=True))

    @property
    def active(self) -> bool:
        return self.friction_coefficient is not None

    @property
    def capacity(self) -> float:
        """μ f_grip [N] (inf when off)."""
        return math.inf if self.friction_coefficient is None else self.friction_coefficient * self.grip_force


#: an imperfection's table name → its description, in the order they are listed as active (the registry: adding
#: one is its dataclass above and its line here; its engine piece is its sim.pieces.PIECES entry). The
#: ``pushes`` list of :class:`Push` is the one table that is not a single description (it is listed as active with
#: ``random_pushes``); ``localisation`` is one :class:`Localisation` (every base) or a tuple of them (one per base).
TABLES: Mapping[str, type] = MappingProxyType({
    "sensor": SensorModel, "actuation": TorqueDelay, "friction": Friction, "platform": PlatformModel,
    "model": ModelError, "random_pushes": RandomPushes, "load_friction": LoadFriction, "safety": SafetyMonitor,
    "grasp": GraspSlip, "odometry": Odometry, "localisation": Localisation,
})


def _post_init(self) -> None:
    pushes = tuple(p if isinstance(p, Push) else read_table(p, Push, f"imperfections.pushes[{i}]")
                   for i, p in enumerate(self.pushes))
    object.__setattr__(self, "pushes", pushes)
    if isinstance(self.localisation, list | tuple):
        object.__setattr__(self, "localisation", _read_localisations(self.localisation, "imperfections.localisation"))
    for name, cls in TABLES.items():
        value = getattr(self, name)
        if not (isinstance(value, cls) or name == "localisation" and isinstance(value, tuple)):
            raise ConfigError(f"imperfections.{name}: expected a {cls.__name__}"
                              f"{' or a list of them (one per base)' if name == 'localisation' else ''}; received "
                              f"{type(value).__name__}")
    if self.odometry.active and _is_active(self.localisation):
        raise ConfigError("imperfections.odometry and imperfections.localisation are both set; expected one of them "
                          "(the odometry table is localisation's odometry-only case: move its fields into "
                          "[imperfections.localisation])")


def _is_active(value: Any) -> bool:
    return any(v.active for v in value) if isinstance(value, tuple) else value.active


def _active(self) -> tuple[str, ...]:
    """The names of the active ones (``pushes`` for fixed or random pushes)."""
    out = []
    for name in TABLES:
        if name == "random_pushes":
            if self.pushes or self.random_pushes.count:
                out.append("pushes")
        elif _is_active(getattr(self, name)):
            out.append(name)
    return tuple(out)


Imperfections = dataclasses.make_dataclass(
    "Imperfections",
    [(name, cls, field(default_factory=cls)) for name, cls in TABLES.items()]
    + [("pushes", tuple, field(default=()))],
    frozen=True,
    namespace={"__post_init__": _post_init, "active": property(_active), "__module__": __name__,
               "__doc__": "Every imperfection of a run (all off by default), one field per :data:`TABLES` entry and "
                          "the ``pushes`` list: a scenario's ``[imperfections.*]`` tables."},
)


def build_imperfections(values: Mapping[str, Any], base: Imperfections | None = None) -> Imperfections:
    """An :class:`Imperfections` from a TOML-shaped mapping (``{"sensor": {"noise_force": 0.5}, "pushes": [...]}``)
    over ``base``: each table given replaces fields of the base's; unknown keys are rejected with the valid ones
    (:func:`coopsim.checks.read_table`, the message naming ``imperfections.<table>``)."""
    base = base or Imperfections()
    convert: dict[str, Any] = {name: _read_over(getattr(base, name)) for name in TABLES}
    convert["pushes"] = _read_pushes
    convert["localisation"] = _read_localisation_over(base.localisation)
    return read_table(values, Imperfections, "imperfections", base=base, convert=convert)


def _read_over(current: Any):
    """A reader of one imperfection table over its ``current`` description."""
    return lambda table, where: read_table(table, type(current), where, base=current)


def _read_localisation_over(current: Localisation | tuple[Localisation, ...]):
    """A reader of ``imperfections.localisation`` over its ``current`` description: one table (``[imperfections.
    localisation]``: every base; over a list, its fields replace those of every base's) or a list of tables
    (``[[imperfections.localisation]]``: one per base, each over the defaults)."""
    def read(values: Any, where: str) -> Localisation | tuple[Localisation, ...]:
        if isinstance(values, list | tuple):
            return _read_localisations(values, where)
        if isinstance(current, tuple):
            return tuple(read_table(values, Localisation, where, base=c) for c in current)
        return read_table(values, Localisation, where, base=current)
    return read


def _read_localisations(values: list | tuple, where: str) -> tuple[Localisation, ...]:
    if not values:
        raise ConfigError(f"{where}: expected one table per base ([[imperfections.localisation]]) or one table for "
                          f"every base ([imperfections.localisation]); received an empty list")
    return tuple(v if isinstance(v, Localisation) else read_table(v, Localisation, f"{where}[{i}]")
                 for i, v in enumerate(values))


def _read_pushes(values: Any, where: str) -> tuple[Push, ...]:
    if not isinstance(values, list | tuple):
        raise ConfigError(f"{where}: expected an array of tables ([[imperfections.pushes]] with start, duration and "
                          f"force); received {values!r}")
    return tuple(read_table(p, Push, f"{where}[{i}]") for i, p in enumerate(values))


def list_imperfection_fields() -> tuple[str, ...]:
    """Dotted paths (below ``imperfections.``) of every scalar or vector field."""
    out = []
    for name, cls in TABLES.items():
        out += [f"{name}.{f.name}" for f in dataclasses.fields(cls)]
    return (*out, "pushes")
