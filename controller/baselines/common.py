"""What the baselines share: the update-rate parameter, a saturated P + I force regulator, and looking up a design
gain by name."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from coopsim.checks import check_number
from coopsim.errors import ConfigError


def check_rate(value, who: str) -> float:
    """A controller's ``rate_hz`` parameter [1/s]: 0 (every physics step) or a positive rate."""
    return check_number(value, f"{who}.rate_hz [1/s] (0: every physics step)", 0.0)


def rate_or_none(rate_hz: float) -> float | None:
    """The TeamController ``rate_hz`` of a parameter (0 → None: every physics step)."""
    return None if rate_hz == 0.0 else float(rate_hz)


@dataclass(frozen=True)
class ForceFeedbackParams:
    """The parameters of a motion gain plus P + I force feedback: ``motion_gain`` (a design gain's name), ``kp``
    [N/N], ``ki`` [1/s], ``max_integral`` [N] (the clamp of the integral term), ``rate_hz`` [1/s] (0: every step).
    Defaults tuned in MuJoCo (docs/baselines.md).
    ``who`` names the controller in messages."""

    who: ClassVar[str] = "force feedback"
    motion_gain: str = "lqr"
    kp: float = 2.0
    ki: float = 80.0
    max_integral: float = 20.0
    rate_hz: float = 0.0

    def __post_init__(self) -> None:
        who = self.who
        if not isinstance(self.motion_gain, str) or not self.motion_gain:
            raise ConfigError(f"{who}.motion_gain must be a design gain's name; received {self.motion_gain!r}")
        check_number(self.kp, f"{who}.kp [-]", 0.0)
        check_number(self.ki, f"{who}.ki [1/s]", 0.0)
        check_number(self.max_integral, f"{who}.max_integral [N]", 0.0)
        check_rate(self.rate_hz, who)


def find_gain(gains: Mapping[str, np.ndarray] | None, name: str, who: str) -> np.ndarray:
    """The design gain ``name`` (6N × 9N, world frame) of ``gains``; ConfigError listing the gains there are."""
    if gains is None:
        raise ConfigError(f"{who} needs the design's gain {name!r} but was given no design gains")
    if name not in gains:
        raise ConfigError(f"{who}: unknown gain {name!r}; the design holds {', '.join(gains) or 'none'}")
    return np.asarray(gains[name], float)


class ForceRegulator:
    """c = −k_p f − k_i z, z = ∫ f dt, per entry [N]; the integral term is clamped, |k_i z| ≤ ``max_integral`` [N]
    (anti-wind-up: z stops there), the proportional term is not. The integral is the rectangle rule over the update
    times. ``f`` is whatever force vector the controller regulates to zero (internal forces, edge tensions)."""

    def __init__(self, kp: float, ki: float, max_integral: float, size: int) -> None:
        self.kp, self.ki = kp, ki
        self.z_max = max_integral / ki if ki > 0 else 0.0
        self.integral = np.zeros(size)
        self.t_last: float | None = None

    def reset(self, size: int) -> None:
        self.integral = np.zeros(size)
        self.t_last = None

    def update(self, t: float, f: np.ndarray) -> np.ndarray:
        """The correction c for the force ``f`` measured at ``t`` [s]."""
        if self.t_last is not None and self.ki > 0.0:
            z = self.integral
            z += (t - self.t_last) * f
            np.minimum(z, self.z_max, out=z)  # two ufuncs, not np.clip (its Python wrapper: docs/speed.md)
            np.maximum(z, -self.z_max, out=z)
        self.t_last = t
        return -(self.kp * f + self.ki * self.integral)


def regulator_gains(regulator: ForceRegulator, *extra: float) -> np.ndarray:
    """A regulator's gains as its compiled kernel reads them (:data:`controller.baselines.kernels.GAIN_KP` …):
    [k_p, k_i, z_max, *extra]."""
    return np.array([regulator.kp, regulator.ki, regulator.z_max, *extra], float)
