"""A policy on the leaderboard: a hand-written stand-in for a learned one, wrapped as a team controller.

    coopsim simulate --controller examples/goal_policy.py:GoalPolicy
    coopsim bench --quick --controllers relaxed lqr examples/goal_policy.py:GoalPolicy

:class:`coopsim.envs.PolicyController` makes any policy — a callable from the env's observation to its action, or an
object with ``predict`` (Stable-Baselines3's convention) — a :class:`controller.team.TeamController`; a subclass that
builds its policy takes no arguments, so the registry can build it from ``file.py:Class``. This one reads the env's
Dict observation (docs/envs.md) and commands each grip point towards its goal, ξ̇_d,i = gain · (goal_i − ξ_i)
(saturated at max_speed), with no force: a trained policy would load its weights here instead.
"""

from __future__ import annotations

import numpy as np

from coopsim.envs import PolicyController


def goal_seeking_policy(obs: dict, gain: float = 0.4, max_speed: float = 0.5) -> np.ndarray:
    """The action a (N, 6) ∈ [-1, 1]: a_i = [gain · (goal_i − ξ_i) / max_speed ; 0] ([1/s], [m/s])."""
    xi = obs["x"][:, 3:6]
    a = np.zeros((xi.shape[0], 6))
    a[:, :3] = np.clip(gain * (obs["goal"] - xi) / max_speed, -1.0, 1.0)
    return a


class GoalPolicy(PolicyController):
    """:func:`goal_seeking_policy` at 100 Hz, as a team controller."""

    def __init__(self) -> None:
        super().__init__(goal_seeking_policy, name="goal_policy", control_hz=100.0, max_speed=0.5)
