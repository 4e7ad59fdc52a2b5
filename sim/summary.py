"""The summary of one run (``summary.json``): what it did, in plain numbers with units in the key names' docs.

Keys (SI units; forces [N], lengths [m], times [s]):

- ``scenario`` (the scenario's name), ``controller`` (the controller's name: a design gain's, a built-in's, a user
  class's), ``ic``, ``stop_reason``, ``stop_message`` (why, for an abnormal stop), ``failed`` (abnormal stop),
  ``settled`` (stopped at the goal). Summaries written before 2026-12-24 name these two ``scene`` and ``gain``:
  :func:`read_summary` reads them under today's names (:data:`RENAMED_KEYS`)
- ``sim_time``, ``wall_time``, ``real_time_factor`` (sim_time / wall_time of the loop), ``steps``, ``record_every``,
  ``ramp_time``, ``contacts`` (the run's options); summaries written before 2026-12 also hold ``compiled_kernels``
  (always true then: the key said nothing and is gone; readers ignore it)
- ``seed``: the run's random generator's seed; ``imperfections``: the names of the active ones (the
  ``[imperfections.*]`` tables', :attr:`coopsim.scenario.imperfections.Imperfections.active`); ``has_object``: the
  scene has an object (without one the force keys are null, the sensors reading only empty grips)
- ``peak_axial_force``, ``rms_axial_force``: |internal force along the formation's edges| from the wrist sensors,
  every 1 ms step, the largest over the edges (null for a run that took no step) (``..._per_edge``: one value per rigid edge, in the design's order)
- ``peak_axial_force_true``, ``rms_axial_force_true``: the same from the simulator's truth: the bar's axial spring
  (every step), or for a plate the grips' transmitted forces (recorded rows); null without an object
- ``peak_axial_force_after_5s``: from the recorded rows with t ≥ 5 s (null if the run is shorter)
  (forces: the component along each formation edge of the internal force, + = stretch, eqs. 6 and 8)
- ``max_formation_error``: max over edges and 1 ms steps of |‖ξ_i − ξ_j‖ − rest length|
- ``max_tracking_error``: max over recorded rows of |ξ_i − ξ_d,i|
- ``goal``: the grip points' goal (N, 3) [m] in the scene; ``final_goal_error``: per robot |ξ_i − goal_i| at the last
  recorded row; ``time_to_goal``: the first recorded time
  after which every robot stays within ``settle_tol`` of its goal (null if never); ``settle_tol`` [m] (the run's)
- ``clip_count`` (torque entries clipped), ``clip_steps`` (steps with a clipped torque)
- ``min_joint_margin_deg``: the arm joints' smallest distance to their range over the recorded rows; ``peak_torque_ratio``:
  max |τ| / limit per arm joint (list, robot-major)
- ``platform_travel``: straight distance [m] and yaw change [deg] of the platform from start to end (a team of
  several bases: base 0's, and ``per_base`` the same for every base)
- ``effort``: ∫ ‖τ‖² dt over the recorded rows [N²·m²·s]; ``controller_us_per_step``: the team controller's own
  compute_input time per physics step [µs] (null for a gain compiled into the impedance map)
- ``network`` (only for a run through a network, the scenario's ``[network]`` or a per-robot controller's perfect
  one; absent otherwise): ``links``; over all links the packets ``sent``, ``lost``, ``delivered``, ``stale``
  (overtaken by a newer one), ``loss_share`` (lost / sent), and of the beliefs the controllers used (``used``
  reads) their ``age_mean`` and ``age_max`` [s] (now − send time); ``worst_link`` the same for the link whose used
  beliefs were the oldest on average, with its ``sender`` and ``receiver`` (:func:`sim.network.summarize_traffic`)
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from coopsim.errors import ConfigError

if TYPE_CHECKING:  # annotations only: sim.record reads summaries back through this module (no import circle)
    from coopsim.scenario import RunSettings
    from sim.record.schema import RunRecord


RENAMED_KEYS = {"scene": "scenario", "gain": "controller"}
"""The keys summaries written before 2026-12-24 hold under another name: old name → today's."""


def normalise_summary(summary: Mapping[str, Any]) -> dict[str, Any]:
    """``summary`` with today's keys: an old key of :data:`RENAMED_KEYS` (``scene``, ``gain``) becomes its new name,
    in its place, unless the new name is already there (then both stay: a results table's row keeps its own columns,
    e.g. ``coopsim bench``'s ``scene`` beside ``scenario``). Every other key and every value as it is. Used for a
    summary.json, a runner's row ``{"name", **summary}`` and a results table's row read back."""
    return {RENAMED_KEYS[k] if k in RENAMED_KEYS and RENAMED_KEYS[k] not in summary else k: v
            for k, v in summary.items()}


def read_summary(source: str | Path | Mapping[str, Any]) -> dict[str, Any]:
    """A run's summary with today's keys (:func:`normalise_summary`): ``source`` is a ``summary.json`` path or the
    dict read from one. A file written before 2026-12-24 (``scene``, ``gain``) reads as one written today
    (``scenario``, ``controller``)."""
    if not isinstance(source, Mapping):
        path = Path(source)
        try:
            source = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise ConfigError(f"{path} is not a readable summary.json ({type(exc).__name__}: {exc})") from exc
        if not isinstance(source, Mapping):
            raise ConfigError(f"{path} is not a run's summary: expected a JSON object; received "
                              f"{type(source).__name__}")
    return normalise_summary(source)


@dataclass(frozen=True)
class RunFigures:
    """The figures of a run the loop measures at the full 1 kHz (the rest of the summary comes from the record):
    ``steps`` taken, ``wall_time`` of the loop [s], peak and RMS of the internal force along the edges from the
    sensors [N] (overall and ``_edges`` per edge) and from the truth (``_true``; NaN without one), the largest
    formation error [m], the torque clipping counts, and what the run was."""

    steps: int
    wall_time: float
    peak_axial: float
    rms_axial: float
    peak_axial_edges: list[float]
    rms_axial_edges: list[float]
    peak_axial_true: float
    rms_axial_true: float
    has_object: bool
    seed: int
    imperfections: tuple[str, ...]
    max_formation_error: float
    clip_count: int
    clip_steps: int
    controller_seconds: float | None = None
    """Wall time in the team controller's own compute_input [s] (None: a gain compiled into the impedance map)."""
    network: dict | None = None
    """The run's network in numbers (:func:`sim.network.summarize_traffic`); None: the run had no network."""


def _finite_or_none(v: float) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


def summarize(record: RunRecord, goal: np.ndarray, figures: RunFigures, *, scenario: str, controller: str,
              ic: int, settings: RunSettings, stop_reason: str, failed: bool, joint_range: np.ndarray,
              arm_qpos: np.ndarray, torque_limit: np.ndarray, stop_message: str = "",
              tau_columns: np.ndarray | None = None) -> dict[str, Any]:
    """The summary dict of a run (see the module docstring for the keys). ``tau_columns``: where each arm joint's
    torque lies in a row of ``record.tau`` flattened (arms of different joint counts: the record's rows are padded;
    :attr:`sim.impedance.ArmLayout.padded_columns`); None: every entry is a joint."""
    t = record.t
    sim_time = float(t[-1]) if t.size else 0.0
    wall = float(figures.wall_time)
    goal_err = np.linalg.norm(record.xi - goal, axis=-1) if t.size else np.zeros((0, goal.shape[0]))
    inside = np.all(goal_err <= settings.settle_tol, axis=1)
    time_to_goal = None
    if inside.size and inside[-1]:
        outside = np.flatnonzero(~inside)
        time_to_goal = float(t[outside[-1] + 1]) if outside.size else float(t[0])
    late = t >= 5.0
    q_arm = record.q[:, arm_qpos] if t.size else np.zeros((0, arm_qpos.size))
    margin = np.minimum(q_arm - joint_range[:, 0], joint_range[:, 1] - q_arm)
    tau = record.tau.reshape(t.size, int(np.prod(record.tau.shape[1:])))  # (0 rows: a controller failing at once)
    if tau_columns is not None:
        tau = tau[:, tau_columns]
    plat = record.platform
    has_object = bool(figures.has_object)
    return {
        "scenario": scenario,
        "controller": controller,
        "ic": int(ic),
        "stop_reason": stop_reason,
        "stop_message": stop_message,
        "failed": bool(failed),
        "settled": stop_reason == "settled",
        "sim_time": sim_time,
        "wall_time": wall,
        "real_time_factor": sim_time / wall if wall > 0 else None,
        "steps": int(figures.steps),
        "record_every": int(settings.record_every),
        "ramp_time": float(settings.ramp_time),
        "contacts": bool(settings.contacts),
        "seed": int(figures.seed),
        "imperfections": list(figures.imperfections),
        "has_object": has_object,
        # without an object there is no internal force: the sensors would only read the empty grips' noise floor
        "peak_axial_force": _finite_or_none(figures.peak_axial) if has_object else None,
        "rms_axial_force": _finite_or_none(figures.rms_axial) if has_object else None,
        "peak_axial_force_per_edge": figures.peak_axial_edges if has_object else None,
        "rms_axial_force_per_edge": figures.rms_axial_edges if has_object else None,
        "peak_axial_force_true": _finite_or_none(figures.peak_axial_true),
        "rms_axial_force_true": _finite_or_none(figures.rms_axial_true),
        "peak_axial_force_after_5s": float(np.abs(record.f_axial[late]).max()) if late.any() and has_object
        else None,
        "max_formation_error": _finite_or_none(figures.max_formation_error),  # (null: no step taken)
        "max_tracking_error": float(np.linalg.norm(record.xi - record.xi_d, axis=-1).max()) if t.size else None,
        "final_goal_error": goal_err[-1].tolist() if t.size else None,
        "goal": np.asarray(goal, float).tolist(),
        "time_to_goal": time_to_goal,
        "settle_tol": float(settings.settle_tol),
        "clip_count": int(figures.clip_count),
        "clip_steps": int(figures.clip_steps),
        "min_joint_margin_deg": float(np.degrees(margin.min())) if margin.size and np.isfinite(margin).any()
        else None,
        "peak_torque_ratio": (np.abs(tau).max(axis=0) / torque_limit.ravel()).tolist() if t.size else None,
        # ∫ ‖τ‖² dt over the recorded rows (trapezoid) [N²·m²·s]: the arms' effort
        "effort": float(np.trapezoid(np.sum(tau**2, axis=1), t)) if t.size > 1 else 0.0,
        "controller_us_per_step": None if figures.controller_seconds is None
        else 1e6 * figures.controller_seconds / max(int(figures.steps), 1),
        "platform_travel": _platform_travel(plat, t.size > 0),
    } | ({} if figures.network is None else {"network": figures.network})


def _platform_travel(plat: np.ndarray, ran: bool) -> dict:
    """The straight distance [m] and yaw change [deg] of each base from the first row to the last; ``plat`` (T, 3B)."""
    per_base = [{"distance": float(np.hypot(*(p[-1, :2] - p[0, :2]))) if ran else 0.0,
                 "yaw_deg": float(np.degrees(p[-1, 2] - p[0, 2])) if ran else 0.0}
                for p in np.split(np.asarray(plat), max(np.shape(plat)[1] // 3, 1), axis=1)]
    travel = dict(per_base[0])
    if len(per_base) > 1:
        travel["per_base"] = per_base
    return travel
