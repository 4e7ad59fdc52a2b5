"""Imperfections and disturbances of a run: each one small piece, off by default, validated here, found through one
table (:class:`Imperfections`) and applied by the loop at one of its seams.

The loop (``sim.loop``) exposes four seams; an imperfection uses one or more, and one that is off costs nothing
(the loop then takes exactly the ideal path, bit-identical to a run without this module):

- **sensors** — what the controller reads of the wrist F/T sensors, from MuJoCo's reading (:class:`SensorModel`):
  white noise σ per axis, a constant bias, a first-order low-pass filter (as real F/T pipelines run), a delay of k
  steps. Noise is drawn from the run's generator.
- **torques** — when the computed joint torques reach the motors (:class:`TorqueDelay`): k steps later.
- **platform** — what the base does with its velocity command (:class:`PlatformModel`): a first-order following
  lag, then acceleration and velocity limits per axis, before MuJoCo's velocity servo.
- **before/after the physics step** — pushes on the object (:class:`PushSchedule`): wrench pulses at a point of the
  object, fixed or drawn from the run's generator.

Two more change the run's models once, before it starts: friction (:class:`Friction`: Coulomb ``frictionloss`` and
viscous damping on the arm joints and on the object's passive yaw hinges, in MuJoCo only — the controller does not
know them), and wrong knowledge (:class:`ModelError`: the payload mass the controller feeds forward vs the true one;
the arms' link masses in the Pinocchio twin vs MuJoCo's). The smooth start (``SimConfig.ramp_time``: u blended in
with a smoothstep) is the last imperfection-like option and lives in SimConfig.

Units: SI — forces [N], torques [N·m], times [s], velocities [m/s] and [rad/s], accelerations [m/s²], [rad/s²].
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from coopsim.checks import check_number
from coopsim.errors import ConfigError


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
class Imperfections:
    """Every imperfection of a run (all off by default); a scenario's ``[imperfections.*]`` tables."""

    sensor: SensorModel = field(default_factory=SensorModel)
    actuation: TorqueDelay = field(default_factory=TorqueDelay)
    friction: Friction = field(default_factory=Friction)
    platform: PlatformModel = field(default_factory=PlatformModel)
    pushes: tuple[Push, ...] = ()
    random_pushes: RandomPushes = field(default_factory=RandomPushes)
    model: ModelError = field(default_factory=ModelError)

    def __post_init__(self) -> None:
        pushes = tuple(p if isinstance(p, Push) else Push(**p) for p in self.pushes)
        object.__setattr__(self, "pushes", pushes)

    @property
    def active(self) -> tuple[str, ...]:
        """The names of the active ones."""
        out = [name for name in ("sensor", "actuation", "friction", "platform", "model") if getattr(self, name).active]
        if self.pushes or self.random_pushes.count:
            out.append("pushes")
        return tuple(out)


_SECTIONS = {"sensor": SensorModel, "actuation": TorqueDelay, "friction": Friction, "platform": PlatformModel,
             "random_pushes": RandomPushes, "model": ModelError}


def build_imperfections(values: dict, base: Imperfections | None = None) -> Imperfections:
    """An :class:`Imperfections` from a TOML-shaped mapping (``{"sensor": {"noise_force": 0.5}, "pushes": [...]}``)
    over ``base``; unknown keys are rejected with the valid ones."""
    base = base or Imperfections()
    if not isinstance(values, dict):
        raise ConfigError(f"imperfections: expected a table; received {values!r}")
    unknown = sorted(set(values) - {*_SECTIONS, "pushes"})
    if unknown:
        raise ConfigError(f"imperfections: unknown key(s) {', '.join(map(repr, unknown))}; valid keys: "
                          f"{', '.join([*_SECTIONS, 'pushes'])}")
    changes: dict[str, Any] = {}
    for name, cls in _SECTIONS.items():
        if name in values:
            valid = [f.name for f in dataclasses.fields(cls)]
            sub = values[name]
            bad = sorted(set(sub) - set(valid)) if isinstance(sub, dict) else ["<not a table>"]
            if bad:
                raise ConfigError(f"imperfections.{name}: unknown key(s) {', '.join(map(repr, bad))}; valid keys: "
                                  f"{', '.join(valid)}")
            changes[name] = dataclasses.replace(getattr(base, name), **sub)
    if "pushes" in values:
        valid = [f.name for f in dataclasses.fields(Push)]
        pushes = []
        for i, p in enumerate(values["pushes"]):
            bad = sorted(set(p) - set(valid))
            if bad:
                raise ConfigError(f"imperfections.pushes[{i}]: unknown key(s) {', '.join(map(repr, bad))}; valid "
                                  f"keys: {', '.join(valid)}")
            pushes.append(Push(**p))
        changes["pushes"] = tuple(pushes)
    return dataclasses.replace(base, **changes)


def list_imperfection_fields() -> tuple[str, ...]:
    """Dotted paths (below ``imperfections.``) of every scalar or vector field."""
    out = []
    for name, cls in _SECTIONS.items():
        out += [f"{name}.{f.name}" for f in dataclasses.fields(cls)]
    return (*out, "pushes")


# --- the runtime pieces the loop calls --------------------------------------------------------------------------
class SensorPipeline:
    """Writes the controller's reading (N, 6) from the raw one each step (see :class:`SensorModel`); in-place
    arithmetic on preallocated buffers (a few µs per step)."""

    def __init__(self, spec: SensorModel, n: int, dt: float, rng: np.random.Generator) -> None:
        self.rng, self.n = rng, n
        self.sigma = np.tile(np.r_[np.full(3, spec.noise_force), np.full(3, spec.noise_torque)], (n, 1))
        self.noisy = bool(spec.noise_force or spec.noise_torque)
        self.bias = np.tile(np.r_[spec.bias_force, spec.bias_torque], (n, 1))
        self.alpha = dt / (spec.filter_time_constant + dt) if spec.filter_time_constant else 1.0
        self.filtered = bool(spec.filter_time_constant)
        self.state = np.zeros((n, 6))
        self.started = False
        self.delay = spec.delay_steps
        self.ring = np.zeros((self.delay + 1, n, 6))
        self.count = 0
        self.x = np.zeros((n, 6))
        self.noise = np.zeros((n, 6))
        self.diff = np.zeros((n, 6))

    def __call__(self, raw: np.ndarray, out: np.ndarray) -> None:
        x = self.x
        np.add(raw, self.bias, out=x)
        if self.noisy:
            self.rng.standard_normal(out=self.noise)
            self.noise *= self.sigma
            x += self.noise
        if self.filtered:
            if not self.started:  # the filter starts at the first reading (no start-up transient from zero)
                self.state[:] = x
                self.started = True
            else:
                np.subtract(x, self.state, out=self.diff)
                self.diff *= self.alpha
                self.state += self.diff
            x = self.state
        if not self.delay:
            out[:] = x
            return
        d1 = self.delay + 1
        self.ring[self.count % d1] = x
        self.count += 1
        # the reading of `delay` steps ago (the first one held until as many have come in)
        out[:] = self.ring[max(self.count - 1 - self.delay, 0) % d1]


class TorquePipeline:
    """Holds computed torques ``delay_steps`` steps before they reach the motors; until the first arrives the motors
    hold ``initial`` (the home keyframe's holding torques)."""

    def __init__(self, spec: TorqueDelay, initial: np.ndarray) -> None:
        self.delay = spec.delay_steps
        self.ring = np.zeros((self.delay + 1, np.size(initial)))
        self.initial = np.asarray(initial, dtype=float).copy()
        self.count = 0

    def __call__(self, computed: np.ndarray, applied: np.ndarray) -> None:
        d = self.delay
        self.ring[self.count % (d + 1)] = computed
        self.count += 1
        applied[:] = self.ring[(self.count - 1 - d) % (d + 1)] if self.count > d else self.initial


class PlatformPipeline:
    """Lag, acceleration limit and velocity limit between the platform law's command and the servo (three scalars:
    plain floats, cheaper than numpy on 3-vectors)."""

    def __init__(self, spec: PlatformModel, dt: float) -> None:
        self.alpha = dt / (spec.lag + dt) if spec.lag else 1.0
        inf = math.inf
        self.vmax = (inf, inf, inf) if spec.max_velocity is None else tuple(spec.max_velocity)
        self.dvmax = (inf, inf, inf) if spec.max_acceleration is None else tuple(a * dt for a in spec.max_acceleration)
        self.v = [0.0, 0.0, 0.0]

    def __call__(self, command: np.ndarray, out: np.ndarray) -> None:
        a, v = self.alpha, self.v
        for i, c in enumerate(command.tolist()):
            dv = a * (c - v[i])
            lim = self.dvmax[i]
            dv = lim if dv > lim else -lim if dv < -lim else dv
            w = v[i] + dv
            lim = self.vmax[i]
            v[i] = lim if w > lim else -lim if w < -lim else w
        out[0], out[1], out[2] = v


class PushPipeline:
    """Writes the active pushes' wrench into ``xfrc_applied`` of the object's root body before each physics step
    (and zeros once a push ends); outside every push it does nothing."""

    def __init__(self, pushes: tuple[Push, ...], body: int, xfrc: np.ndarray, xpos: np.ndarray, xmat: np.ndarray,
                 xipos: np.ndarray, dt: float) -> None:
        self.pushes = pushes
        self.starts = [round(p.start / dt) for p in pushes]
        self.ends = [round((p.start + p.duration) / dt) for p in pushes]
        self.first, self.last = min(self.starts), max(self.ends)
        self.body, self.xfrc, self.xpos, self.xmat, self.xipos = body, xfrc, xpos, xmat, xipos
        self.wrench = np.zeros(6)  # the applied [f ; τ about the body's com] of the current step (world)
        self.on = False

    def __call__(self, k: int) -> None:
        if k < self.first or k > self.last:
            return
        w = self.wrench
        w[:] = 0.0
        active = False
        for p, a, b in zip(self.pushes, self.starts, self.ends, strict=True):
            if a <= k < b:
                active = True
                f = np.asarray(p.force)
                R = self.xmat[self.body].reshape(3, 3)
                r = self.xpos[self.body] + R @ np.asarray(p.point) - self.xipos[self.body]  # lever about the com
                w[:3] += f
                w[3:] += np.asarray(p.torque) + np.cross(r, f)
        if active or self.on:
            self.xfrc[self.body] = w  # MuJoCo's xfrc_applied: force and torque at the body's com, world frame
        self.on = active


def perturb_link_masses(pm, arm_joint_ids: np.ndarray, sigma: float, rng: np.random.Generator):
    """A copy of a Pinocchio model whose arm links (the bodies of ``arm_joint_ids``) have mass and inertia scaled by
    (1 + ε), ε ~ N(0, σ²) clipped at −0.9; returns (model, the factors)."""
    import pinocchio as pin

    out = pin.Model(pm)
    factors = np.clip(1.0 + sigma * rng.standard_normal(len(arm_joint_ids)), 0.1, None)
    for j, s in zip(arm_joint_ids, factors, strict=True):
        inertia = out.inertias[int(j)]
        out.inertias[int(j)] = pin.Inertia(float(s) * inertia.mass, inertia.lever.copy(),
                                           float(s) * inertia.inertia.copy())
    return out, factors
