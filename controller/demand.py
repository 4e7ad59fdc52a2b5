"""What a design asks of the hardware: the peaks along its nominal (linear-model) closed-loop trajectory, against
the limits (:mod:`controller.limits`), and the least time the goal needs under them.

Along x̃(t) = e^{A_cl t} (x_0 − x_e), A_cl = A − B K, sampled on a grid over ``horizon``, with u = −K x̃ and
u̇ = −K A_cl x̃ (:func:`controller.governor.build_limited_outputs`):

    base velocity       ċ_d = mean_i ξ̇_d,i (x, y) [m/s] and ψ̇_d = (h × ḣ)_z / |h|² [rad/s], h = Σ_i w_i ξ_d,i —
                        what the platform law follows (:mod:`sim.platform`); at t = 0 it is a step from rest
    base acceleration   their rates for t > 0 [m/s², rad/s²] (the step at t = 0 asks an unbounded one: see
                        ``start_velocity``)
    grip speed          max_i of |ξ̇_d,i| (commanded) and |ξ̇_i| [m/s]
    wrist force         max_i |K (ξ_d,i − ξ_i)| (eq. 7) [N]

The least time: the centroid's travel per axis over the base's velocity on that axis, the heading's turn over the
yaw velocity, each grip point's straight distance over the grip speed — the largest of these [s] (a lower bound:
no controller under these limits reaches the goal sooner).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from controller.governor import build_limited_outputs, evaluate_outputs
from controller.limits import BASE_AXES, Limits
from controller.model import DIM, STATE_PER_ROBOT, position_indices


@dataclass(frozen=True)
class DesignDemand:
    """The peaks of the module docstring: ``start_velocity`` (3,) the base velocity asked at t = 0 (a step from
    rest) and ``peak_base_velocity`` (3,) [m/s, m/s, rad/s], ``peak_base_acceleration`` (3,) for t > 0 [m/s², m/s²,
    rad/s²], ``peak_grip_speed`` [m/s], ``peak_wrist_force`` [N]."""

    start_velocity: tuple[float, float, float]
    peak_base_velocity: tuple[float, float, float]
    peak_base_acceleration: tuple[float, float, float]
    peak_grip_speed: float
    peak_wrist_force: float

    def find_exceeded(self, limits: Limits) -> list[str]:
        """One line per limit the design exceeds (empty: within every limit given)."""
        out = []
        for name, peak in (("base_velocity", self.peak_base_velocity),
                           ("base_acceleration", self.peak_base_acceleration)):
            lim = getattr(limits, name)
            if lim is not None:
                for axis, p, m in zip(BASE_AXES, peak, lim, strict=True):
                    if p > m:
                        out.append(f"limits.{name} ({axis}): the design asks {p:.3g}, the limit is {m:g}")
        for name, peak in (("grip_speed", self.peak_grip_speed), ("wrist_force", self.peak_wrist_force)):
            lim = getattr(limits, name)
            if lim is not None and peak > lim:
                out.append(f"limits.{name}: the design asks {peak:.3g}, the limit is {lim:g}")
        return out

    def describe(self) -> str:
        """Two lines, with units."""
        v, a, s = self.peak_base_velocity, self.peak_base_acceleration, self.start_velocity
        return (f"base velocity {v[0]:.3g}, {v[1]:.3g} m/s, {v[2]:.3g} rad/s (a step of {s[0]:.3g}, {s[1]:.3g} m/s, "
                f"{s[2]:.3g} rad/s at t = 0); acceleration after it {a[0]:.3g}, {a[1]:.3g} m/s², {a[2]:.3g} rad/s²\n"
                f"grip speed {self.peak_grip_speed:.3g} m/s; wrist force {self.peak_wrist_force:.3g} N")


def compute_design_demand(A: np.ndarray, B: np.ndarray, K: np.ndarray, x0: np.ndarray, x_e: np.ndarray,
                          heading_weights: np.ndarray, imp_K: np.ndarray, horizon: float,
                          samples: int = 2000) -> DesignDemand:
    """The :class:`DesignDemand` of gain ``K`` from ``x0`` to ``x_e`` (9N,) on the team model ``A``, ``B``, over
    ``horizon`` [s] on ``samples`` + 1 uniform instants; ``heading_weights`` (N, 2), ``imp_K`` (3, 3) [N/m]."""
    outputs = build_limited_outputs(A, B, K, heading_weights, imp_K)
    rows = outputs.stack()
    step = scipy.linalg.expm((A - B @ K) * (horizon / samples))
    dx = np.asarray(x0, float) - np.asarray(x_e, float)
    ys = np.empty((samples + 1, rows.shape[0]))
    for j in range(samples + 1):
        ys[j] = rows @ dx
        dx = step @ dx
    ys[:, 0:2] += outputs.h_pos @ x_e
    n = A.shape[0] // STATE_PER_ROBOT
    v = evaluate_outputs(ys, n, outputs.offsets)
    vel, acc = np.abs(v["base_velocity"]), np.abs(v["base_acceleration"][1:])
    return DesignDemand(start_velocity=tuple(float(x) for x in vel[0]),
                        peak_base_velocity=tuple(float(x) for x in vel.max(axis=0)),
                        peak_base_acceleration=tuple(float(x) for x in acc.max(axis=0)),
                        peak_grip_speed=float(max(v["cmd_speed"].max(), v["speed"].max())),
                        peak_wrist_force=float(v["wrist_force"].max()))


def compute_least_time(start: np.ndarray, goal: np.ndarray, heading_weights: np.ndarray, limits: Limits) -> float:
    """The least time [s] from the grip points ``start`` to ``goal`` (N, 3) [m] under ``limits`` (module
    docstring); 0 without a velocity limit."""
    p0, p1 = np.asarray(start, float), np.asarray(goal, float)
    w = np.asarray(heading_weights, float)
    times = [0.0]
    if limits.base_velocity is not None:
        travel = np.abs(p1.mean(axis=0) - p0.mean(axis=0))[:2]
        times += [float(travel[0] / limits.base_velocity[0]), float(travel[1] / limits.base_velocity[1])]

        def heading(p: np.ndarray) -> float:
            hx = float(np.sum(w[:, 0] * p[:, 0] - w[:, 1] * p[:, 1]))
            hy = float(np.sum(w[:, 0] * p[:, 1] + w[:, 1] * p[:, 0]))
            return math.atan2(hy, hx)

        turn = abs(math.remainder(heading(p1) - heading(p0), 2 * math.pi))
        times.append(turn / limits.base_velocity[2])
    if limits.grip_speed is not None:
        times.append(float(np.linalg.norm(p1 - p0, axis=1).max() / limits.grip_speed))
    return max(times)


def state_positions(x: np.ndarray, n: int) -> np.ndarray:
    """The grip points ξ_i (N, 3) [m] of a stacked state x (9N,)."""
    return np.asarray(x, float)[position_indices(n, DIM)].reshape(n, DIM)
