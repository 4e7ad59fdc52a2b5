"""The scenario: the one description of a team, its object, goal, design weights, impedance and platform gains, run
settings and imperfections, read by every layer (``controller`` designs from it, ``models`` builds its scene, ``sim``
runs it, ``experiments`` plan over it).

It sits between the layers that know no scenario (``controller``, ``models``) and those that run one (``sim``,
``experiments``), and imports no engine code of its own: a scenario is a description, not an engine part.
"""

from coopsim.scenario.impedance import IMPEDANCE_FIELDS, ImpedanceGains
from coopsim.scenario.imperfections import Imperfections, build_imperfections, list_imperfection_fields
from coopsim.scenario.run import RUN_KEYS, RunSettings
from coopsim.scenario.scenario import (
    ALIASES,
    DESIGN_FIELDS,
    SCENARIOS,
    GoalSpec,
    Scenario,
    apply_overrides,
    build_scenario,
    list_scenario_fields,
    load_scenario,
    locate_scenario_file,
    read_scenario_file,
)

__all__ = ["ALIASES", "DESIGN_FIELDS", "IMPEDANCE_FIELDS", "RUN_KEYS", "SCENARIOS", "GoalSpec", "ImpedanceGains",
           "Imperfections", "RunSettings", "Scenario", "apply_overrides", "build_imperfections", "build_scenario",
           "list_imperfection_fields", "list_scenario_fields", "load_scenario", "locate_scenario_file",
           "read_scenario_file"]
