"""coopsim's scenarios as Gymnasium and PettingZoo environments (docs/envs.md).

    import gymnasium, coopsim.envs
    env = gymnasium.make("coopsim/PaperBar-v0")                          # every built-in: coopsim/<CamelName>-v0
    env = gymnasium.make("coopsim/Scenario-v0", scenario="my.toml")      # any scenario file
    env = gymnasium.make("coopsim.envs:coopsim/FourArmBox-v0")           # without the import (Gymnasium's module:id)
    penv = coopsim.envs.parallel_env("three_arm_plate")                  # PettingZoo: one agent per robot

Importing this module registers the ids (Gymnasium ≥ 1.0 has no plugin entry points: it imports the module named
before the ``:`` of an id instead). The layer above ``sim`` and ``experiments``: nothing below imports it.
"""

from __future__ import annotations

import os
import sys
from typing import Any

if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY") and "mujoco" not in sys.modules:
    os.environ["MUJOCO_GL"] = "egl"  # render_mode="rgb_array" headless, as `coopsim render` chooses (docs/envs.md)

import gymnasium  # noqa: E402  (after the renderer's backend is chosen: mujoco reads it when imported)

from coopsim.envs.options import EnvOptions, RewardWeights, make_options
from coopsim.envs.policy import PolicyController
from coopsim.scenario import SCENARIOS, Scenario

NAMESPACE = "coopsim"


def camel_name(name: str) -> str:
    """A scenario's name in CamelCase (``paper_bar`` → ``PaperBar``, ``ur5_panda_bar`` → ``Ur5PandaBar``)."""
    return "".join(part[:1].upper() + part[1:] for part in name.split("_"))


def env_id(name: str) -> str:
    """The Gymnasium id of a built-in scenario: ``coopsim/<CamelName>-v0``."""
    return f"{NAMESPACE}/{camel_name(name)}-v0"


ENV_IDS = {name: env_id(name) for name in SCENARIOS}
"""Built-in scenario name → its Gymnasium id; besides them ``coopsim/Scenario-v0`` takes ``scenario=``."""


def make_scenario_env(scenario: str | Scenario | None = None, **options: Any):
    """``coopsim/Scenario-v0``: the env of ``scenario`` (a TOML file, a built-in's name or a Scenario)."""
    from coopsim.envs.gym_env import CoopsimEnv
    from coopsim.errors import ConfigError

    if scenario is None:
        raise ConfigError("coopsim/Scenario-v0 needs scenario=: a scenario file (my.toml), a built-in's name or a "
                          f"Scenario; the built-ins also have their own ids: {', '.join(ENV_IDS.values())}")
    return CoopsimEnv(scenario, **options)


def parallel_env(scenario: str | Scenario = "paper_bar", **options: Any):
    """The PettingZoo ``ParallelEnv`` of ``scenario``, one agent per robot (:mod:`coopsim.envs.parallel`)."""
    from coopsim.envs.parallel import CoopsimParallelEnv

    return CoopsimParallelEnv(scenario, **options)


def _register() -> None:
    for name, id_ in ENV_IDS.items():
        if id_ not in gymnasium.registry:
            gymnasium.register(id=id_, entry_point="coopsim.envs.gym_env:CoopsimEnv", kwargs={"scenario": name})
    if f"{NAMESPACE}/Scenario-v0" not in gymnasium.registry:
        gymnasium.register(id=f"{NAMESPACE}/Scenario-v0", entry_point="coopsim.envs:make_scenario_env")


_register()

__all__ = ["ENV_IDS", "EnvOptions", "PolicyController", "RewardWeights", "camel_name", "env_id", "make_options",
           "make_scenario_env", "parallel_env"]
