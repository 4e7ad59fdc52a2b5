"""The hardware limits a controller is told (a scenario's ``[limits]`` table), and the reference governor's switch.

What the *controller* knows; the plant's own limits (what the base really does) stay in
``imperfections.platform`` and may differ from these (a sweep can make them differ). Every limit is optional (None:
unlimited); a given one must be > 0:

    base_velocity      (3,) the base's velocity per axis: x [m/s], y [m/s], yaw [rad/s] (world frame)
    base_acceleration  (3,) the base's acceleration per axis: x [m/s²], y [m/s²], yaw [rad/s²]
    grip_speed         the speed of every grip point, commanded |ξ̇_d,i| and actual |ξ̇_i| [m/s]
    wrist_force        the wrist force of every robot beyond its share of the object's weight, quasi-static
                       f°_i ≈ K (ξ_d,i − ξ_i) (paper eq. 7) [N]

``governor``: a linear gain (relaxed, lqr, decentralised) runs under the governor (:mod:`controller.governor`),
which slows the gain's own closed loop only as much as these limits ask; ``governor_rate_hz`` its update rate [1/s]
(the physics rate divided by a whole number); ``governor_horizon`` [s] how far ahead it predicts the response;
``governor_margin`` the fraction of each limit it keeps in reserve (0 ≤ m < 1) for what the linear model does not
know (the base's lag, the arms' dynamics, the team's tracking error); ``governor_scale_rate`` [1/s] the fastest rise
of its time scale s. (The governed reference keeps the design's nominal path exactly, so it needs no limit on the
formation: governing never costs the formation on the model.)

The base is asked what the platform law feeds forward to it (:mod:`sim.platform`): from the velocity of its arms'
desired centroid, ċ_d = mean_i ξ̇_d,i (x, y), and of the formation's heading, ψ̇_d = (h × ḣ)_z / |h|² with
h = Σ_i w_i ξ_d,i, the velocity ṗ* = ċ_d − ψ̇_d e_z × o (o the desired centroid's offset from the base) and the
yaw rate ψ̇_d (:class:`controller.formation.BaseOffsets`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from coopsim.checks import check_flag, check_number
from coopsim.errors import ConfigError

#: the axes of the base limits, in order
BASE_AXES = ("x", "y", "yaw")


def _axes(value, name: str) -> tuple[float, float, float] | None:
    """None, or three numbers > 0 (one number: the same for x, y and yaw), as a tuple; ConfigError naming ``name``."""
    if value is None:
        return None
    arr = (
        np.full(3, value, dtype=float)
        if isinstance(value, int | float) and not isinstance(value, bool)
        else np.asarray(value, dtype=float)
        if np.ndim(value) == 1 and not isinstance(value, str)
        else None
    )
    if arr is None or arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ConfigError(
            f"limits.{name}: expected 3 finite numbers > 0 (x, y, yaw; or one for all) or none; "
            f"received {value!r}"
        )
    return tuple(float(v) for v in arr)


def _scalar(value, name: str) -> float | None:
    return None if value is None else check_number(value, f"limits.{name}", 0.0, strict=True)


@dataclass(frozen=True)
class Limits:
    """The limits the controller is told (module docstring for each field and its units); all None: no limits."""

    base_velocity: tuple[float, float, float] | None = None
    base_acceleration: tuple[float, float, float] | None = None
    grip_speed: float | None = None
    wrist_force: float | None = None
    governor: bool = False
    governor_rate_hz: float = 20.0
    governor_horizon: float = 30.0
    governor_margin: float = 0.05
    governor_scale_rate: float = 0.5

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("base_velocity", "base_acceleration"):
            set_(self, name, _axes(getattr(self, name), name))
        for name in ("grip_speed", "wrist_force"):
            set_(self, name, _scalar(getattr(self, name), name))
        set_(self, "governor", check_flag(self.governor, "limits.governor"))
        set_(
            self,
            "governor_rate_hz",
            check_number(self.governor_rate_hz, "limits.governor_rate_hz [1/s]", 0.0, strict=True),
        )
        set_(
            self,
            "governor_horizon",
            check_number(self.governor_horizon, "limits.governor_horizon [s]", 0.0, strict=True),
        )
        set_(self, "governor_scale_rate", check_number(self.governor_scale_rate,
                                                       "limits.governor_scale_rate [1/s]", 0.0, strict=True))
        margin = check_number(self.governor_margin, "limits.governor_margin", 0.0)
        if margin >= 1.0:
            raise ConfigError(
                f"limits.governor_margin: expected a fraction 0 <= m < 1 of each limit kept in "
                f"reserve; received {margin!r}"
            )
        set_(self, "governor_margin", margin)
        if self.governor and not self.any:
            raise ConfigError(
                "limits.governor = true needs at least one limit (base_velocity, base_acceleration, "
                "grip_speed or wrist_force); none is given"
            )

    @property
    def any(self) -> bool:
        """Whether at least one limit is given."""
        return any(getattr(self, name) is not None for name in LIMIT_FIELDS)

    def replace(self, **changes) -> Limits:
        """These limits with ``changes`` (field names), validated again."""
        return dataclasses.replace(self, **changes)

    def describe(self) -> str:
        """One line: the limits given, with units (``none`` without any)."""
        parts = []
        for name, unit in (("base_velocity", "m/s, m/s, rad/s"), ("base_acceleration", "m/s², m/s², rad/s²")):
            value = getattr(self, name)
            if value is not None:
                parts.append(f"{name} ({', '.join(f'{v:g}' for v in value)}) [{unit}]")
        for name, unit in (("grip_speed", "m/s"), ("wrist_force", "N")):
            value = getattr(self, name)
            if value is not None:
                parts.append(f"{name} {value:g} [{unit}]")
        return "; ".join(parts) if parts else "none"


LIMIT_FIELDS = ("base_velocity", "base_acceleration", "grip_speed", "wrist_force")
"""The limits proper (the other fields of :class:`Limits` set up the governor)."""
LIMITS_KEYS = tuple(f.name for f in dataclasses.fields(Limits))
"""The keys of a scenario's ``[limits]`` table."""
