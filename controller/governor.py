"""A scalar governor for any linear gain: the gain's own closed loop, slowed in time only as much as the limits ask
(the scalar reference governor's scheme — Garone, Di Cairano & Kolmanovsky, "Reference and command governors for
systems with constraints: a survey on theory and applications", Automatica 75, 2017, §3 — applied to the closed
loop's time scale, as Hollerbach's time scaling of a trajectory, IEEE SMC 14(6), 1984, applies it to a path).

The designed loop ẋ̃ = A_cl x̃ (A_cl = A − B K, x̃ = x − x_e) run s times slower, x̃(t) = D_s x̃_nom(s t) with
D_s = diag(1 on ξ_d and ξ, s on ξ̇), is again a state feedback of the paper's model, exactly:

    A − B K_s = s D_s A_cl D_s⁻¹,   K_s = K_0 + s K_1 + s² K_2   (K_0 + K_1 + K_2 = K)

(:func:`build_time_scaled_gains`; every term is in the range of B because each robot's ξ_d and ξ̇ are actuated).
So the team takes the designed path — its formation, its rigidity — at a slower pace: velocities s times, the
accelerations s² times the design's, positions and quasi-static forces unchanged. At each update (period Δ) the
governor picks

    s_k = max { s ∈ [s_{k−1}, min(1, s_{k−1} + ρ Δ)] : the predicted response at s, from the current state x_k,
                keeps every limited output within (1 − margin) × its limit at every predicted instant }

by bisection, the prediction being the nominal loop's from the nominal-equivalent state D_s⁻¹ x̃_k (one table of
e^{A_cl t_j}, so a candidate costs a few vector operations). s is non-decreasing and reaches 1 once the rest of the
designed motion fits the limits at full speed; when even s_{k−1} is predicted to break a limit (a disturbance, the
model's error), s is held, never lowered. ρ (``governor_scale_rate``) bounds the rise of s. s starts at
:data:`MIN_SCALE` (below it, D_s⁻¹ turns the sensors' velocity noise into a large nominal velocity).

When s changes, the slowed path at the new s has velocities s_k / s_{k−1} times the present ones (x̃ = D_s z):
for one period the input adds c M ξ̇_i to each robot's force, c = ln(s_k / s_{k−1}) / Δ (u = −c K_r x̃,
:func:`build_rescaling_gain`), which grows them by that ratio; the prediction takes the velocities as rescaled. It
feeds every velocity back positively, a disturbance's too, for that period (capping its rate by the arms' damping
was measured: it keeps s small longer at the start, where the slowed arms are softest, and the Monte Carlo's share
ending normally fell from 75 to 18 %: docs/limits.md).
Without it the team leaves the path at each change (measured on the paper_bar linear model, base 0.3 m/s: 11.9 mm
formation error; with it 0.45 mm, the ungoverned design's own being 0.35 mm).

Why not the survey's reference shift r(κ) = x_0 + κ (x_goal − x_0): measured on the paper_bar design's linear model
(base 0.3 m/s, 1 m/s², grips 0.5 m/s), shifting the goal along a line or along the formation's rigid motion made
the relaxed gain leave its formation by 56 and 77 mm (ungoverned: 0.35 mm) — the gain keeps the formation only for
the error directions it was designed for, and a shifted goal gives it others. Time scaling keeps its direction.

What is limited (:mod:`controller.limits`): the base's velocity and acceleration per axis — the desired formation's
centroid ċ_d = mean_i ξ̇_d,i and heading rate ψ̇_d = (h × ḣ)_z / |h|², h = Σ w_i ξ_d,i, and their rates — the grip
points' commanded and actual speeds |ξ̇_d,i|, |ξ̇_i|, the quasi-static wrist force |K (ξ_d,i − ξ_i)| (eq. 7), and
optionally the formation (its edge lengths' departure). The step of u at an update, −(Δs K_1 + Δs² K_2) x̃, is a
step of the base's velocity command: it is limited to the base's acceleration times Δ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from controller.limits import Limits
from controller.model import DIM, INPUT_PER_ROBOT, STATE_PER_ROBOT, position_indices
from coopsim.checks import check_number, check_shape
from coopsim.errors import ConfigError

#: candidate time scales evaluated at once per round (two rounds per update)
CANDIDATES = 8
#: the smallest time scale s the governor runs at (from its first update on)
MIN_SCALE = 0.01
#: predicted instants besides t = 0, spaced geometrically from one update period to the horizon
PREDICTION_SAMPLES = 30


@dataclass(frozen=True, eq=False)
class LimitedOutputs:
    """The rows of what is limited, as linear maps of the state deviation x̃ = x − r (each (rows, 9N)):

    ``h_pos`` (2, 9N) the heading vector's x̃ part, h = h_pos (x̃ + r); ``c_vel``, ``h_vel`` (2, 9N) ċ_d and ḣ
    from u = −K x̃; ``c_acc``, ``h_acc`` from u̇ = −K A_cl x̃; ``cmd_vel``, ``vel``, ``force`` (3N, 9N) ξ̇_d,i,
    ξ̇_i and K (ξ_d,i − ξ_i).
    """

    h_pos: np.ndarray
    c_vel: np.ndarray
    h_vel: np.ndarray
    c_acc: np.ndarray
    h_acc: np.ndarray
    cmd_vel: np.ndarray
    vel: np.ndarray
    force: np.ndarray

    def stack(self, force: bool = True) -> np.ndarray:
        """(10 + 9N, 9N) every row, in the field order (``force`` False: without the force rows, 10 + 6N)."""
        return np.concatenate([self.h_pos, self.c_vel, self.h_vel, self.c_acc, self.h_acc, self.cmd_vel, self.vel,
                               *((self.force,) if force else ())])


def build_limited_outputs(A: np.ndarray, B: np.ndarray, K: np.ndarray, heading_weights: np.ndarray,
                          imp_K: np.ndarray) -> LimitedOutputs:
    """The :class:`LimitedOutputs` of the closed loop A − B K of a team with ``heading_weights`` (N, 2) (complex w_i
    = (Re, Im), :func:`sim.platform.compute_heading_weights`) and impedance stiffness ``imp_K`` (3, 3) [N/m]."""
    nx = A.shape[0]
    n = nx // STATE_PER_ROBOT
    K = check_shape(K, (INPUT_PER_ROBOT * n, nx), "governor: gain K")
    w = check_shape(heading_weights, (n, 2), "governor: heading weights")
    A_cl = A - B @ K
    # ξ̇_d,i from u, and the position ξ_d,i from the state
    vel_of_u = np.zeros((DIM * n, INPUT_PER_ROBOT * n))
    pos = np.zeros((DIM * n, nx))
    xi = np.zeros((DIM * n, nx))
    xi_dot = np.zeros((DIM * n, nx))
    for i in range(n):
        for k in range(DIM):
            vel_of_u[DIM * i + k, INPUT_PER_ROBOT * i + k] = 1.0
            pos[DIM * i + k, STATE_PER_ROBOT * i + k] = 1.0
            xi[DIM * i + k, STATE_PER_ROBOT * i + DIM + k] = 1.0
            xi_dot[DIM * i + k, STATE_PER_ROBOT * i + 2 * DIM + k] = 1.0
    centroid = np.zeros((2, DIM * n))
    heading = np.zeros((2, DIM * n))  # h = Σ w_i (x_i + i y_i), complex product
    for i in range(n):
        centroid[0, DIM * i], centroid[1, DIM * i + 1] = 1.0 / n, 1.0 / n
        wr, wi = w[i]
        heading[0, DIM * i], heading[0, DIM * i + 1] = wr, -wi
        heading[1, DIM * i], heading[1, DIM * i + 1] = wi, wr
    cmd_vel = vel_of_u @ (-K)
    cmd_acc = vel_of_u @ (-K @ A_cl)
    force = np.kron(np.eye(n), imp_K) @ (pos - xi)
    return LimitedOutputs(h_pos=heading @ pos, c_vel=centroid @ cmd_vel, h_vel=heading @ cmd_vel,
                          c_acc=centroid @ cmd_acc, h_acc=heading @ cmd_acc, cmd_vel=cmd_vel, vel=xi_dot,
                          force=force)


def evaluate_outputs(y: np.ndarray, n: int) -> dict[str, np.ndarray]:
    """The limited quantities from stacked output values ``y`` (..., 10 + 9N) (:meth:`LimitedOutputs.stack`, with the
    heading's position part absolute): base velocity and acceleration (..., 3) [m/s, m/s, rad/s; /s], the grip
    points' commanded and actual speeds and, if ``y`` has the force rows, the wrist forces (..., N) [m/s, N]."""
    h, cv, hv, ca, ha = y[..., 0:2], y[..., 2:4], y[..., 4:6], y[..., 6:8], y[..., 8:10]
    h2 = h[..., 0] ** 2 + h[..., 1] ** 2
    cross_v = h[..., 0] * hv[..., 1] - h[..., 1] * hv[..., 0]
    dot_v = h[..., 0] * hv[..., 0] + h[..., 1] * hv[..., 1]
    cross_a = h[..., 0] * ha[..., 1] - h[..., 1] * ha[..., 0]
    yaw_rate = cross_v / h2
    yaw_acc = cross_a / h2 - 2.0 * cross_v * dot_v / (h2 * h2)
    rest = y[..., 10:].reshape(*y.shape[:-1], -1, n, DIM)  # commanded velocity, velocity (and force) per robot
    speeds = np.sqrt(np.sum(rest * rest, axis=-1))
    out = {"base_velocity": np.concatenate([cv, yaw_rate[..., None]], axis=-1),
           "base_acceleration": np.concatenate([ca, yaw_acc[..., None]], axis=-1),
           "cmd_speed": speeds[..., 0, :], "speed": speeds[..., 1, :]}
    if speeds.shape[-2] > 2:
        out["wrist_force"] = speeds[..., 2, :]
    return out


def check_within(values: dict[str, np.ndarray], limits: Limits, scale: float = 1.0) -> np.ndarray:
    """Per leading index of ``values`` (:func:`evaluate_outputs` of (C, T, rows)): whether every limited quantity is
    within ``scale`` × its limit at every instant — a (C,) bool array."""
    ok = np.ones(values["base_velocity"].shape[0], bool)
    for name in ("base_velocity", "base_acceleration"):
        lim = getattr(limits, name)
        if lim is not None:
            ok &= np.all(np.abs(values[name]) <= scale * np.asarray(lim), axis=(1, 2))
    if limits.grip_speed is not None:
        bound = scale * limits.grip_speed
        ok &= np.all(values["cmd_speed"] <= bound, axis=(1, 2)) & np.all(values["speed"] <= bound, axis=(1, 2))
    if limits.wrist_force is not None:
        ok &= np.all(values["wrist_force"] <= scale * limits.wrist_force, axis=(1, 2))
    return ok


def build_time_scaled_gains(A: np.ndarray, B: np.ndarray, K: np.ndarray) -> np.ndarray:
    """(3, 6N, 9N) K_0, K_1, K_2 with A − B (K_0 + s K_1 + s² K_2) = s D_s A_cl D_s⁻¹ for every s > 0 (module
    docstring); K_0 + K_1 + K_2 = K. Raises ConfigError if a coefficient is not in the range of B (to 1e-9)."""
    nx = A.shape[0]
    n = nx // STATE_PER_ROBOT
    A_cl = A - B @ K
    v = position_indices(n, 2 * DIM)
    p = np.setdiff1d(np.arange(nx), v)
    T = np.zeros((3, nx, nx))
    T[0][np.ix_(p, v)] = A_cl[np.ix_(p, v)]
    T[1][np.ix_(p, p)] = A_cl[np.ix_(p, p)]
    T[1][np.ix_(v, v)] = A_cl[np.ix_(v, v)]
    T[2][np.ix_(v, p)] = A_cl[np.ix_(v, p)]
    targets = (A - T[0], -T[1], -T[2])
    B_pinv = np.linalg.pinv(B)
    gains = np.stack([B_pinv @ t for t in targets])
    for j, (t, Kj) in enumerate(zip(targets, gains, strict=True)):
        residual = float(np.abs(B @ Kj - t).max())
        if residual > 1e-9 * max(1.0, float(np.abs(t).max())):
            raise ConfigError(f"governor: the time-scaled gain's term K_{j} is not realisable through B (residual "
                              f"{residual:.3g}); the team model is not the paper's (controller.model)")
    return gains


def build_rescaling_gain(B: np.ndarray) -> np.ndarray:
    """K_r (6N × 9N) with −B K_r = V, V the selector of every ξ̇_i: u = −c K_r x̃ adds c ξ̇_i to each robot's
    acceleration (f_d,i = c M ξ̇_i; u's ξ̇_d part zero), so that c = ln(s_k / s_{k−1}) / Δ held for one period
    rescales the velocities by s_k / s_{k−1}, as the slowed path at the new s has them (module docstring)."""
    nx = B.shape[0]
    V = np.zeros((nx, nx))
    v = position_indices(nx // STATE_PER_ROBOT, 2 * DIM)
    V[v, v] = 1.0
    K_r = -np.linalg.pinv(B) @ V
    residual = float(np.abs(-B @ K_r - V).max())
    if residual > 1e-9:
        raise ConfigError(f"governor: the velocities are not actuated through B (residual {residual:.3g}); the team "
                          "model is not the paper's (controller.model)")
    return K_r


class TimeScalingGovernor:
    """The scalar governor of the module docstring for the gain ``K`` on the team model ``A``, ``B`` (the gain's
    frame) toward the goal ``x_e`` (9N,), with the team's ``heading_weights`` (N, 2) and impedance stiffness
    ``imp_K`` [N/m], within ``limits``, updated every ``period`` [s]. :meth:`update` returns s (non-decreasing,
    reaching 1); :attr:`gains` (3, 6N, 9N) are K_0, K_1, K_2 of u = −(K_0 + s K_1 + s² K_2)(x − x_e)."""

    def __init__(self, A: np.ndarray, B: np.ndarray, K: np.ndarray, x_e: np.ndarray, limits: Limits,
                 heading_weights: np.ndarray, imp_K: np.ndarray, period: float, edges=None,
                 formation_tolerance: float | None = None) -> None:
        if not isinstance(limits, Limits) or not limits.any:
            raise ConfigError("governor: needs a controller.limits.Limits with at least one limit given")
        self.period = check_number(period, "governor: period [s]", 0.0, strict=True)
        self.limits = limits
        self.edges = np.zeros((0, 2), int) if edges is None else np.asarray(edges, int).reshape(-1, 2)
        self.formation_tolerance = formation_tolerance
        nx = A.shape[0]
        self.n = n = nx // STATE_PER_ROBOT
        self.x_e = check_shape(x_e, (nx,), "governor: goal x_e")
        self.gains = build_time_scaled_gains(A, B, K)
        self.rescaling_gain = build_rescaling_gain(B)
        outputs = build_limited_outputs(A, B, K, heading_weights, imp_K)
        with_force = limits.wrist_force is not None
        rows = outputs.stack(force=with_force)
        self._n_limited = rows.shape[0]
        if formation_tolerance is not None:  # the grip points ξ_i, for the formation's edge lengths
            rows = np.concatenate([rows, np.eye(nx)[position_indices(n, DIM)]])
        goal_points = self.x_e[position_indices(n, DIM)].reshape(n, DIM)
        self._lengths = np.linalg.norm(goal_points[self.edges[:, 0]] - goal_points[self.edges[:, 1]], axis=1)
        self._now_error = 0.0
        A_cl = A - B @ K
        horizon = limits.governor_horizon
        times = np.concatenate([[0.0], np.geomspace(min(self.period, horizon), horizon, PREDICTION_SAMPLES)])
        self.times = times
        M = np.einsum("ra,tab->trb", rows, np.stack([scipy.linalg.expm(A_cl * t) for t in times]))
        v = position_indices(n, 2 * DIM)
        p = np.setdiff1d(np.arange(nx), v)
        self._M_p = np.ascontiguousarray(M[:, :, p].reshape(-1, len(p)))
        self._M_v = np.ascontiguousarray(M[:, :, v].reshape(-1, len(v)))
        self._p, self._v = p, v
        # the time-scaled loop's outputs: velocities s ×, accelerations s² × the nominal's, positions and forces as
        # they are (one exponent per row, repeated for every predicted instant)
        exponent = np.concatenate([[0, 0], [1] * 4, [2] * 4, [1] * (6 * n), [0] * (3 * n * with_force),
                                   [0] * (rows.shape[0] - self._n_limited)])
        exponent = np.tile(exponent, len(times))
        self._m0, self._m1, self._m2 = ((exponent == j).astype(float) for j in range(3))
        offset = np.zeros(rows.shape[0])
        offset[0:2] = outputs.h_pos @ self.x_e
        offset[self._n_limited:] = goal_points.ravel() if formation_tolerance is not None else 0.0
        self._offset = np.tile(offset, len(times))
        self._fractions = np.arange(1, CANDIDATES + 1) / CANDIDATES
        self._shape = (len(times), rows.shape[0])
        rate_rows = np.concatenate([outputs.c_vel, outputs.h_vel]) @ np.linalg.pinv(-K)  # (4, 6N): of u
        self._jump = np.ascontiguousarray(np.stack([rate_rows @ g for g in self.gains[1:]]))  # (2, 4, 9N)
        self._h_pos = outputs.h_pos
        self._scale = 1.0 - limits.governor_margin
        self.reset()

    def reset(self) -> None:
        """s = 0: the team at rest, waiting for the first update."""
        self.s = 0.0
        self.updates = 0
        self.held = 0
        """Updates at which even the last s was predicted to break a limit (s held)."""

    def _feasible(self, y_p: np.ndarray, y_v: np.ndarray, s: np.ndarray, jumps: np.ndarray,
                  h_now: np.ndarray) -> np.ndarray:
        """(C,) whether each candidate time scale of ``s`` (C,) keeps every limit (module docstring)."""
        c = s[:, None]
        # the velocities as the rescaling will leave them: s × the nominal-equivalent velocity at the last s
        y = ((self._m0 + c * self._m1 + (c * c) * self._m2) * (y_p + y_v / max(self.s, MIN_SCALE))
             + self._offset).reshape(
            len(s), *self._shape)
        ok = check_within(evaluate_outputs(y[:, :, : self._n_limited], self.n), self.limits, self._scale)
        if self.formation_tolerance is not None and len(self.edges):
            pts = y[:, :, self._n_limited :].reshape(len(s), -1, self.n, DIM)
            lengths = np.linalg.norm(pts[:, :, self.edges[:, 0]] - pts[:, :, self.edges[:, 1]], axis=-1)
            ok &= np.abs(lengths - self._lengths).max(axis=(1, 2)) <= self.formation_tolerance + self._now_error
        acc = self.limits.base_acceleration
        if acc is not None:
            jump = (s - self.s)[:, None] * jumps[0] + (s * s - self.s * self.s)[:, None] * jumps[1]  # Δċ_d, Δḣ
            yaw = (h_now[0] * jump[:, 3] - h_now[1] * jump[:, 2]) / float(h_now @ h_now)
            bound = self._scale * self.period
            ok &= (np.abs(jump[:, 0]) <= bound * acc[0]) & (np.abs(jump[:, 1]) <= bound * acc[1]) & \
                (np.abs(yaw) <= bound * acc[2])
        return ok

    def update(self, x: np.ndarray) -> float:
        """s for the state ``x`` (9N,) (module docstring); s = 1 stays 1 without further work. Two rounds of
        :data:`CANDIDATES` candidates each, evaluated at once: s resolved to 1/CANDIDATES² of the step it may take."""
        self.updates += 1
        if self.s >= 1.0:
            return self.s
        dx = x - self.x_e
        y_p, y_v = self._M_p @ dx[self._p], self._M_v @ dx[self._v]
        jumps = self._jump @ dx
        h_now = self._h_pos @ x
        if self.formation_tolerance is not None and len(self.edges):
            pts = x[position_indices(self.n, DIM)].reshape(self.n, DIM)
            now = np.linalg.norm(pts[self.edges[:, 0]] - pts[self.edges[:, 1]], axis=1)
            self._now_error = float(np.abs(now - self._lengths).max())  # a departure the governor did not make
        lo = max(self.s, MIN_SCALE)  # the floor: below it the slowed loop's velocities (v / s) would be noise
        top = min(1.0, lo + self.limits.governor_scale_rate * self.period)
        if self.s >= MIN_SCALE and not self._feasible(y_p, y_v, np.array([lo]), jumps, h_now)[0]:
            self.held += 1
            return self.s
        for _ in range(2):
            cands = lo + (top - lo) * self._fractions
            ok = self._feasible(y_p, y_v, cands, jumps, h_now)
            good = int(np.argmin(ok)) if not ok.all() else len(ok)  # the candidates below the first refused one
            if good == len(ok):
                lo = float(cands[-1])
                break
            if good:
                lo = float(cands[good - 1])
            top = float(cands[good])
        self.s = lo
        return self.s


#: the smallest formation tolerance the governor takes from the ungoverned design's own peak [m] (the physics' own
#: formation error of an ungoverned run is of this order: docs/limits.md)
FORMATION_FLOOR = 2e-3


def compute_nominal_formation_error(A: np.ndarray, B: np.ndarray, K: np.ndarray, x0: np.ndarray, x_e: np.ndarray,
                                    edges: np.ndarray, horizon: float, samples: int = 400) -> float:
    """The largest |‖ξ_i − ξ_j‖ − ‖ξ_i − ξ_j‖_goal| over the edges along the ungoverned linear closed loop from
    ``x0`` to ``x_e``, sampled at ``samples`` instants over ``horizon`` [s] [m]."""
    nx = A.shape[0]
    n = nx // STATE_PER_ROBOT
    pos = position_indices(n, DIM)
    e = np.asarray(edges, int).reshape(-1, 2)
    goal = x_e[pos].reshape(n, DIM)
    rest = np.linalg.norm(goal[e[:, 0]] - goal[e[:, 1]], axis=1)
    step = scipy.linalg.expm((A - B @ K) * (horizon / samples))
    dx, worst = x0 - x_e, 0.0
    for _ in range(samples + 1):
        p = (x_e + dx)[pos].reshape(n, DIM)
        worst = max(worst, float(np.abs(np.linalg.norm(p[e[:, 0]] - p[e[:, 1]], axis=1) - rest).max()))
        dx = step @ dx
    return worst
