"""The governor in the compiled map: the designed gain tracking the governed reference (:mod:`controller.governor`),

    u = −K (x − x_e) + w(t),   w = (K − K_s) x̃_r − ṡ K_r z   (:class:`controller.governor.GovernedReference`).

The loop compiles a linear gain into the impedance map G = G0 + Gu (:mod:`sim.impedance.control_map`), where Gu is
everything that passes through u: Gu = L U, U = −K P + K x_e e_oneᵀ, with L (rows × 6N) the fixed map from u to the
outputs it feeds (the impedance law, the Euler step of ξ_d, the platform features) and P the gather of the paper
state from the features. L is read back from the layer's own Gu: its columns on the state give Gu P' = −L K, so
L = −(Gu P') K⁺ (K has full row rank; checked: L rebuilds Gu to 1e-9). w enters G's column ``one`` only:
G[:, one] = G0[:, one] + L (K x_e + w). At each governor update the stage asks the governor for s at the
reference's state, has the reference ramp to it over the next period and turns each of that period's w into
column ``one``'s values; each physics step then writes its row into the compiled step's values (as
:meth:`sim.impedance.layer.ImpedanceData.set_ramp` writes the ramp's). Once s = 1 and ṡ = 0, w = 0: G is the
designed map again and the stage does nothing more.
"""

from __future__ import annotations

import time

import numpy as np

from controller.formation import BaseOffsets
from controller.governor import GovernedReference, TimeScalingGovernor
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


def build_offset_map(layer: ImpedanceLayer, K: np.ndarray, x_e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The entries of G's column ``one`` among G's nonzero values (their indices, (m,)) and the map (m, 6N) from an
    added input w to their values' change, L w, for a layer compiled with the gain ``K`` and goal ``x_e``.
    ConfigError if the layer's Gu is not L U of that gain, or a row that u feeds has no entry in column ``one``."""
    model = layer.impedance_model
    Gu, one = model.Gu, layer.zb.one.start
    cols = _state_columns(layer)
    L = -Gu[:, cols] @ np.linalg.pinv(K)
    rebuilt = np.zeros_like(Gu)
    rebuilt[:, cols] = -L @ K
    rebuilt[:, one] = L @ (K @ x_e)
    scale = max(1.0, float(np.abs(Gu).max()))
    if float(np.abs(rebuilt - Gu).max()) > 1e-9 * scale:
        raise ConfigError("governor: the compiled map's u-terms are not those of the gain K (Gu ≠ L U); the "
                          "governor cannot drive this map")
    index = np.flatnonzero(model.g_cols == one)
    fed = np.flatnonzero(np.abs(L).max(axis=1) > 1e-12 * scale)
    missing = np.setdiff1d(fed, model.g_rows[index])
    if len(missing):
        raise ConfigError(f"governor: {len(missing)} rows of the compiled map that u feeds have no entry in its "
                          f"constant column (K x_e is zero there); the governor's input cannot enter them")
    return index, L[model.g_rows[index]]


class Govern:
    """The governor's stage, before the impedance stage of a step: every ``period`` steps s from the governor at the
    reference's state (``x0`` (9N,), the start, at step 0), the reference's next period, and at every step that
    step's w into the compiled map's column ``one`` (module docstring). ``A``, ``B``: the paper's model in the
    gain's frame. ``seconds``: wall time spent in it so far [s]; ``history``: (t [s], s) at every update that
    changed s."""

    def __init__(self, layer: ImpedanceLayer, governor: TimeScalingGovernor, A: np.ndarray, B: np.ndarray,
                 K: np.ndarray, x_e: np.ndarray, x0: np.ndarray, period: int, dt: float) -> None:
        self.layer, self.governor, self.period, self.dt = layer, governor, int(period), float(dt)
        self.x_e = np.asarray(x_e, float)
        self.reference = GovernedReference(A, B, K, governor.gains, governor.rescaling_gain, x0, self.x_e, dt)
        self.index, self.offset_map = build_offset_map(layer, np.asarray(K, float), self.x_e)
        model = layer.impedance_model
        self.base = (model.G0 + model.Gu)[model.g_rows[self.index], model.g_cols[self.index]]
        self.seconds = 0.0
        self.history: list[tuple[float, float]] = []
        self.peak_offset = 0.0
        """The largest |w| entry written [m/s or N]."""

    def bind(self):
        layer, governor, reference, period, dt = self.layer, self.governor, self.reference, self.period, self.dt
        g_val, index, x_e, base, offset_map = layer.impedance_data.g_val, self.index, self.x_e, self.base, \
            self.offset_map
        history = self.history
        governor.reset()
        reference.reset()
        self.peak_offset = 0.0
        rows = np.zeros((period, len(index)))
        done = False

        def govern(k: int) -> None:
            nonlocal rows, done
            if done:
                return
            j = k % period
            if j == 0:
                t0 = time.perf_counter()
                last = reference.s
                s = governor.update(x_e + reference.state)
                if s != last:
                    history.append((k * dt, s))
                if s >= 1.0 and last >= 1.0:  # w = 0 from now on: the designed map
                    g_val[index] = base
                    done = True
                else:
                    _, w = reference.advance(s, period)
                    self.peak_offset = max(self.peak_offset, float(np.abs(w).max()))
                    rows = base + w @ offset_map.T
                self.seconds += time.perf_counter() - t0
                if done:
                    return
            g_val[index] = rows[j]
        return govern

    def describe(self, steps: int) -> dict:
        """The summary's ``governor`` entry after ``steps`` physics steps."""
        g = self.governor
        times = [t for t, s in self.history if s >= 1.0]
        return {"updates": g.updates, "held": g.held, "final_scale": g.s,
                "full_speed_at": times[0] if times else None, "peak_offset": self.peak_offset,
                "us_per_step": 1e6 * self.seconds / max(1, steps),
                "us_per_update": 1e6 * self.seconds / max(1, g.updates)}


def find_base_offsets(homes, arm_base: np.ndarray) -> BaseOffsets:
    """The bases' :class:`~controller.formation.BaseOffsets` from their :class:`~sim.platform.PlatformHome`s (one
    per base, in base order) and each arm's base: k_b = e^{−iψ_0,b} r_c,b (the law's o_b = R_z(ψ_d − ψ_0,b) r_c,b)."""
    k = [complex(*home.r_c) * complex(np.cos(home.psi_0), -np.sin(home.psi_0)) for home in homes]
    return BaseOffsets(arm_base=np.asarray(arm_base), offsets=np.array([[v.real, v.imag] for v in k]))


def build_govern_stage(limits, settings, controller, in_map: bool, layer: ImpedanceLayer, team, heading: np.ndarray,
                       start: np.ndarray, dt: float, carries_object: bool, homes) -> Govern | None:
    """The run's :class:`Govern` stage (None without ``limits.governor``): ``controller`` the run's (a compiled
    linear gain, ``in_map``), ``team`` its :class:`~controller.team.TeamDescription` (the impedance and the goal in
    the scene's frame), ``heading`` (N, 2) the heading weights, ``start`` (N, 3) the grip points at the start [m],
    ``homes`` each base's :class:`~sim.platform.PlatformHome` (where the platform law keeps it under the formation:
    the governor limits the law's feed-forward, :func:`find_base_offsets`).
    The reference is the gain's response on the model of the team as the scene has it: the paper's (eq. 14) when
    it ``carries_object``, else free arms (:func:`controller.model.build_team_model` ``coupled=False``). On the
    paper's model a free team's reference would hold the arms' unequal spring stretches 1/s times as long as the
    design does, and free arms drift apart on them (docs/limits.md has the figures).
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
    model = build_team_model(team.imp_M, team.imp_D, team.imp_K, team.n_robots, coupled=carries_object)
    start = np.asarray(start, float)
    x0 = np.concatenate([start, start, np.zeros_like(start)], axis=1).ravel()
    K = np.asarray(controller.K, float)
    governor = TimeScalingGovernor(model.A, model.B, K, team.x_e, limits, heading, team.imp_K, period * dt,
                                   find_base_offsets(homes, team.arm_base))
    return Govern(layer, governor, model.A, model.B, K, team.x_e, x0, period, dt)
