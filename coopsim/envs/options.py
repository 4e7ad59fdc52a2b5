"""The options of a coopsim environment (Gymnasium or PettingZoo), validated once: the control rate, the action's
scaling, the observation's form, the reward's weights, which design and initial condition, the run's settings.

    gymnasium.make("coopsim/PaperBar-v0", control_hz=100.0, max_speed=0.5, reward={"force": 1.0})
    coopsim.envs.parallel_env("three_arm_plate", hearing="formation", run={"duration": 20.0})

Every keyword of :func:`coopsim.envs.make_options` is a field of :class:`EnvOptions` (``reward`` a mapping of
:class:`RewardWeights` fields, ``run`` of :class:`coopsim.scenario.RunSettings` fields); an unknown one is a
ConfigError listing the valid ones, raised by ``make``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from coopsim.checks import check_flag, check_integer, check_number, freeze, read_table
from coopsim.errors import ConfigError
from coopsim.scenario import RUN_KEYS

OBSERVATIONS = ("dict", "flat")
"""The observation's forms: a ``Dict`` of named ``Box`` es, or one flat ``Box`` (the same numbers, in the Dict's key
order: :data:`coopsim.envs.episode.OBSERVATION_KEYS`)."""
HEARINGS = ("full", "formation", "local")
"""What a PettingZoo agent hears of the others (:func:`controller.structure.build_communication_graph`'s names; a
list of robot pairs is a graph of its own)."""


@dataclass(frozen=True)
class RewardWeights:
    """The reward of one env step (control period Δt [s]), r = Σ of the terms times their weight:

        progress · (e_before − e_after)               e = mean_i ‖ξ_i − goal_i‖ [m]          weight [1/m]
        − force · Δt · mean_e f_e²                    f_e the internal force along edge e [N]  [1/(N² s)]
        − formation · Δt · mean_e (ℓ_e − ℓ_e,0)²      ℓ_e edge e's length, ℓ_e,0 at t = 0 [m]  [1/(m² s)]
        − effort · Δt · mean a²                       a the action in [-1, 1]                  [1/s]
        + goal · [the run settled at the goal]                                                   [-]

    f_e and ℓ_e are those of the observation at the step's end (``f_edge``, from the wrist sensors as measured). A
    PettingZoo agent gets the team's reward plus its own ``own_effort`` term (− own_effort · Δt · mean a_i²).
    """

    progress: float = 10.0
    force: float = 0.1
    formation: float = 10.0
    effort: float = 0.0
    goal: float = 10.0
    own_effort: float = 0.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, check_number(getattr(self, f.name), f"reward.{f.name}"))


@dataclass(frozen=True)
class EnvOptions:
    """How a scenario is made an environment.

    ``control_hz`` [1/s]: env steps per simulated second, a divisor of the physics rate (1000 Hz: 1000, 500, 250,
    200, 100, …); one step holds the action for 1/control_hz s. ``max_speed`` [m/s], ``max_force`` [N]: the action
    a ∈ [-1, 1]^(N×6) is u_i = [max_speed · a_i,0:3 ; max_force · a_i,3:6] = [ξ̇_d,i ; f_d,i]. ``observation``: one of
    :data:`OBSERVATIONS`. ``reward``: :class:`RewardWeights`. ``preset``: the design preset (None: the scenario's;
    the env takes the design's goal, initial conditions and impedance, never its gains). ``ic``: the design's initial
    condition (None: drawn at each reset from its seed). ``randomise``: each reset draws the run's seed (every
    imperfection's random draw: the domain randomisation) from its own seed; False keeps the scenario's
    ``run.seed``. ``run``: RunSettings fields replaced for the env's runs (``duration``, ``stop_when_settled``, …;
    ``record`` is False unless set: the env keeps the per-step internal forces and the first and last row). ``hearing``
    (PettingZoo): what an agent hears of the others, one of :data:`HEARINGS` or a list of robot pairs.
    ``render_size``: (width, height) [pixels] of ``render()``.
    """

    control_hz: float = 100.0
    max_speed: float = 0.5
    max_force: float = 20.0
    observation: str = "dict"
    reward: RewardWeights = field(default_factory=RewardWeights)
    preset: str | None = None
    ic: int | None = None
    randomise: bool = True
    run: tuple = ()
    hearing: Any = "full"
    render_size: tuple = (480, 360)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "control_hz", check_number(self.control_hz, "control_hz [1/s]", 0.0, strict=True))
        set_(self, "max_speed", check_number(self.max_speed, "max_speed [m/s]", 0.0, strict=True))
        set_(self, "max_force", check_number(self.max_force, "max_force [N]", 0.0, strict=True))
        if self.observation not in OBSERVATIONS:
            raise ConfigError(f"observation must be one of {', '.join(OBSERVATIONS)}; received {self.observation!r}")
        if isinstance(self.reward, Mapping):
            set_(self, "reward", read_table(self.reward, RewardWeights, "reward"))
        elif not isinstance(self.reward, RewardWeights):
            raise ConfigError(f"reward must be a RewardWeights or a table of its weights "
                              f"({', '.join(f.name for f in dataclasses.fields(RewardWeights))}); received "
                              f"{self.reward!r}")
        if self.preset is not None and not (isinstance(self.preset, str) and self.preset):
            raise ConfigError(f"preset must be a design preset's name or None; received {self.preset!r}")
        if self.ic is not None:
            set_(self, "ic", check_integer(self.ic, "ic", 0))
        set_(self, "randomise", check_flag(self.randomise, "randomise"))
        run = dict(self.run)
        read_table(run, RUN_KEYS, "run", noun="run setting")
        set_(self, "run", tuple(sorted((k, freeze(v)) for k, v in run.items())))
        if isinstance(self.hearing, str):
            if self.hearing not in HEARINGS:
                raise ConfigError(f"hearing must be one of {', '.join(HEARINGS)} or a list of robot pairs (i, j); "
                                  f"received {self.hearing!r}")
        else:
            set_(self, "hearing", freeze(self.hearing))
        size = tuple(self.render_size) if isinstance(self.render_size, tuple | list) else ()
        if len(size) != 2 or any(isinstance(v, bool) or not isinstance(v, int) or v < 16 for v in size):
            raise ConfigError(f"render_size must be (width, height), two integers >= 16 [pixels]; received "
                              f"{self.render_size!r}")
        set_(self, "render_size", size)

    @property
    def run_settings(self) -> dict[str, Any]:
        """The RunSettings replaced for the env's runs (``record`` False unless given)."""
        return {"record": False, **dict(self.run)}


def make_options(**values: Any) -> EnvOptions:
    """:class:`EnvOptions` from keywords (``run`` and ``reward`` may be mappings); ConfigError naming an unknown
    keyword and listing the valid ones."""
    if isinstance(values.get("run"), Mapping):
        values["run"] = tuple(values["run"].items())
    return read_table(values, EnvOptions, "coopsim env", noun="option")
