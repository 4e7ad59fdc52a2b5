"""The summary of one run (``summary.json``): what it did, in plain numbers with units in the key names' docs.

Keys (SI units; forces [N], lengths [m], times [s]):

- ``scene``, ``gain``, ``ic``, ``stop_reason``, ``failed`` (abnormal stop), ``settled`` (stopped at the goal)
- ``sim_time``, ``wall_time``, ``real_time_factor`` (sim_time / wall_time of the loop), ``steps``, ``record_every``,
  ``ramp_time``, ``contacts`` (the run's options), ``compiled_kernels`` (the impedance step ran sim.kernels' numba
  kernels; False: the numpy path, equal to round-off ~1e-10)
- ``seed``: the run's random generator's seed; ``imperfections``: the names of the active ones (sim.imperfections); ``has_object``: the scene has an object (without one, the force keys
  hold what the sensors read on empty grips, near zero, and the ``_true`` keys are null)
- ``peak_axial_force``, ``rms_axial_force``: |internal force along the formation's edges| from the wrist sensors,
  every 1 ms step, the largest over the edges (``..._per_edge``: one value per rigid edge, in the design's order)
- ``peak_axial_force_true``, ``rms_axial_force_true``: the same from the simulator's truth: the bar's axial spring
  (every step), or for a plate the grips' transmitted forces (recorded rows); null without an object
- ``peak_axial_force_after_5s``: from the recorded rows with t ≥ 5 s (null if the run is shorter)
  (forces: the component along each formation edge of the internal force, + = stretch, eqs. 6 and 8)
- ``max_formation_error``: max over edges and 1 ms steps of |‖ξ_i − ξ_j‖ − rest length|
- ``max_tracking_error``: max over recorded rows of |ξ_i − ξ_d,i|
- ``final_goal_error``: per robot |ξ_i − goal_i| at the last recorded row; ``time_to_goal``: the first recorded time
  after which every robot stays within ``settle_tol`` of its goal (null if never)
- ``clip_count`` (torque entries clipped), ``clip_steps`` (steps with a clipped torque)
- ``min_joint_margin_deg``: the arm joints' smallest distance to their range over the recorded rows; ``peak_torque_ratio``:
  max |τ| / limit per arm joint (list, robot-major)
- ``platform_travel``: straight distance [m] and yaw change [deg] of the platform from start to end
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from sim.record import RunRecord


def _finite_or_none(v: float) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


def summarize(record: RunRecord, goal: np.ndarray, stats: dict[str, Any], config: Any, stop_reason: str,
              failed: bool, joint_range: np.ndarray, arm_qpos: np.ndarray, torque_limit: np.ndarray) -> dict[str, Any]:
    """The summary dict of a run (see the module docstring for the keys)."""
    t = record.t
    sim_time = float(t[-1]) if t.size else 0.0
    wall = float(stats["wall_time"])
    goal_err = np.linalg.norm(record.xi - goal, axis=-1) if t.size else np.zeros((0, goal.shape[0]))
    inside = np.all(goal_err <= config.settle_tol, axis=1)
    time_to_goal = None
    if inside.size and inside[-1]:
        outside = np.flatnonzero(~inside)
        time_to_goal = float(t[outside[-1] + 1]) if outside.size else float(t[0])
    late = t >= 5.0
    q_arm = record.q[:, arm_qpos] if t.size else np.zeros((0, arm_qpos.size))
    margin = np.minimum(q_arm - joint_range[:, 0], joint_range[:, 1] - q_arm)
    tau = record.tau.reshape(t.size, -1)
    plat = record.platform
    has_object = bool(stats.get("has_object", True))
    return {
        "scene": config.scene,
        "gain": config.gain,
        "ic": int(config.ic),
        "stop_reason": stop_reason,
        "failed": bool(failed),
        "settled": stop_reason == "settled",
        "sim_time": sim_time,
        "wall_time": wall,
        "real_time_factor": sim_time / wall if wall > 0 else None,
        "steps": int(stats["steps"]),
        "record_every": int(config.record_every),
        "ramp_time": float(config.ramp_time),
        "contacts": bool(config.contacts),
        "compiled_kernels": bool(stats["compiled_kernels"]),
        "seed": int(stats.get("seed", 0)),
        "imperfections": list(stats.get("imperfections") or []),
        "has_object": bool(stats.get("has_object", True)),
        # without an object there is no internal force: the sensors would only read the empty grips' noise floor
        "peak_axial_force": float(stats["peak_axial"]) if has_object else None,
        "rms_axial_force": float(stats["rms_axial"]) if has_object else None,
        "peak_axial_force_per_edge": stats.get("peak_axial_edges") if has_object else None,
        "rms_axial_force_per_edge": stats.get("rms_axial_edges") if has_object else None,
        "peak_axial_force_true": _finite_or_none(stats["peak_axial_true"]),
        "rms_axial_force_true": _finite_or_none(stats["rms_axial_true"]),
        "peak_axial_force_after_5s": float(np.abs(record.f_axial[late]).max()) if late.any() and has_object
        else None,
        "max_formation_error": float(stats["max_formation_error"]),
        "max_tracking_error": float(np.linalg.norm(record.xi - record.xi_d, axis=-1).max()) if t.size else None,
        "final_goal_error": goal_err[-1].tolist() if t.size else None,
        "time_to_goal": time_to_goal,
        "settle_tol": float(config.settle_tol),
        "clip_count": int(stats["clip_count"]),
        "clip_steps": int(stats["clip_steps"]),
        "min_joint_margin_deg": float(np.degrees(margin.min())) if margin.size and np.isfinite(margin).any()
        else None,
        "peak_torque_ratio": (np.abs(tau).max(axis=0) / torque_limit.ravel()).tolist() if t.size else None,
        "platform_travel": {
            "distance": float(np.hypot(*(plat[-1, :2] - plat[0, :2]))) if t.size else 0.0,
            "yaw_deg": float(np.degrees(plat[-1, 2] - plat[0, 2])) if t.size else 0.0,
        },
    }
