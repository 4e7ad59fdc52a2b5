"""The Gymnasium environment of a scenario: one step is one control update of the whole team.

    env = gymnasium.make("coopsim/PaperBar-v0")                    # after `import coopsim.envs`
    env = gymnasium.make("coopsim.envs:coopsim/Scenario-v0", scenario="my.toml", control_hz=50.0)
    obs, info = env.reset(seed=3)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

Action: a ∈ [-1, 1]^(N×6), ``Box(-1, 1, (N, 6), float64)``; per robot u_i = [max_speed · a_i,0:3 ; max_force ·
a_i,3:6] = [ξ̇_d,i [m/s] ; f_d,i [N]] in the world frame (:class:`~coopsim.envs.options.EnvOptions`), held for one
control period. An entry outside [-1, 1] is clipped (``info["clipped"]`` counts them this step,
``info["clipped_total"]`` in the episode); a non-finite entry ends the episode (``terminated``, ``stop_reason``
``non_finite_action``). Observation: a ``Dict`` of the :data:`~coopsim.envs.episode.OBSERVATION_KEYS` (unbounded
``Box`` es, float64), or with ``observation="flat"`` one ``Box`` of them concatenated in that order. Reward:
:class:`~coopsim.envs.options.RewardWeights`. ``terminated`` at the goal (the run ``settled``) or an abnormal stop,
``truncated`` at the run's duration; ``info["stop_reason"]`` says which. ``reset(seed=...)`` draws the initial
condition (unless ``ic`` is given) and the run's seed — every imperfection's random draw — from ``np_random``:
the same seed gives the same episode, bit for bit. ``render_mode="rgb_array"``: MuJoCo's offscreen renderer.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from coopsim.envs.episode import OBSERVATION_KEYS, Episode
from coopsim.envs.options import EnvOptions, make_options
from coopsim.errors import ConfigError
from coopsim.scenario import Scenario, load_scenario

SEED_BOUND = 2**31 - 1
"""A run's seed is drawn in [0, SEED_BOUND)."""


def obtain_env_design(scenario: Scenario, preset: str | None = None) -> Any:
    """The design of ``scenario`` (``preset``: None, the scenario's), from the design cache that ``coopsim
    simulate`` uses (designed and stored there when missing; designed in memory when no cache can be written)."""
    from controller.pipeline import run_design
    from experiments.design import find_cached_design_dir, obtain_design

    config = scenario.design_config(preset)
    try:
        directory = find_cached_design_dir(config)
    except ConfigError:  # no writable design cache
        return run_design(config).to_design()
    return obtain_design(config, directory)[0]


def build_observation_spaces(obs: dict[str, np.ndarray]) -> spaces.Dict:
    """Unbounded float64 ``Box`` es of the shapes of ``obs`` (``t`` ≥ 0)."""
    return spaces.Dict({key: spaces.Box(0.0 if key == "t" else -np.inf, np.inf, obs[key].shape, np.float64)
                        for key in OBSERVATION_KEYS})


def flatten_observation(obs: dict[str, np.ndarray]) -> np.ndarray:
    """The flat form: the entries of :data:`OBSERVATION_KEYS` raveled and concatenated in that order."""
    return np.concatenate([obs[key].ravel() for key in OBSERVATION_KEYS])


class CoopsimEnv(gymnasium.Env):
    """A scenario (a built-in's name, a TOML file or a :class:`Scenario`) as a Gymnasium environment (see the module
    docstring); ``options``: :class:`~coopsim.envs.options.EnvOptions` keywords. A scenario that cannot be built,
    or a bad option, raises ConfigError here (at ``make``)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, scenario: str | Scenario = "paper_bar", render_mode: str | None = None,
                 **options: Any) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"render_mode must be None or 'rgb_array'; received {render_mode!r}")
        self.render_mode = render_mode
        self.scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.options: EnvOptions = make_options(**options)
        self.design = obtain_env_design(self.scenario, self.options.preset)
        self.n_ics = int(np.asarray(self.design.x0).shape[0])
        if self.options.ic is not None and self.options.ic >= self.n_ics:
            raise ConfigError(f"ic must be an initial condition of the design (0 … {self.n_ics - 1}); received "
                              f"{self.options.ic}")
        self.episode = self._start(self.options.ic or 0, self.scenario.run.seed)  # builds the run once: a bad one fails now
        self.metadata = {**self.metadata, "render_fps": min(self.options.control_hz, 60.0)}
        self._dict_space = build_observation_spaces(self.episode.obs)
        self.observation_space = self._dict_space if self.options.observation == "dict" else spaces.Box(
            -np.inf, np.inf, flatten_observation(self.episode.obs).shape, np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (self.scenario.n_robots, 6), np.float64)
        self._renderer = None

    def _start(self, ic: int, seed: int) -> Episode:
        return Episode(self.scenario, self.design, self.options, ic, seed)

    def _observe(self) -> dict[str, np.ndarray] | np.ndarray:
        obs = self.episode.obs
        return {key: obs[key].copy() for key in OBSERVATION_KEYS} if self.options.observation == "dict" \
            else flatten_observation(obs)

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[Any, dict]:
        """A new episode: the initial condition and the run's seed drawn from ``np_random`` (seeded by ``seed``).
        ``options``: {"ic": i} and/or {"seed": s} fix them for this episode."""
        super().reset(seed=seed)
        chosen = dict(options or {})
        unknown = sorted(set(chosen) - {"ic", "seed"})
        if unknown:
            raise ConfigError(f"reset options: unknown key(s) {unknown}; valid: ic, seed")
        ic = self.np_random.integers(self.n_ics) if self.options.ic is None else self.options.ic
        run_seed = self.np_random.integers(SEED_BOUND) if self.options.randomise else self.scenario.run.seed
        ic, run_seed = int(chosen.get("ic", ic)), int(chosen.get("seed", run_seed))
        self.episode.close()
        self.episode = self._start(ic, run_seed)
        return self._observe(), {**self.episode.describe(), "ic": ic, "seed": run_seed}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict]:
        report = self.episode.step(action)
        return self._observe(), report.reward, report.terminated, report.truncated, \
            {**report.info, "reward_terms": report.terms}

    def render(self) -> np.ndarray | None:
        """An RGB frame (height, width, 3) of the team now, a camera following its grip points (``rgb_array``)."""
        if self.render_mode is None:
            return None
        from coopsim.envs.frames import FrameRenderer

        if self._renderer is None:
            self._renderer = FrameRenderer(self.episode.run.plant.model, self.options.render_size)
        return self._renderer.draw(self.episode.run.data, self.episode.obs["x"][:, 3:6])

    def close(self) -> None:
        self.episode.close()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
