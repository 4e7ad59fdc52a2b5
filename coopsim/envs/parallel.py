"""The PettingZoo ``ParallelEnv`` of a scenario: one agent per robot, all acting at each control update.

    env = coopsim.envs.parallel_env("three_arm_plate", hearing="formation")
    observations, infos = env.reset(seed=0)
    observations, rewards, terminations, truncations, infos = env.step(
        {agent: env.action_space(agent).sample() for agent in env.agents})

Agents ``robot_0`` … ``robot_{N-1}`` (the scenario's robots in order). Agent i's action is its own a_i ∈ [-1, 1]^6
(``Box(-1, 1, (6,))``: u_i = [max_speed · a_i,0:3 ; max_force · a_i,3:6], as the Gymnasium env's row i). Its
observation is one float64 ``Box``, concatenated in this order:

    own      x_i (9) [ξ_d ; ξ ; ξ̇] [m, m, m/s], wrench_i (6) [N, N·m], f_int,i (3) [N], goal_i (3) [m]
    heard    for each robot j it hears (ascending j): x_j (9), f_int,j (3)
    shared   f_edge of the edges it hears (both ends itself or heard, in the edges' order) [N], platform_pose (3),
             platform_velocity (3), t (1) [s]

What it hears (``hearing``): ``full`` every other robot (the default), ``formation`` its rigid-edge neighbours,
``local`` nobody, or an explicit list of robot pairs (:func:`controller.structure.build_communication_graph`: the
decentralised gain's graphs). Reward: every agent gets the team's reward (:class:`~coopsim.envs.options.
RewardWeights`) plus its own − own_effort · Δt · mean a_i². All agents end together (terminated at the goal or an
abnormal stop, truncated at the duration; ``infos[agent]["stop_reason"]``); the episode's info is the Gymnasium
env's, given to every agent.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from controller.structure import build_communication_graph
from coopsim.envs.gym_env import CoopsimEnv
from coopsim.errors import ConfigError, ShapeError
from coopsim.scenario import Scenario


def _check_agent_action(agent: str, action: Any) -> np.ndarray:
    """One agent's action as a float (6,) array; ShapeError naming the agent otherwise."""
    try:
        a = np.asarray(action, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"step: {agent}'s action must be a numeric (6,) array [ξ̇_d ; f_d] scaled to [-1, 1]; "
                         f"received {type(action).__name__}") from exc
    if a.shape != (6,):
        raise ShapeError(f"step: {agent}'s action must have shape (6,) = [ξ̇_d ; f_d] scaled to [-1, 1]; "
                         f"received {a.shape}")
    return a


class CoopsimParallelEnv(ParallelEnv):
    """See the module docstring; ``options``: :class:`~coopsim.envs.options.EnvOptions` keywords (``observation``
    is the agents' own form and cannot be given)."""

    metadata = {"name": "coopsim_v0", "render_modes": ["rgb_array"], "is_parallelizable": True, "render_fps": 30}

    def __init__(self, scenario: str | Scenario = "paper_bar", render_mode: str | None = None,
                 **options: Any) -> None:
        if "observation" in options:
            raise ConfigError("parallel_env: observation cannot be chosen (each agent's is a flat Box, see "
                              "coopsim.envs.parallel)")
        self.team_env = CoopsimEnv(scenario, render_mode=render_mode, **options)
        self.render_mode = render_mode
        env = self.team_env
        n = env.scenario.n_robots
        self.possible_agents = [f"robot_{i}" for i in range(n)]
        self.agents: list[str] = []
        links = build_communication_graph(env.options.hearing, n, env.episode.team.edges.tolist())
        self.heard = {i: sorted({b for a, b in links if a == i} | {a for a, b in links if b == i}) for i in range(n)}
        edges = env.episode.team.edges
        self.heard_edges = {i: [e for e, (a, b) in enumerate(edges.tolist())
                                if {a, b} <= {i, *self.heard[i]}] for i in range(n)}
        self._obs_spaces = {agent: spaces.Box(-np.inf, np.inf, self._observe(i).shape, np.float64)
                            for i, agent in enumerate(self.possible_agents)}
        self._act_spaces = {agent: spaces.Box(-1.0, 1.0, (6,), np.float64) for agent in self.possible_agents}
        self.metadata = {**self.metadata, "render_fps": env.metadata["render_fps"]}

    def observation_space(self, agent: str) -> spaces.Box:
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        return self._act_spaces[agent]

    def _observe(self, i: int) -> np.ndarray:
        o = self.team_env.episode.obs
        parts = [o["x"][i], o["wrench"][i], o["f_int"][i], o["goal"][i]]
        for j in self.heard[i]:
            parts += [o["x"][j], o["f_int"][j]]
        parts += [o["f_edge"][self.heard_edges[i]], o["platform_pose"], o["platform_velocity"], o["t"]]
        return np.concatenate([np.ravel(p) for p in parts])

    def _observe_all(self) -> dict[str, np.ndarray]:
        return {agent: self._observe(i) for i, agent in enumerate(self.possible_agents)}

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple[dict, dict]:
        """A new episode (see :meth:`coopsim.envs.gym_env.CoopsimEnv.reset`; of ``options``, ``ic`` and ``seed`` are
        read and other keys ignored: PettingZoo's API test passes keys of its own)."""
        chosen = {k: v for k, v in (options or {}).items() if k in ("ic", "seed")}
        _, info = self.team_env.reset(seed=seed, options=chosen)
        self.agents = list(self.possible_agents)
        return self._observe_all(), {agent: dict(info) for agent in self.agents}

    def step(self, actions: dict[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        """Every agent's action at once (a missing agent is a ShapeError naming it)."""
        missing = [agent for agent in self.agents if agent not in actions]
        if missing:
            raise ShapeError(f"step: no action for {', '.join(missing)}; expected one (6,) action per agent of "
                             f"{', '.join(self.agents)}")
        episode = self.team_env.episode
        stacked = np.stack([_check_agent_action(agent, actions[agent]) for agent in self.possible_agents])
        report = episode.step(stacked)
        w, dt = self.team_env.options.reward, episode.dt_control
        own = np.clip(stacked, -1.0, 1.0)
        observations = self._observe_all()
        info = {**report.info, "reward_terms": report.terms}
        rewards = {agent: report.reward - w.own_effort * dt * float(np.mean(own[i]**2))
                   for i, agent in enumerate(self.possible_agents)}
        terminations = {agent: report.terminated for agent in self.possible_agents}
        truncations = {agent: report.truncated for agent in self.possible_agents}
        infos = {agent: dict(info) for agent in self.possible_agents}
        if report.terminated or report.truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def render(self) -> np.ndarray | None:
        return self.team_env.render()

    def close(self) -> None:
        self.team_env.close()

    def state(self) -> np.ndarray:
        """The whole team's observation, flat (:func:`coopsim.envs.gym_env.flatten_observation`)."""
        from coopsim.envs.gym_env import flatten_observation

        return flatten_observation(self.team_env.episode.obs)
