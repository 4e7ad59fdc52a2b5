"""The governor in the compiled map: u = −(K_0 + s K_1 + s² K_2 + c K_r)(x − x_e) (:mod:`controller.governor`).

The loop compiles a linear gain into the impedance map G = G0 + Gu (:mod:`sim.impedance.control_map`), where Gu is
everything that passes through u: Gu = L U, U = −K P + K x_e e_oneᵀ, with L (rows × 6N) the fixed map from u to the
outputs it feeds (the impedance law, the Euler step of ξ_d, the platform features) and P the gather of the paper
state from the features. L is read back from the layer's own Gu: its columns on the state give Gu P' = −L K, so
L = −(Gu P') K⁺ (K has full row rank; checked: L rebuilds Gu to 1e-9). The time-scaled gain's three terms and the
velocity rescaling then give G(s, c) = G0 + Gu(K_0) + s Gu(K_1) + s² Gu(K_2) + c Gu(K_r) on G's nonzero pattern, written into the compiled step's values
(as :meth:`sim.impedance.layer.ImpedanceData.set_ramp` writes the ramp's) at each governor update — a few vector
operations at the governor's rate, nothing per physics step.
"""

from __future__ import annotations

import math
import time

import numpy as np

from controller.governor import TimeScalingGovernor
from coopsim.errors import ConfigError
from sim.impedance.control_map import _grip_position
from sim.impedance.layer import ImpedanceLayer


def _state_columns(layer: ImpedanceLayer) -> np.ndarray:
    """The feature (z) column of each entry of the paper state x (9N,): ξ_d,i, ξ_i (H's translation), ξ̇_i."""
    zb, n = layer.zb, layer.n
    cols = []
    for i in range(n):
        cols += list(zb.xi_d.start + 3 * i + np.arange(3)) + list(_grip_position(zb, i)) + \
            list(zb.twist.start + 6 * i + np.arange(3))
    return np.array(cols, np.int64)


def build_map_terms(layer: ImpedanceLayer, K: np.ndarray, x_e: np.ndarray, gains: np.ndarray) -> np.ndarray:
    """(3, nnz) the values of Gu(K_j) on G's nonzero pattern for the gain terms ``gains`` (3, 6N, 9N) of a layer
    compiled with the gain ``K`` and goal ``x_e``; ConfigError if the layer's Gu is not L U of that gain, or a term
    has a nonzero outside G's pattern."""
    model = layer.impedance_model
    Gu, one = model.Gu, layer.zb.one.start
    cols = _state_columns(layer)
    L = -Gu[:, cols] @ np.linalg.pinv(K)

    def full(Kj: np.ndarray) -> np.ndarray:
        G = np.zeros_like(Gu)
        G[:, cols] = -L @ Kj
        G[:, one] = L @ (Kj @ x_e)
        return G

    scale = max(1.0, float(np.abs(Gu).max()))
    if float(np.abs(full(K) - Gu).max()) > 1e-9 * scale:
        raise ConfigError("governor: the compiled map's u-terms are not those of the gain K (Gu ≠ L U); the "
                          "governor cannot drive this map")
    pattern = np.zeros(Gu.shape, bool)
    pattern[model.g_rows, model.g_cols] = True
    terms = []
    for j, Kj in enumerate(gains):
        G = full(Kj)
        outside = float(np.abs(G[~pattern]).max()) if (~pattern).any() else 0.0
        if outside > 1e-12 * scale:
            raise ConfigError(f"governor: the time-scaled gain's term K_{j} reaches entries outside the compiled map's "
                              f"pattern (up to {outside:.3g})")
        terms.append(G[model.g_rows, model.g_cols])
    return np.stack(terms)


class Govern:
    """The governor's stage, before the impedance stage of a step: every ``period`` steps s from the governor (the
    state x = [ξ_d ; ξ ; ξ̇] the layer last computed; ``x0`` (9N,) at step 0), then G(s)'s values into the compiled
    step (module docstring). ``seconds``: wall time spent in it so far [s]; ``history``: (t [s], s) at every update
    that changed s."""

    def __init__(self, layer: ImpedanceLayer, governor: TimeScalingGovernor, K: np.ndarray, x_e: np.ndarray,
                 x0: np.ndarray, period: int, dt: float) -> None:
        self.layer, self.governor, self.period, self.dt = layer, governor, int(period), float(dt)
        self.x0 = np.asarray(x0, float).copy()
        model = layer.impedance_model
        self.base = model.G0[model.g_rows, model.g_cols]
        self.terms = build_map_terms(layer, K, x_e, np.concatenate([governor.gains,
                                                                    governor.rescaling_gain[None]]))
        self.seconds = 0.0
        self.history: list[tuple[float, float]] = []

    def bind(self):
        layer, governor, period, dt = self.layer, self.governor, self.period, self.dt
        g_val, base, terms = layer.impedance_data.g_val, self.base, self.terms
        n = layer.n
        x = np.zeros((n, 9))
        history = self.history
        governor.reset()
        last, rescaling, span = 0.0, 0.0, period * dt

        def govern(k: int) -> None:
            nonlocal last, rescaling
            if k % period or (last >= 1.0 and not rescaling):
                return
            t0 = time.perf_counter()
            if k == 0:
                state = self.x0
            else:
                x[:, 0:3], x[:, 3:6], x[:, 6:9] = layer.xi_d, layer.xi, layer.xi_dot
                state = x.reshape(-1)
            s = governor.update(state)
            if s != last or rescaling:
                # over the next period the velocities grow by s / s_last (c = ln(s / s_last) / Δ), as the slowed
                # path at the new s has them; 0 from rest (nothing to rescale) and once s holds
                rescaling = math.log(s / last) / span if last > 0.0 and s != last else 0.0
                g_val[:] = base + terms[0] + s * terms[1] + (s * s) * terms[2] + rescaling * terms[3]
                if s != last:
                    history.append((k * dt, s))
                last = s
            self.seconds += time.perf_counter() - t0
        return govern

    def describe(self, steps: int) -> dict:
        """The summary's ``governor`` entry after ``steps`` physics steps."""
        g = self.governor
        times = [t for t, s in self.history if s >= 1.0]
        return {"updates": g.updates, "held": g.held, "final_scale": g.s,
                "full_speed_at": times[0] if times else None,
                "us_per_step": 1e6 * self.seconds / max(1, steps),
                "us_per_update": 1e6 * self.seconds / max(1, g.updates)}


def build_govern_stage(limits, settings, controller, in_map: bool, layer: ImpedanceLayer, team, heading: np.ndarray,
                       start: np.ndarray, edges: np.ndarray, dt: float) -> Govern | None:
    """The run's :class:`Govern` stage (None without ``limits.governor``): ``controller`` the run's (a compiled
    linear gain, ``in_map``), ``team`` its :class:`~controller.team.TeamDescription` (the impedance and the goal in
    the scene's frame), ``heading`` (N, 2) the heading weights, ``start`` (N, 3) the grip points at the start [m].
    ConfigError: the governor asked for a controller that is not a compiled linear gain, or with a start ramp."""
    from controller.demand import compute_least_time
    from controller.model import build_team_model
    from controller.team import compute_update_period

    if not limits.governor:
        return None
    if not in_map:
        raise ConfigError(f"limits.governor = true: the governor drives a design's linear gain (relaxed, lqr, "
                          f"decentralised); controller {controller.name!r} is not one")
    if settings.ramp_time:
        raise ConfigError(f"limits.governor = true with run.ramp_time = {settings.ramp_time:g} s: the governor "
                          "shapes the start itself; set run.ramp_time = 0")
    least = compute_least_time(start, team.goal, heading, limits)
    if least > settings.duration:
        raise ConfigError(f"limits: the goal cannot be reached under these limits within run.duration "
                          f"{settings.duration:g} s: it needs at least {least:.3g} s ({limits.describe()}); raise "
                          f"run.duration or the limits")
    period = compute_update_period(limits.governor_rate_hz, dt, "governor (limits.governor_rate_hz)")
    model = build_team_model(team.imp_M, team.imp_D, team.imp_K, team.n_robots)
    start = np.asarray(start, float)
    x0 = np.concatenate([start, start, np.zeros_like(start)], axis=1).ravel()
    K = np.asarray(controller.K, float)
    tolerance = limits.formation_error  # None: no formation check (docs/limits.md: why not the default)
    governor = TimeScalingGovernor(model.A, model.B, K, team.x_e, limits, heading, team.imp_K, period * dt,
                                   edges=edges, formation_tolerance=tolerance)
    return Govern(layer, governor, K, team.x_e, x0, period, dt)
