"""Any policy as a team controller, so that the testbed runs, records and ranks it beside the designed gains.

    controller = PolicyController(lambda obs: my_net(obs), control_hz=100.0)      # a callable obs → action
    controller = PolicyController(sb3_model)                                      # an object with predict(obs)
    run_simulation(design, scenario, controller=controller)

The policy is given the observation the env gives (the same keys, units and form: ``observation="dict"`` or
``"flat"``, :data:`coopsim.envs.episode.OBSERVATION_KEYS`) and returns the env's action a (N, 6) ∈ [-1, 1] (a (6N,)
array is reshaped); the controller clips it (counting the clipped entries in :attr:`PolicyController.clipped_total`)
and returns u_i = [max_speed · a_i,0:3 ; max_force · a_i,3:6] at ``control_hz``. An object with ``predict`` is
called as ``predict(obs, deterministic=True)`` and its first returned item is the action (Stable-Baselines3's
convention). A non-finite action stops the run as ``controller_error``, as any controller's non-finite u does.

From the command line, a file with a subclass that builds its policy (``coopsim simulate --controller
my_policy.py:MyPolicy``, ``coopsim bench --controllers relaxed my_policy.py:MyPolicy``)::

    class MyPolicy(PolicyController):
        def __init__(self):
            super().__init__(load_my_policy("weights.npz"), name="my_policy")
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np

from controller.team import TeamDescription, TeamObservation
from coopsim.envs.options import EnvOptions
from coopsim.errors import ConfigError


@runtime_checkable
class Predictor(Protocol):
    """A policy object with Stable-Baselines3's ``predict(obs, deterministic=True) -> (action, state)``."""

    def predict(self, observation: Any, deterministic: bool = True) -> Any: ...


def build_observation(obs: TeamObservation, goal: np.ndarray, form: str) -> dict[str, np.ndarray] | np.ndarray:
    """The env's observation (:data:`coopsim.envs.episode.OBSERVATION_KEYS`) from a controller's: copies, as a dict
    or flat (``form``)."""
    values = {"x": np.array(obs.x), "wrench": np.array(obs.wrench), "f_int": np.array(obs.f_int),
              "f_edge": np.array(obs.f_edge), "platform_pose": np.array(obs.platform_pose),
              "platform_velocity": np.array(obs.platform_velocity), "goal": np.array(goal), "t": np.array([obs.t])}
    if form == "dict":
        return values
    return np.concatenate([v.ravel() for v in values.values()])


class PolicyController:
    """A policy (a callable observation → action, or a :class:`Predictor`) as a
    :class:`controller.team.TeamController` (see the module docstring)."""

    def __init__(self, policy: Callable[[Any], Any] | Predictor, *, name: str = "policy", control_hz: float = 100.0,
                 max_speed: float = 0.5, max_force: float = 20.0, observation: str = "dict") -> None:
        if not isinstance(name, str) or not name:
            raise ConfigError(f"PolicyController: name must be a non-empty string; received {name!r}")
        if isinstance(policy, Predictor):
            self._act = lambda obs: policy.predict(obs, deterministic=True)[0]
        elif callable(policy):
            self._act = policy
        else:
            raise ConfigError(f"PolicyController: the policy must be a callable observation -> action or have "
                              f"predict(obs, deterministic=True); received {type(policy).__name__}")
        options = EnvOptions(control_hz=control_hz, max_speed=max_speed, max_force=max_force,
                             observation=observation)
        self.name, self.rate_hz, self.observation = name, options.control_hz, options.observation
        self.scale = np.repeat([[options.max_speed, options.max_force]], 3, axis=1)
        self.clipped_total = 0
        self._goal: np.ndarray | None = None
        self.n = 0

    def reset(self, team: TeamDescription) -> None:
        self._goal = np.array(team.goal)
        self.n = team.n_robots
        self.clipped_total = 0

    def compute_input(self, obs: TeamObservation) -> np.ndarray:
        if self._goal is None:
            raise ConfigError(f"controller {self.name!r}: reset(team) must come before compute_input")
        a = np.asarray(self._act(build_observation(obs, self._goal, self.observation)), dtype=float)
        if a.shape == (6 * self.n,):
            a = a.reshape(self.n, 6)
        clipped = np.clip(a, -1.0, 1.0)  # NaN stays NaN: the loop stops the run on it, naming the controller
        self.clipped_total += int(np.count_nonzero((clipped != a) & np.isfinite(a)))
        return clipped * self.scale
