"""A scalar governor for any linear gain: the gain's own nominal motion, re-timed only as much as the limits ask,
as the reference the designed gain tracks (the scalar reference governor's scheme — Garone, Di Cairano &
Kolmanovsky, "Reference and command governors for systems with constraints: a survey on theory and applications",
Automatica 75, 2017, §3 — applied to the time scale of the closed loop's own response, as Hollerbach's time scaling
of a trajectory, IEEE SMC 14(6), 1984, applies it to a path).

The designed loop ẋ̃ = A_cl x̃ (A_cl = A − B K, x̃ = x − x_e) from the start has the nominal response
z(τ) = e^{A_cl τ} z_0, z_0 = x_0 − x_e. Re-timed by τ̇ = s(t), the reference

    x̃_r(t) = D_s z(τ(t)),   D_s = diag(1 on ξ_d and ξ, s on ξ̇)

keeps the nominal path's positions — its formation, its rigidity — exactly, with velocities s times and
accelerations s² times the design's (plus ṡ times the velocities). It is a solution of the paper's model under

    u_r = −K_s x̃_r − ṡ K_r z,   K_s = K_0 + s K_1 + s² K_2   (K_0 + K_1 + K_2 = K)

since A − B K_s = s D_s A_cl D_s⁻¹ for every s > 0 (:func:`build_time_scaled_gains`; every term is in the range of
B because each robot's ξ_d and ξ̇ are actuated) and −B K_r selects the velocities (:func:`build_rescaling_gain`).
The team is given

    u = u_r − K (x̃ − x̃_r) = −K x̃ + w,   w = (K − K_s) x̃_r − ṡ K_r z

(:class:`GovernedReference`): on the model the error e = x − x_r obeys ė = A_cl e, so the team follows the re-timed
path, and whatever the model does not know (a payload's weight, the base's lag) meets the designed loop's own
stiffness and damping at every s. (The time-scaled loop as state feedback, u = −K_s x̃, is the same motion on the
model, but its position feedback is s² times the design's: at small s it is far softer than the impedance alone.)
At s = 1 with ṡ = 0, w = 0: the designed gain, unchanged.

At each update (period Δ) the governor picks, from the reference's state,

    s_k = max { s ∈ [s_{k−1}, min(1, s_{k−1} + ρ Δ)] : the predicted response at s keeps every limited output within
                (1 − margin) × its limit at every predicted instant }

by bisection, the prediction being the nominal loop's from z = D_s⁻¹ x̃_r (one table of e^{A_cl t_j}, so a
candidate costs a few vector operations), and s ramps linearly from s_{k−1} to s_k over the next period (so the
reference's velocities never jump). s is non-decreasing and reaches 1 once the rest of the designed motion fits
the limits at full speed; when even s_{k−1} is predicted to break a limit (a limit met only beyond an earlier
prediction's horizon), s is held, never lowered. ρ (``governor_scale_rate``) bounds the rise of s, so ṡ ≤ ρ.

Why not the survey's reference shift r(κ) = x_0 + κ (x_goal − x_0): the gain keeps the formation only for the
error directions it was designed for, and a goal shifted along a line or along the formation's rigid motion gives it
others (docs/limits.md has the figures). Re-timing keeps the designed direction of the error, and with it the
formation.

What is limited (:mod:`controller.limits`): the base's velocity and acceleration per axis — what the platform law
(:mod:`sim.platform`) feeds forward to each base b from the desired formation, b_b = ċ_b − ψ̇_d e_z × o_b (ċ_b =
the mean of its arms' ξ̇_d,i, ψ̇_d = (h × ḣ)_z / |h|² with h = Σ w_i ξ_d,i, o_b the desired centroid's offset from
the base, turning with the heading: :class:`controller.formation.BaseOffsets`), with ψ̇_d as the yaw rate, and
their rates ḃ_b = c̈_b − ψ̈_d e_z × o_b + ψ̇_d² o_b — the grip points' commanded and actual speeds |ξ̇_d,i|, |ξ̇_i|
and the quasi-static wrist force |K (ξ_d,i − ξ_i)| (eq. 7). The ramp of s over a period changes the base's velocity
command by Δs times the nominal one (positions, hence o_b, fixed): that change is limited to the base's
acceleration times Δ.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from controller.formation import BaseOffsets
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

    ``h_pos`` (2, 9N) the heading vector's x̃ part, h = h_pos (x̃ + r); ``c_vel`` (2B, 9N) each base's arms'
    centroid velocity ċ_b (x, y per base) and ``h_vel`` (2, 9N) ḣ, from u = −K x̃; ``c_acc``, ``h_acc`` the same
    from u̇ = −K A_cl x̃; ``cmd_vel``, ``vel``, ``force`` (3N, 9N) ξ̇_d,i, ξ̇_i and K (ξ_d,i − ξ_i); ``offsets``
    (B, 2) the bases' k_b (:class:`~controller.formation.BaseOffsets`).
    """

    h_pos: np.ndarray
    c_vel: np.ndarray
    h_vel: np.ndarray
    c_acc: np.ndarray
    h_acc: np.ndarray
    cmd_vel: np.ndarray
    vel: np.ndarray
    force: np.ndarray
    offsets: np.ndarray

    @property
    def n_bases(self) -> int:
        """B."""
        return len(self.offsets)

    def stack(self, force: bool = True) -> np.ndarray:
        """(6 + 4B + 9N, 9N) every row, in the field order (``force`` False: without the force rows, 6 + 4B + 6N)."""
        return np.concatenate([self.h_pos, self.c_vel, self.h_vel, self.c_acc, self.h_acc, self.cmd_vel, self.vel,
                               *((self.force,) if force else ())])


def build_limited_outputs(A: np.ndarray, B: np.ndarray, K: np.ndarray, heading_weights: np.ndarray,
                          imp_K: np.ndarray, bases: BaseOffsets | None = None) -> LimitedOutputs:
    """The :class:`LimitedOutputs` of the closed loop A − B K of a team with ``heading_weights`` (N, 2) (complex w_i
    = (Re, Im), :func:`controller.formation.compute_heading_weights`), impedance stiffness ``imp_K`` (3, 3) [N/m] and
    its ``bases`` (None: :meth:`BaseOffsets.at_centroid`, one base under the centroid)."""
    nx = A.shape[0]
    n = nx // STATE_PER_ROBOT
    K = check_shape(K, (INPUT_PER_ROBOT * n, nx), "governor: gain K")
    w = check_shape(heading_weights, (n, 2), "governor: heading weights")
    bases = BaseOffsets.at_centroid(n) if bases is None else bases
    if len(bases.arm_base) != n:
        raise ConfigError(f"governor: BaseOffsets for {len(bases.arm_base)} robots; the team has {n}")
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
    centroid = np.zeros((2 * bases.n_bases, DIM * n))  # each base's arms' centroid, x and y
    heading = np.zeros((2, DIM * n))  # h = Σ w_i (x_i + i y_i), complex product
    members = np.bincount(bases.arm_base, minlength=bases.n_bases)
    for i in range(n):
        b = int(bases.arm_base[i])
        centroid[2 * b, DIM * i], centroid[2 * b + 1, DIM * i + 1] = 1.0 / members[b], 1.0 / members[b]
        wr, wi = w[i]
        heading[0, DIM * i], heading[0, DIM * i + 1] = wr, -wi
        heading[1, DIM * i], heading[1, DIM * i + 1] = wi, wr
    cmd_vel = vel_of_u @ (-K)
    cmd_acc = vel_of_u @ (-K @ A_cl)
    force = np.kron(np.eye(n), imp_K) @ (pos - xi)
    return LimitedOutputs(h_pos=heading @ pos, c_vel=centroid @ cmd_vel, h_vel=heading @ cmd_vel,
                          c_acc=centroid @ cmd_acc, h_acc=heading @ cmd_acc, cmd_vel=cmd_vel, vel=xi_dot,
                          force=force, offsets=bases.offsets)


def _base_offsets(h: np.ndarray, inv_norm: np.ndarray, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """o_b = (h / |h|) k_b (complex product) for headings ``h`` (..., 2) with 1 / |h| ``inv_norm`` (..., 1) and the
    bases' ``k`` (B, 2): its x and y parts, each (..., B) [m]."""
    ux, uy = h[..., 0:1] * inv_norm, h[..., 1:2] * inv_norm
    return ux * k[:, 0] - uy * k[:, 1], ux * k[:, 1] + uy * k[:, 0]


def _per_base(x: np.ndarray, y: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(..., 3B): base after base (x, y, yaw), from x, y (..., B) and the common yaw (..., 1)."""
    out = np.empty((*x.shape, 3))
    out[..., 0], out[..., 1], out[..., 2] = x, y, yaw
    return out.reshape(*x.shape[:-1], 3 * x.shape[-1])


def compute_base_velocity(h: np.ndarray, c_rate: np.ndarray, h_rate: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """The platform law's feed-forward (module docstring) (..., 3B) [m/s, m/s, rad/s], base after base, for the
    heading vector ``h`` (..., 2), each base's centroid velocity ``c_rate`` (..., 2B), the heading's rate ``h_rate``
    (..., 2) and the bases' ``offsets`` (B, 2) (:class:`~controller.formation.BaseOffsets`)."""
    k = np.asarray(offsets, float)
    h2 = (h[..., 0] ** 2 + h[..., 1] ** 2)[..., None]
    r = (h[..., 0:1] * h_rate[..., 1:2] - h[..., 1:2] * h_rate[..., 0:1]) / h2
    ox, oy = _base_offsets(h, 1.0 / np.sqrt(h2), k)
    return _per_base(c_rate[..., 0::2] + r * oy, c_rate[..., 1::2] - r * ox, r)


def evaluate_outputs(y: np.ndarray, n: int, offsets: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """The limited quantities from stacked output values ``y`` (..., 6 + 4B + 9N) (:meth:`LimitedOutputs.stack`,
    with the heading's position part absolute) of a team with the bases' ``offsets`` (B, 2) (None: one base under
    the centroid): each base's velocity and acceleration (..., 3B) [m/s, m/s, rad/s; /s] (module docstring), the
    grip points' commanded and actual speeds and, if ``y`` has the force rows, the wrist forces (..., N) [m/s, N]."""
    k = np.zeros((1, 2)) if offsets is None else np.asarray(offsets, float)
    nb = len(k)
    hx, hy = y[..., 0:1], y[..., 1:2]
    hvx, hvy = y[..., 2 + 2 * nb:3 + 2 * nb], y[..., 3 + 2 * nb:4 + 2 * nb]
    hax, hay = y[..., 4 + 4 * nb:5 + 4 * nb], y[..., 5 + 4 * nb:6 + 4 * nb]
    inv_h2 = 1.0 / (hx * hx + hy * hy)
    r = (hx * hvy - hy * hvx) * inv_h2  # ψ̇ (..., 1)
    a = (hx * hay - hy * hax) * inv_h2 - 2.0 * r * (hx * hvx + hy * hvy) * inv_h2  # ψ̈
    ox, oy = _base_offsets(y[..., 0:2], np.sqrt(inv_h2), k)
    r2 = r * r
    cv, ca = y[..., 2:2 + 2 * nb], y[..., 4 + 2 * nb:4 + 4 * nb]
    rest = y[..., 6 + 4 * nb:].reshape(*y.shape[:-1], -1, n, DIM)  # commanded velocity, velocity (and force)
    speeds = np.sqrt(np.sum(rest * rest, axis=-1))
    out = {"base_velocity": _per_base(cv[..., 0::2] + r * oy, cv[..., 1::2] - r * ox, r),
           "base_acceleration": _per_base(ca[..., 0::2] + a * oy + r2 * ox, ca[..., 1::2] - a * ox + r2 * oy, a),
           "cmd_speed": speeds[..., 0, :], "speed": speeds[..., 1, :]}
    if speeds.shape[-2] > 2:
        out["wrist_force"] = speeds[..., 2, :]
    return out


def check_within(values: dict[str, np.ndarray], limits: Limits, scale: float = 1.0) -> np.ndarray:
    """Per leading index of ``values`` (:func:`evaluate_outputs` of (C, T, rows)): whether every limited quantity is
    within ``scale`` × its limit at every instant — a (C,) bool array."""
    c = values["base_velocity"].shape[0]
    ok = np.ones(c, bool)
    for name in ("base_velocity", "base_acceleration"):
        lim = getattr(limits, name)
        if lim is not None:  # every base's (x, y, yaw) against the one limit
            peak = np.abs(values[name]).reshape(c, -1, 3).max(axis=1)
            ok &= np.all(peak <= scale * np.asarray(lim, float), axis=1)
    if limits.grip_speed is not None:
        bound = scale * limits.grip_speed
        ok &= (values["cmd_speed"].reshape(c, -1).max(axis=1) <= bound) & \
            (values["speed"].reshape(c, -1).max(axis=1) <= bound)
    if limits.wrist_force is not None:
        ok &= values["wrist_force"].reshape(c, -1).max(axis=1) <= scale * limits.wrist_force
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
    frame) toward the goal ``x_e`` (9N,), with the team's ``heading_weights`` (N, 2), impedance stiffness ``imp_K``
    [N/m] and ``bases`` (None: one base under the centroid), within ``limits``, updated every ``period`` [s].
    :meth:`update` returns s (non-decreasing,
    reaching 1) for the reference's state; :attr:`gains` (3, 6N, 9N) are K_0, K_1, K_2 of K_s and
    :attr:`rescaling_gain` (6N, 9N) is K_r."""

    def __init__(self, A: np.ndarray, B: np.ndarray, K: np.ndarray, x_e: np.ndarray, limits: Limits,
                 heading_weights: np.ndarray, imp_K: np.ndarray, period: float,
                 bases: BaseOffsets | None = None) -> None:
        if not isinstance(limits, Limits) or not limits.any:
            raise ConfigError("governor: needs a controller.limits.Limits with at least one limit given")
        self.period = check_number(period, "governor: period [s]", 0.0, strict=True)
        self.limits = limits
        nx = A.shape[0]
        self.n = n = nx // STATE_PER_ROBOT
        self.x_e = check_shape(x_e, (nx,), "governor: goal x_e")
        self.gains = build_time_scaled_gains(A, B, K)
        self.rescaling_gain = build_rescaling_gain(B)
        outputs = build_limited_outputs(A, B, K, heading_weights, imp_K, bases)
        self._offsets = outputs.offsets
        nb = outputs.n_bases
        with_force = limits.wrist_force is not None
        rows = outputs.stack(force=with_force)
        self._n_limited = rows.shape[0]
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
        # the re-timed response's outputs: velocities s ×, accelerations s² × the nominal's, positions and forces as
        # they are (one exponent per row, repeated for every predicted instant)
        exponent = np.concatenate([[0, 0], [1] * (2 * nb + 2), [2] * (2 * nb + 2), [1] * (6 * n),
                                   [0] * (3 * n * with_force)])
        exponent = np.tile(exponent, len(times))
        self._m0, self._m1, self._m2 = ((exponent == j).astype(float) for j in range(3))
        offset = np.zeros(rows.shape[0])
        offset[0:2] = outputs.h_pos @ self.x_e
        self._offset = np.tile(offset, len(times))
        self._fractions = np.arange(1, CANDIDATES + 1) / CANDIDATES
        self._shape = (len(times), rows.shape[0])
        self._rate_rows = np.ascontiguousarray(np.concatenate([outputs.c_vel, outputs.h_vel]))  # (2B + 2, 9N)
        self._h_pos = outputs.h_pos
        self._scale = 1.0 - limits.governor_margin
        self.reset()

    def reset(self) -> None:
        """s = 0: the team at rest, waiting for the first update."""
        self.s = 0.0
        self.updates = 0
        self.held = 0
        """Updates at which even the last s was predicted to break a limit (s held)."""

    def _feasible(self, y_p: np.ndarray, y_v: np.ndarray, s: np.ndarray, nominal: np.ndarray) -> np.ndarray:
        """(C,) whether each candidate time scale of ``s`` (C,) keeps every limit (module docstring); ``nominal``
        (3B,) the nominal response's base velocity now (of z: :func:`compute_base_velocity`)."""
        c = s[:, None]
        y = ((self._m0 + c * self._m1 + (c * c) * self._m2) * (y_p + y_v / max(self.s, MIN_SCALE))
             + self._offset).reshape(len(s), *self._shape)
        ok = check_within(evaluate_outputs(y, self.n, self._offsets), self.limits, self._scale)
        acc = self.limits.base_acceleration
        if acc is not None:  # the ramp to s over one period changes the command by (s − s_now) × the nominal's
            jump = (s - self.s)[:, None] * nominal
            bound = self._scale * self.period * np.tile(np.asarray(acc, float), len(self._offsets))
            ok &= np.all(np.abs(jump) <= bound, axis=1)
        return ok

    def update(self, x: np.ndarray) -> float:
        """s for the reference's state ``x`` (9N,) (module docstring); s = 1 stays 1 without further work. Two
        rounds of :data:`CANDIDATES` candidates each, evaluated at once: s resolved to 1/CANDIDATES² of the step it
        may take."""
        self.updates += 1
        if self.s >= 1.0:
            return self.s
        dx = x - self.x_e
        z_v = dx[self._v] / max(self.s, MIN_SCALE)  # the nominal response's velocities (zero at rest)
        y_p, y_v = self._M_p @ dx[self._p], self._M_v @ dx[self._v]
        z = dx.copy()
        z[self._v] = z_v
        rates = self._rate_rows @ z
        nominal = compute_base_velocity(self._h_pos @ x, rates[:-2], rates[-2:], self._offsets)
        lo = max(self.s, MIN_SCALE)
        top = min(1.0, lo + self.limits.governor_scale_rate * self.period)
        if self.s >= MIN_SCALE and not self._feasible(y_p, y_v, np.array([lo]), nominal)[0]:
            self.held += 1
            return self.s
        for _ in range(2):
            cands = lo + (top - lo) * self._fractions
            ok = self._feasible(y_p, y_v, cands, nominal)
            good = int(np.argmin(ok)) if not ok.all() else len(ok)  # the candidates below the first refused one
            if good == len(ok):
                lo = float(cands[-1])
                break
            if good:
                lo = float(cands[good - 1])
            top = float(cands[good])
        self.s = lo
        return self.s


class GovernedReference:
    """The reference of the module docstring for the gain ``K`` on the model ``A``, ``B``, from the start ``x0`` to
    the goal ``x_e`` (9N,), with the governor's ``gains`` (3, 6N, 9N) K_0, K_1, K_2 and ``rescaling_gain`` K_r,
    stepped at ``dt`` [s]: z(τ) = e^{A_cl τ} z_0 through A_cl's eigendecomposition (checked against
    :func:`scipy.linalg.expm` to 1e-9; a loop it does not reproduce is evaluated by ``expm`` at each instant).
    :attr:`state` is x̃_r now, :attr:`s` the time scale now."""

    def __init__(self, A: np.ndarray, B: np.ndarray, K: np.ndarray, gains: np.ndarray, rescaling_gain: np.ndarray,
                 x0: np.ndarray, x_e: np.ndarray, dt: float) -> None:
        nx = A.shape[0]
        self.dt = check_number(dt, "governor: dt [s]", 0.0, strict=True)
        self.A_cl = A - B @ K
        self.z0 = check_shape(x0, (nx,), "governor: start x0") - check_shape(x_e, (nx,), "governor: goal x_e")
        self._velocity = np.zeros(nx, bool)
        self._velocity[position_indices(nx // STATE_PER_ROBOT, 2 * DIM)] = True
        self._terms = [np.ascontiguousarray(t.T) for t in (K - gains[0], gains[1], gains[2], rescaling_gain)]
        lam, V = np.linalg.eig(self.A_cl)
        self._modes: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        try:
            coef = np.linalg.solve(V, self.z0.astype(complex))
        except np.linalg.LinAlgError:
            coef = None
        if coef is not None:
            self._modes = (lam, V, coef)
            for t in (dt, 1.0, 10.0):
                want = scipy.linalg.expm(self.A_cl * t) @ self.z0
                if np.abs(self._response(np.array([t]))[0] - want).max() > 1e-9 * max(1.0, np.abs(self.z0).max()):
                    self._modes = None
                    break
        self.tau = 0.0
        self.s = 0.0
        self.state = self.z0.copy()

    def _response(self, tau: np.ndarray) -> np.ndarray:
        """z(τ) (T, 9N) at the nominal times ``tau`` (T,) [s]."""
        if self._modes is None:
            return np.stack([scipy.linalg.expm(self.A_cl * t) @ self.z0 for t in tau])
        lam, V, coef = self._modes
        return ((np.exp(np.outer(tau, lam)) * coef) @ V.T).real

    def advance(self, s: float, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """The next ``steps`` physics steps with s ramping linearly from :attr:`s` to ``s``: x̃_r (steps, 9N) and
        w (steps, 6N) at each step's start; then :attr:`s`, :attr:`state` and τ are those after them."""
        j = np.arange(steps + 1, dtype=float)
        s0, ds = self.s, (s - self.s) / steps
        scale = s0 + ds * j  # s at each step's start (and after the last)
        tau = self.tau + self.dt * (s0 * j + 0.5 * ds * j * j)  # ∫ s dt, s linear in t
        z = self._response(tau)
        x = z.copy()
        x[:, self._velocity] *= scale[:, None]
        rate = ds / self.dt  # ṡ
        k0, k1, k2, kr = self._terms
        xs = x[:steps]
        w = xs @ k0 - scale[:steps, None] * (xs @ k1) - (scale[:steps, None] ** 2) * (xs @ k2) - rate * (z[:steps] @ kr)
        self.s, self.tau, self.state = float(s), float(tau[-1]), x[-1].copy()
        return xs, w

    def reset(self) -> None:
        """Back to the start: τ = 0, s = 0."""
        self.tau, self.s, self.state = 0.0, 0.0, self.z0.copy()
