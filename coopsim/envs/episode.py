"""One episode of an environment: a run of the scenario (:func:`sim.loop.prepare_run`) stepped from outside, one
control update at a time, with the reward and the internal-force metrics of each step.

The run's team controller is a stand-in (:class:`_Agent`) that hands the loop's :class:`~controller.team.
TeamObservation` out and holds the last action; the loop pauses after the control stage of every control step
(:meth:`sim.loop._Run.iterate`), the action is written into the impedance layer's external input ``u_in`` and the
run resumes, so an env step is exactly a team controller's update (zero-order hold between updates, ξ_d integrated
at the physics rate, the same checks). The observation of an env step is the one the controller is given at the
step's last control update: at an abnormal stop between updates, that of the last update before it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from controller.team import TeamDescription, TeamObservation
from coopsim.envs import kernels
from coopsim.envs.options import EnvOptions
from coopsim.errors import ConfigError, ShapeError
from coopsim.scenario import Scenario
from sim.frame_map import fit_frame_map
from sim.loop import STOP_REASONS, SimResult, prepare_run

OBSERVATION_KEYS = ("x", "wrench", "f_int", "f_edge", "platform_pose", "platform_velocity", "goal", "t")
"""The observation's entries, in the flat form's order: the :class:`~controller.team.TeamObservation` fields x (N, 9)
[m, m, m/s], wrench (N, 6) [N, N·m], f_int (N, 3) [N], f_edge (E,) [N], platform_pose (3,) [m, m, rad],
platform_velocity (3,) [m/s, m/s, rad/s], then goal (N, 3) [m] and t (1,) [s]."""
ENV_STOP_REASONS = {"non_finite_action": True}
"""The env's own stop reason (→ abnormal) beside the loop's (:data:`sim.loop.STOP_REASONS`)."""


class _Agent:
    """The run's team controller: it keeps the loop's observation and returns the held action (the env writes
    the new one into the layer's ``u_in`` before the impedance stage reads it)."""

    def __init__(self, n_robots: int, rate_hz: float) -> None:
        self.name, self.rate_hz = "env", rate_hz
        self.held = np.zeros((n_robots, 6))
        self.obs: TeamObservation | None = None
        self.team: TeamDescription | None = None

    def reset(self, team: TeamDescription) -> None:
        self.team = team
        self.held[:] = 0.0

    def compute_input(self, obs: TeamObservation) -> np.ndarray:
        self.obs = obs
        return self.held


@dataclass(frozen=True)
class StepReport:
    """What one env step gives: the ``reward`` (its ``terms``, see :class:`~coopsim.envs.options.RewardWeights`),
    whether the episode ended (``terminated``: at the goal or an abnormal stop; ``truncated``: the run's duration)
    and the ``info`` dict (:meth:`Episode.describe`)."""

    reward: float
    terms: dict[str, float]
    terminated: bool
    truncated: bool
    info: dict[str, Any]


class Episode:
    """A run of ``scenario`` from ``design.x0[ic]`` with run seed ``seed``, paused at its first control update.

    :meth:`step` applies an action a (N, 6) ∈ [-1, 1] (clipped; u = scale · a) for one control period; the
    observation after it is :attr:`obs` (the :data:`OBSERVATION_KEYS` arrays: read-only views of the loop's
    buffers, valid until the next step). Once :attr:`done`,
    :attr:`result` is the run's :class:`sim.loop.SimResult` (its summary has the full-rate internal-force figures;
    None after a non-finite action, which ends the run without one)."""

    def __init__(self, scenario: Scenario, design: Any, options: EnvOptions, ic: int, seed: int) -> None:
        n = scenario.n_robots
        self.options, self.n, self.design = options, n, design
        self.agent = _Agent(n, options.control_hz)
        self.run = prepare_run(design, scenario, controller=self.agent, ic=ic, seed=seed, **options.run_settings)
        self.dt_control = self.run.period * self.run.dt
        self.scale = np.array([options.max_speed] * 3 + [options.max_force] * 3)  # (6,): per robot
        self._steps = self.run.iterate(None, pause=self.run.period)
        self.team = self.agent.team
        self.result: SimResult | None = None
        self.stop_reason, self.stop_message = "", ""
        self.clipped_total = 0
        self._force_sq, self._force_peak, self._count = 0.0, 0.0, 0
        self._t = np.zeros(1)
        self.loop_seconds = 0.0
        """Wall time spent inside the run's loop so far [s] (the rest of an env step is the env's own cost)."""
        self._goal = np.array(self.team.goal)
        self.obs: dict[str, np.ndarray] = {}
        self._advance()
        if self.done:
            raise ConfigError(f"scenario {scenario.name!r}: the run ended before its first control update "
                              f"({self.stop_reason}: {self.stop_message or 'its duration is shorter than one period'})")
        x, edges = self.obs["x"], np.ascontiguousarray(self.team.edges, np.int64)
        self.rest_length = np.linalg.norm(x[edges[:, 1], 3:6] - x[edges[:, 0], 3:6], axis=1)
        self.clipped = np.zeros((n, 6))
        self.measures = np.zeros(kernels.N_MEASURES)
        self._apply, self._measure = kernels.bind_kernels(
            self.clipped, self.scale, self.run.layer.u_in, self.agent.held, self.clipped, x, self._goal,
            self.obs["f_edge"], edges, self.rest_length, self.measures)
        self._edges = edges
        self._measure(x, self._goal, self.obs["f_edge"], edges, self.rest_length, self.clipped, self.measures)
        self.distance = float(self.measures[kernels.M_GOAL_DISTANCE])
        self._accumulate()

    @property
    def done(self) -> bool:
        return bool(self.stop_reason)

    @property
    def gains(self) -> dict[str, np.ndarray]:
        """The design's gains in the scene's (world) frame (what the loop gives a controller's ``from_design``)."""
        design = self.design
        fmap = fit_frame_map(np.asarray(design.x0)[0], self.team.home)
        return fmap.gains_to_sim(design.gains)

    def _advance(self) -> None:
        """Run to the next pause (or the end); :attr:`obs` then holds the controller's observation: read-only views
        of the loop's buffers, valid until the next step (an env copies what it hands out)."""
        t0 = time.perf_counter()
        try:
            next(self._steps)
        except StopIteration:
            self.result = self.run.result
            self.stop_reason, self.stop_message = self.result.stop_reason, self.result.stop_message
            if self.stop_reason == "interrupted":
                raise KeyboardInterrupt(self.stop_message) from None
        finally:
            self.loop_seconds += time.perf_counter() - t0
        obs = self.agent.obs
        if obs is None:  # the run stopped before the first update
            return
        self._t[0] = obs.t
        self.obs = {"x": obs.x, "wrench": obs.wrench, "f_int": obs.f_int, "f_edge": obs.f_edge,
                    "platform_pose": obs.platform_pose, "platform_velocity": obs.platform_velocity,
                    "goal": self._goal, "t": self._t}

    def check_action(self, action: Any) -> np.ndarray:
        """``action`` as a C-contiguous float (N, 6) array (a (6N,) one is reshaped); ShapeError otherwise."""
        try:
            a = np.ascontiguousarray(action, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ShapeError(f"action: expected a numeric array of shape ({self.n}, 6) = per robot [ξ̇_d ; f_d] "
                             f"scaled to [-1, 1]; received {type(action).__name__}") from exc
        if a.shape == (6 * self.n,):
            a = a.reshape(self.n, 6)
        if a.shape != (self.n, 6):
            raise ShapeError(f"action: expected shape ({self.n}, 6) = per robot [ξ̇_d ; f_d] scaled to [-1, 1]; "
                             f"received {a.shape}")
        return a

    def step(self, action: Any) -> StepReport:
        """One control period with ``action`` (see the class docstring)."""
        if self.done:
            raise ConfigError(f"step() after the episode ended ({self.stop_reason}): call reset() first")
        a = self.check_action(action)
        n_clipped = self._apply(a, self.scale, self.run.layer.u_in, self.agent.held, self.clipped)
        if n_clipped < 0:
            bad = np.argwhere(~np.isfinite(a))[0]
            self.stop_reason = "non_finite_action"
            self.stop_message = (f"the action has a non-finite entry (robot {bad[0]}, entry {bad[1]}: "
                                 f"{a[tuple(bad)]}) at t = {self._t[0]:.3f} s; the episode ends here")
            self._steps.close()
            return StepReport(0.0, {}, True, False, self.describe(0))
        self.clipped_total += n_clipped
        before = self.distance
        self._advance()
        m = self.measures
        self._measure(self.obs["x"], self._goal, self.obs["f_edge"], self._edges, self.rest_length, self.clipped, m)
        self.distance = float(m[kernels.M_GOAL_DISTANCE])
        self._accumulate()
        w, dt = self.options.reward, self.dt_control
        terms = {"progress": w.progress * (before - self.distance), "force": -w.force * dt * float(m[kernels.M_FORCE_SQ]),
                 "formation": -w.formation * dt * float(m[kernels.M_FORMATION_SQ]),
                 "effort": -w.effort * dt * float(m[kernels.M_ACTION_SQ]),
                 "goal": w.goal if self.stop_reason == "settled" else 0.0}
        reason = self.stop_reason
        return StepReport(terms["progress"] + terms["force"] + terms["formation"] + terms["effort"] + terms["goal"],
                          terms, bool(reason) and reason != "duration", reason == "duration", self.describe(n_clipped))

    def _accumulate(self) -> None:
        """The running mean square and peak of the edge forces over the episode's observations (the first
        included)."""
        m = self.measures
        self._count += 1
        self._force_sq += float(m[kernels.M_FORCE_SQ])
        self._force_peak = max(self._force_peak, float(m[kernels.M_FORCE_PEAK]))

    def describe(self, n_clipped: int = 0) -> dict[str, Any]:
        """The info dict of a step: the time ``t`` [s], ``goal_distance`` e [m], the internal force along each
        edge ``f_edge`` (E,) [N] (the observation's) and its running ``f_edge_rms`` and ``f_edge_peak`` over the
        episode's observations so far (at the control rate) [N], the simulator's truth along the bar ``f_axial_true`` [N] (the ``bar_axial`` spring;
        only in a scene with a bar), the largest edge length change ``formation_error`` [m], the action entries
        ``clipped`` this step and ``clipped_total``, the ``stop_reason`` ("" while running) and ``stop_message``;
        at the end, ``summary``: the run's summary (its peak and RMS internal force at the full 1 kHz)."""
        m = self.measures
        info = {"t": float(self._t[0]), "goal_distance": float(m[kernels.M_GOAL_DISTANCE]),
                "f_edge": np.array(self.obs["f_edge"]), "f_edge_rms": math.sqrt(self._force_sq / self._count),
                "f_edge_peak": self._force_peak, "formation_error": float(m[kernels.M_FORMATION_MAX]),
                "clipped": n_clipped, "clipped_total": self.clipped_total, "stop_reason": self.stop_reason,
                "stop_message": self.stop_message}
        axial_dof = self.run.plant.axial_dof
        if axial_dof >= 0:
            info["f_axial_true"] = -float(self.run.data.qfrc_passive[axial_dof])
        if self.result is not None:
            info["summary"] = self.result.summary
        return info

    def close(self) -> None:
        """Drop the run where it is (a new episode replaces it; no result is made)."""
        self._steps.close()

    @property
    def failed(self) -> bool:
        """Whether the episode ended abnormally."""
        return bool(self.stop_reason) and {**STOP_REASONS, **ENV_STOP_REASONS}[self.stop_reason]
