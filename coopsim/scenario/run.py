"""The run's settings: every knob of one run, the scenario's ``[run]`` table and a sweep's dotted ``run.*`` paths.

One frozen dataclass, validated here once: a run takes the scenario's settings, optionally with a few replaced for
that run (``run_simulation(..., duration=5.0)``), so that there is no second settings type to keep in step.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from coopsim.checks import check_flag, check_integer, check_number


@dataclass(frozen=True)
class RunSettings:
    """How one run goes (all SI).

    ``duration`` [s]: the run's bound. ``seed``: the run's random generator (every random draw of a run comes from
    it). ``platform_gain`` [1/s]: the platform law's P gain. ``record_every`` [steps]: a row every this many
    physics steps (and always the last); ``record`` False keeps only the first and the last row (benchmarks).
    ``stop_when_settled``: stop once every robot is within ``settle_tol`` [m] of its goal and slower than
    ``settle_speed`` [m/s]. ``max_tracking_error`` [m]: the bound on |ξ_i − ξ_d,i| that stops a run.
    ``ramp_time`` [s] > 0 blends u in smoothly (u · s(t/ramp), s a smoothstep); 0 (off) for the paper's experiment.
    ``contacts`` turns MuJoCo's collision detection on: the scenes' only possible contacts are of robot or bar geoms
    with the floor, which no normal run makes (runs are bit-identical either way), so it is off by default: detecting
    them is a large part of a physics step (docs/speed.md). The checks (and the settling test) run every 10 ms
    whatever ``record_every`` is.
    """

    duration: float = 60.0
    seed: int = 0
    platform_gain: float = 8.0
    record_every: int = 10
    record: bool = True
    stop_when_settled: bool = True
    settle_tol: float = 0.01
    settle_speed: float = 0.002
    max_tracking_error: float = 0.25
    ramp_time: float = 0.0
    contacts: bool = False

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        for name in ("duration", "platform_gain", "settle_tol", "settle_speed", "max_tracking_error"):
            set_(self, name, check_number(getattr(self, name), f"run.{name}", 0.0, strict=True))
        set_(self, "ramp_time", check_number(self.ramp_time, "run.ramp_time", 0.0))
        set_(self, "seed", check_integer(self.seed, "run.seed", 0))
        set_(self, "record_every", check_integer(self.record_every, "run.record_every [steps]", 1))
        for name in ("record", "stop_when_settled", "contacts"):
            set_(self, name, check_flag(getattr(self, name), f"run.{name}"))

    def replace(self, **changes) -> RunSettings:
        """These settings with ``changes`` (field names; None values are ignored), validated again."""
        return dataclasses.replace(self, **{k: v for k, v in changes.items() if v is not None})


RUN_KEYS = tuple(f.name for f in dataclasses.fields(RunSettings))
"""The keys of a scenario's ``[run]`` table."""
