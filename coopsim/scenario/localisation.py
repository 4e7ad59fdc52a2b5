"""Where each robot believes its base is: the descriptions of the localisation imperfections — a base's
:class:`Localisation` (a calibration offset of its frame, odometry drift, a random walk, white noise, an absolute fix
at a rate with a latency) and the shared platform's :class:`Odometry` (its odometry-only case, today's table) — and
which base gets which (:func:`list_base_localisations`). They are fields of
:class:`coopsim.scenario.imperfections.Imperfections` (``[imperfections.localisation]``, one table for every base or
``[[imperfections.localisation]]`` one per base; ``[imperfections.odometry]``); the engine side is
:class:`sim.pieces.localisation.LocalisationPiece`.

Units: SI — positions [m], angles [rad], rates [Hz], times [s]; a drift per metre is [m/m] or [rad/m].
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from coopsim.checks import check_number, check_shape
from coopsim.errors import ConfigError

if TYPE_CHECKING:  # (imperfections imports this module)
    from coopsim.scenario.imperfections import Imperfections

#: the odometry's seven fields (:class:`Odometry`, and each base's :class:`Localisation`)
ODOMETRY_FIELDS = ("drift_per_metre", "drift_per_radian", "yaw_drift_per_metre", "random_walk_per_metre",
                   "random_walk_per_radian", "noise_position", "noise_yaw")


def _check_odometry(spec: Any, table: str) -> None:
    """Validate (and set as floats) the :data:`ODOMETRY_FIELDS` of ``spec``, named ``imperfections.<table>.*``."""
    set_ = object.__setattr__
    for name in ("drift_per_metre", "drift_per_radian"):
        set_(spec, name, check_number(getattr(spec, name), f"imperfections.{table}.{name}", -1.0, strict=True))
    set_(spec, "yaw_drift_per_metre", check_number(spec.yaw_drift_per_metre,
                                                   f"imperfections.{table}.yaw_drift_per_metre [rad/m]"))
    for name in ("random_walk_per_metre", "random_walk_per_radian", "noise_position", "noise_yaw"):
        set_(spec, name, check_number(getattr(spec, name), f"imperfections.{table}.{name}", 0.0))


@dataclass(frozen=True)
class Odometry:
    """The base pose the controller believes (odometry) against the true one: the arms' world-frame impedance, the
    team feedback and the platform law all read it. From the true increments of each step (Δb the translation in
    the base frame, |Δb| its length, Δθ the rotation) the belief integrates

        Δb̂ = (1 + ``drift_per_metre``) Δb + n_b,         n_b ~ N(0, ``random_walk_per_metre``² |Δb| I₂)
        Δθ̂ = (1 + ``drift_per_radian``) Δθ + ``yaw_drift_per_metre`` |Δb| + n_θ,   n_θ ~ N(0, ``random_walk_per_radian``² |Δθ|)
        p̂ ← p̂ + R(θ̂) Δb̂,   θ̂ ← θ̂ + Δθ̂

    (systematic drift [m/m], [rad/rad], [rad/m]; random walks σ [m/√m], [rad/√rad]), started at the true pose; the
    controller reads p̂ + n_p, θ̂ + n_yaw with white noise σ ``noise_position`` [m] per axis and ``noise_yaw``
    [rad] per reading, and the velocity the belief's increments imply (scale and yaw drift, no noise). The world-frame
    velocity the platform law commands reaches the base turned by θ − θ̂ (it is sent in the believed base frame).
    Draws from the run's generator, only for the non-zero σ. It is the odometry-only case of :class:`Localisation`
    (no calibration offset, no fix), for every base: :meth:`to_localisation`; the two tables exclude each other."""

    drift_per_metre: float = 0.0
    drift_per_radian: float = 0.0
    yaw_drift_per_metre: float = 0.0
    random_walk_per_metre: float = 0.0
    random_walk_per_radian: float = 0.0
    noise_position: float = 0.0
    noise_yaw: float = 0.0

    def __post_init__(self) -> None:
        _check_odometry(self, "odometry")

    @property
    def active(self) -> bool:
        return any(getattr(self, f.name) for f in dataclasses.fields(self))

    def to_localisation(self) -> Localisation:
        """The same odometry as a base's :class:`Localisation` (no offset, no fix)."""
        return Localisation(**{name: getattr(self, name) for name in ODOMETRY_FIELDS})


@dataclass(frozen=True)
class Localisation:
    """One base's localisation: the pose (x, y, yaw) its robot believes of its base against the true one. The
    robot's world-frame state (its grip points ξ_i, what its controller and its impedance layer read) is computed
    through the belief; the physics runs on the truth; both are recorded.

    The estimate T̃ = (p̃, θ̃) is the odometry of :class:`Odometry` (the seven fields of :data:`ODOMETRY_FIELDS`,
    the same equations, started at the true pose) with an absolute fix: with ``fix_rate`` r > 0 [Hz] the true pose
    is sampled every P = 1/(r Δt) physics steps, with white noise σ ``fix_noise_position`` [m] per axis and
    ``fix_noise_yaw`` [rad], and each sample arrives ``fix_latency`` L [s] later (L/Δt steps; 0: in the step it
    is taken): it then replaces T̃ (the sample of the pose of L ago, not brought forward), and the odometry
    integrates from it. Without a fix (r = 0) the estimate is the odometry alone. P and L/Δt must be whole numbers
    of steps (:meth:`count_fix_steps`; refused otherwise, naming the rates that are).

    The robot reads its base frame through a constant calibration offset Δ = (dx [m], dy [m], dyaw [rad]) in the
    base frame: ``calibration_offset`` plus, drawn once per base when the run is built (base after base, from the
    run's generator), N(0, ``calibration_error_position``²) [m] per axis and N(0, ``calibration_error_yaw``²)
    [rad] — robots calibrated each with its own error; T̂ = T̃ Δ, i.e. p̂ = p̃ + R(θ̃) (dx, dy), θ̂ = θ̃ + dyaw, plus the reading's white noise
    (``noise_position``, ``noise_yaw``); the velocity it reads is the odometry's of that frame, R(θ̃) (u + ω̂ e_z ×
    (dx, dy)) with u the odometry's base-frame velocity and ω̂ its yaw rate. The world-frame velocity the base law
    commands reaches the base turned by θ − θ̂ (it is sent in the believed base frame). Draws from the run's
    generator, only for the non-zero σ, base after base."""

    calibration_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    calibration_error_position: float = 0.0
    calibration_error_yaw: float = 0.0
    drift_per_metre: float = 0.0
    drift_per_radian: float = 0.0
    yaw_drift_per_metre: float = 0.0
    random_walk_per_metre: float = 0.0
    random_walk_per_radian: float = 0.0
    noise_position: float = 0.0
    noise_yaw: float = 0.0
    fix_rate: float = 0.0
    fix_latency: float = 0.0
    fix_noise_position: float = 0.0
    fix_noise_yaw: float = 0.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "calibration_offset", tuple(float(v) for v in check_shape(
            self.calibration_offset, (3,), "imperfections.localisation.calibration_offset (dx [m], dy [m], dyaw [rad])")))
        for name in ("calibration_error_position", "calibration_error_yaw"):
            set_(self, name, check_number(getattr(self, name), f"imperfections.localisation.{name}", 0.0))
        _check_odometry(self, "localisation")
        set_(self, "fix_rate", check_number(self.fix_rate, "imperfections.localisation.fix_rate [Hz]", 0.0))
        for name in ("fix_latency", "fix_noise_position", "fix_noise_yaw"):
            set_(self, name, check_number(getattr(self, name), f"imperfections.localisation.{name}", 0.0))
            if getattr(self, name) and not self.fix_rate:
                raise ConfigError(f"imperfections.localisation.{name} is {getattr(self, name):g} but there is no "
                                  f"fix (fix_rate 0: odometry only); expected fix_rate > 0 [Hz] with it, or "
                                  f"{name} 0")

    @property
    def active(self) -> bool:
        return any(getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "calibration_offset") \
            or any(self.calibration_offset)

    def count_fix_steps(self, dt: float) -> tuple[int, int]:
        """(P, L/Δt): the fix's period and latency in physics steps of ``dt`` [s] ((0, 0) without a fix); a
        ConfigError naming the field when one is not a whole number of steps (to 1e-9), with the nearest that
        are."""
        if not self.fix_rate:
            return 0, 0
        period = 1.0 / (self.fix_rate * dt)
        k = round(period)
        if k < 1 or abs(period - k) > 1e-9 * period:
            near = sorted({max(1, math.floor(period)), max(1, math.ceil(period))})
            options = " or ".join(f"{1.0 / (n * dt):.10g} Hz ({n} step{'s' if n > 1 else ''})" for n in near)
            raise ConfigError(f"imperfections.localisation.fix_rate {self.fix_rate:g} Hz is a period of "
                              f"{period:.4g} physics steps of {dt * 1e3:g} ms; expected a whole number of steps: "
                              f"e.g. {options}")
        steps = self.fix_latency / dt
        n = round(steps)
        if abs(steps - n) > 1e-9 * max(1.0, steps):
            raise ConfigError(f"imperfections.localisation.fix_latency {self.fix_latency:g} s is {steps:.4g} physics "
                              f"steps of {dt * 1e3:g} ms; expected a whole number of steps: e.g. "
                              f"{math.floor(steps) * dt:g} s or {math.ceil(steps) * dt:g} s")
        return int(k), int(n)


def list_base_localisations(imp: Imperfections, n_bases: int) -> tuple[Localisation, ...] | None:
    """Each base's :class:`Localisation` for a team of ``n_bases`` bases (in the order of their indices), or None
    when no base has one: ``imp.localisation``'s list (one per base: ConfigError naming the field unless it has
    ``n_bases`` entries), its one table for every base, or the odometry table's (:meth:`Odometry.to_localisation`)
    for every base."""
    loc = imp.localisation
    if isinstance(loc, tuple):
        if len(loc) != n_bases:
            tables, bases = f"table{'s' if len(loc) != 1 else ''}", f"base{'s' if n_bases != 1 else ''}"
            raise ConfigError(f"imperfections.localisation: {len(loc)} {tables} ([[imperfections.localisation]], one "
                              f"per base) for a team of {n_bases} {bases}; expected {n_bases} (base 0 first), or one "
                              f"[imperfections.localisation] table for every base")
        return loc if any(b.active for b in loc) else None
    if loc.active:
        return (loc,) * n_bases
    return (imp.odometry.to_localisation(),) * n_bases if imp.odometry.active else None
