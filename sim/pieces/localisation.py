"""Each robot's own localisation (:class:`~coopsim.scenario.localisation.Localisation`, one per base; the shared
platform's :class:`~coopsim.scenario.localisation.Odometry` is its one-base case): at the sense stage each base's
pose (x, y, yaw) and velocity in the layer's Pinocchio q, v are replaced by what its robot believes, so that the
grip points the controller and the impedance layer read are computed through the belief while MuJoCo's physics runs
on the truth; at the platform stage each base's world-frame command is turned by θ_b − θ̂_b (sent in the believed
base frame).

Per base and step, from the true pose T = (p, θ) and the last one: the odometry estimate T̃ = (p̃, θ̃) integrates
the step's base-frame translation Δb [m] scaled by (1 + drift per metre) plus a random walk ~ N(0, σ_m² |Δb|) and
its turn Δθ [rad] scaled by (1 + drift per radian) plus yaw drift per metre × |Δb| plus a random walk ~ N(0, σ_r²
|Δθ|), along θ̃; a fix (every P steps, arriving L steps late) replaces T̃ by the true pose of L steps ago plus its
noise; the robot reads T̃ Δ (the calibration offset Δ in the base frame) plus white noise, and the velocity of that
frame the odometry implies. The equations: :class:`~coopsim.scenario.localisation.Localisation`.

The step is one compiled kernel over the bases (:func:`localise`, numba, cached on disk) on named views of one
float buffer (:func:`split_workspace`: each base's parameters, ``PAR_*`` columns, and state, ``ST_*`` columns, the
reading, the ring of each base's last true poses for the fix's latency) and one int64 array (the base dofs' indices
and the run's generator's addresses, :mod:`sim.pieces.compiled_rng`): two buffers rather than seven arrays, because
numba's entry point unboxes each array argument at every call, which costs more than the kernel's work (the piece's
cost: docs/imperfections.md). On the step's fast path both run inside the impedance step's compiled calls
(``fused_hooks``): :func:`sense_believed` is the step's sense with :func:`localise` between its gather and the bases'
acceleration, and the tail turns the law's command by the state's θ − θ̂ column
(:func:`sim.impedance.kernels.turn_commands`, which :func:`turn_command` calls too). The draws are the generator's own, in the order of the plain-Python odometry the kernel replaced: for one
base without offset or fix, the same operations, the same bits; its plain-float twin is in
tests/test_localisation.py.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np

from coopsim.errors import ConfigError
from coopsim.scenario.imperfections import Imperfections
from coopsim.scenario.localisation import Localisation, Odometry, list_base_localisations
from sim.entry import entry_point
from sim.impedance import kernels
from sim.impedance.kernels import estimate_platform_acceleration, gather_state, turn_commands
from sim.impedance.layer import ImpedanceLayer
from sim.pieces.base import Piece, RunContext
from sim.pieces.compiled_rng import bit_generator, read_generator_addresses, standard_normal
from sim.pieces.cpython_math import python_hypot
from sim.platform import find_vector_problem

PAR_SCALE, PAR_YAW_SCALE, PAR_YAW_DRIFT, PAR_WALK_M, PAR_WALK_R, PAR_NOISE_P, PAR_NOISE_YAW, PAR_OFFSET_X, \
    PAR_OFFSET_Y, PAR_OFFSET_YAW, PAR_HAS_OFFSET, PAR_FIX_PERIOD, PAR_FIX_LATENCY, PAR_FIX_NOISE_P, \
    PAR_FIX_NOISE_YAW = range(15)
PAR_SIZE = 15
ST_STARTED, ST_STEP, ST_TRUE_X, ST_TRUE_Y, ST_TRUE_YAW, ST_EST_X, ST_EST_Y, ST_EST_YAW, ST_YAW_ERROR = range(9)
ST_SIZE = 9


def count_workspace(n_bases: int, n_history: int) -> int:
    """The float buffer's size for ``n_bases`` bases and rings of ``n_history`` poses (:func:`split_workspace`)."""
    return n_bases * (PAR_SIZE + ST_SIZE + 3 + 3 * n_history)


@numba.njit(cache=True)
def split_workspace(work, n_bases, n_history):
    """The views of the float buffer ``work``: parameters (B, PAR_SIZE), state (B, ST_SIZE), reading (3B,) and the
    rings of true poses (B, H, 3), in this order."""
    a = n_bases * PAR_SIZE
    b = a + n_bases * ST_SIZE
    c = b + 3 * n_bases
    return (work[:a].reshape((n_bases, PAR_SIZE)), work[a:b].reshape((n_bases, ST_SIZE)), work[b:c],
            work[c : c + 3 * n_bases * n_history].reshape((n_bases, n_history, 3)))


@numba.njit(cache=True)
def localise(q, v, ints, work, n_bases, n_history):
    """One step of every base's localisation (module docstring): the true poses and velocities of ``q``, ``v`` at
    the indices ``ints[:3B]`` → the believed ones, in place, and into the reading; ``ints[3B:]`` the generator's
    addresses (:func:`~sim.pieces.compiled_rng.read_generator_addresses`); ``work`` the float buffer
    (:func:`split_workspace`: parameters, state updated, reading, the rings of the last ``n_history`` true poses,
    n_history ≥ latency + 1)."""
    par, st, reading, history = split_workspace(work, n_bases, n_history)
    idx = ints[: 3 * n_bases]
    gen = bit_generator(ints[3 * n_bases : 3 * n_bases + 4])
    for b in range(n_bases):
        p, s = par[b], st[b]
        i0, i1, i2 = idx[3 * b], idx[3 * b + 1], idx[3 * b + 2]
        x, y, th = q[i0], q[i1], q[i2]
        if s[ST_STARTED] == 0.0:  # the odometry starts at the true pose
            s[ST_EST_X], s[ST_EST_Y], s[ST_EST_YAW] = x, y, th
            s[ST_TRUE_X], s[ST_TRUE_Y], s[ST_TRUE_YAW] = x, y, th
            s[ST_STARTED] = 1.0
        px, py, pth = s[ST_TRUE_X], s[ST_TRUE_Y], s[ST_TRUE_YAW]
        c, sn = math.cos(pth), math.sin(pth)
        dx, dy = x - px, y - py
        bx, by = c * dx + sn * dy, -sn * dx + c * dy  # the step's translation in the base frame
        dist, dth = python_hypot(bx, by), th - pth
        scale = p[PAR_SCALE]
        bx, by = scale * bx, scale * by
        if p[PAR_WALK_M] != 0.0 and dist > 0.0:
            sd = p[PAR_WALK_M] * math.sqrt(dist)
            bx += standard_normal(gen) * sd
            by += standard_normal(gen) * sd
        dth_hat = p[PAR_YAW_SCALE] * dth + p[PAR_YAW_DRIFT] * dist
        if p[PAR_WALK_R] != 0.0 and dth != 0.0:
            dth_hat += standard_normal(gen) * p[PAR_WALK_R] * math.sqrt(abs(dth))
        ce, se = math.cos(s[ST_EST_YAW]), math.sin(s[ST_EST_YAW])
        s[ST_EST_X] += ce * bx - se * by
        s[ST_EST_Y] += se * bx + ce * by
        s[ST_EST_YAW] += dth_hat
        s[ST_TRUE_X], s[ST_TRUE_Y], s[ST_TRUE_YAW] = x, y, th
        period = int(p[PAR_FIX_PERIOD])
        if period > 0:  # the fix: the true pose sampled every `period` steps, arriving `latency` steps later
            latency, k = int(p[PAR_FIX_LATENCY]), int(s[ST_STEP])
            ring = history[b]
            now = ring[k % (latency + 1)]
            now[0], now[1], now[2] = x, y, th
            if k >= latency and (k - latency) % period == 0:
                then = ring[(k - latency) % (latency + 1)]
                fx, fy, fth = then[0], then[1], then[2]
                if p[PAR_FIX_NOISE_P] != 0.0:
                    fx += standard_normal(gen) * p[PAR_FIX_NOISE_P]
                    fy += standard_normal(gen) * p[PAR_FIX_NOISE_P]
                if p[PAR_FIX_NOISE_YAW] != 0.0:
                    fth += standard_normal(gen) * p[PAR_FIX_NOISE_YAW]
                s[ST_EST_X], s[ST_EST_Y], s[ST_EST_YAW] = fx, fy, fth
            s[ST_STEP] = k + 1
        ex, ey, eth = s[ST_EST_X], s[ST_EST_Y], s[ST_EST_YAW]
        ce, se = math.cos(eth), math.sin(eth)
        ox, oy = p[PAR_OFFSET_X], p[PAR_OFFSET_Y]
        rx, ry, rth = ex, ey, eth
        if p[PAR_HAS_OFFSET] != 0.0:  # the believed base frame T̃ Δ
            rx, ry, rth = ex + (ce * ox - se * oy), ey + (se * ox + ce * oy), eth + p[PAR_OFFSET_YAW]
        if p[PAR_NOISE_P] != 0.0:
            rx += standard_normal(gen) * p[PAR_NOISE_P]
            ry += standard_normal(gen) * p[PAR_NOISE_P]
        if p[PAR_NOISE_YAW] != 0.0:
            rth += standard_normal(gen) * p[PAR_NOISE_YAW]
        # the velocity the belief implies: the base-frame velocity scaled, turned by the estimated heading
        vx, vy, vth = v[i0], v[i1], v[i2]
        c, sn = math.cos(th), math.sin(th)
        ux, uy = scale * (c * vx + sn * vy), scale * (-sn * vx + c * vy)
        w = p[PAR_YAW_SCALE] * vth + p[PAR_YAW_DRIFT] * python_hypot(vx, vy)
        if p[PAR_HAS_OFFSET] != 0.0:  # the offset frame's point moves with the turn: u + ω̂ e_z × (dx, dy)
            ux, uy = ux - w * oy, uy + w * ox
        q[i0], q[i1], q[i2] = rx, ry, rth
        v[i0], v[i1], v[i2] = ce * ux - se * uy, se * ux + ce * uy, w
        reading[3 * b], reading[3 * b + 1], reading[3 * b + 2] = rx, ry, rth
        s[ST_YAW_ERROR] = th - rth


@numba.njit(cache=True)
def turn_command(computed, applied, work, n_bases, n_history):
    """Each base's world-frame velocity command ``computed`` (3B,) [m/s, m/s, rad/s] turned by its θ − θ̂ (the
    state's ``ST_YAW_ERROR`` in ``work``, :func:`split_workspace`) into ``applied`` (3B,): the command sent in the
    believed base frame (:func:`sim.impedance.kernels.turn_commands`, which the fast path runs in the impedance
    step's compiled tail on the same column)."""
    turn_commands(computed, applied, split_workspace(work, n_bases, n_history)[1][:, ST_YAW_ERROR])


@numba.njit
def count_sizes(ints, work):
    """(B, H) of the buffers ``ints`` (3B indices + 4 addresses) and ``work`` (:func:`count_workspace`)."""
    n_bases = (ints.shape[0] - 4) // 3
    return n_bases, (work.shape[0] // n_bases - PAR_SIZE - ST_SIZE - 3) // 3


@numba.njit(cache=True)
def sense_believed(s):
    """The impedance step's sense (:func:`sim.impedance.kernels.sense`) with the belief in it, the fast path's:
    MuJoCo's q, v gathered into z, :func:`localise` on z's q, v with the piece's buffers (``s.piece_ints``,
    ``s.piece_work``: :meth:`LocalisationPiece.fuse_sense_state`), then the bases' acceleration from the believed
    velocities — the stage's order (gather, ``sense_state``, the kernel's sense) in one compiled call."""
    gather_state(s)
    dims, z = s.dims, s.z
    z_q, z_v, nv = dims[kernels.D_Z_Q], dims[kernels.D_Z_V], dims[kernels.D_NV]
    n_bases, n_history = count_sizes(s.piece_ints, s.piece_work)
    localise(z[z_q : z_q + nv], z[z_v : z_v + nv], s.piece_ints, s.piece_work, n_bases, n_history)
    estimate_platform_acceleration(s)


def fill_parameters(spec: Localisation, dt: float | None, rng: np.random.Generator) -> np.ndarray:
    """(PAR_SIZE,): the kernel's parameters of one base from its description; ``dt`` [s] the physics step (needed
    for a fix: its period and latency in steps, :meth:`~coopsim.scenario.localisation.Localisation.count_fix_steps`);
    the calibration errors drawn from ``rng`` (dx, dy, then dyaw; only the non-zero σ)."""
    par = np.zeros(PAR_SIZE)
    offset = np.array(spec.calibration_offset)
    if spec.calibration_error_position:
        offset[:2] += rng.standard_normal(2) * spec.calibration_error_position
    if spec.calibration_error_yaw:
        offset[2] += rng.standard_normal() * spec.calibration_error_yaw
    par[[PAR_SCALE, PAR_YAW_SCALE, PAR_YAW_DRIFT, PAR_WALK_M, PAR_WALK_R, PAR_NOISE_P, PAR_NOISE_YAW]] = (
        1.0 + spec.drift_per_metre, 1.0 + spec.drift_per_radian, spec.yaw_drift_per_metre,
        spec.random_walk_per_metre, spec.random_walk_per_radian, spec.noise_position, spec.noise_yaw)
    par[[PAR_OFFSET_X, PAR_OFFSET_Y, PAR_OFFSET_YAW]] = offset
    par[PAR_HAS_OFFSET] = float(np.any(offset != 0.0))
    if spec.fix_rate:
        if dt is None:
            raise ConfigError("LocalisationPiece: a fix (imperfections.localisation.fix_rate > 0) needs the physics "
                              "step dt [s]; received dt None")
        par[[PAR_FIX_PERIOD, PAR_FIX_LATENCY]] = spec.count_fix_steps(dt)
        par[[PAR_FIX_NOISE_P, PAR_FIX_NOISE_YAW]] = spec.fix_noise_position, spec.fix_noise_yaw
    return par


class LocalisationPiece(Piece):
    """The believed base poses in the layer's q, v (indices ``idx`` (3B,) of each base's x, y, yaw, base after base:
    the same in q and v, 1-dof joints). ``spec``: one description for every base (an :class:`Odometry` or a
    :class:`Localisation`) or one :class:`Localisation` per base; ``dt`` [s] the physics step (for a fix).
    :attr:`reading` (3B,) is what the robots read this step; :attr:`state` (B, ST_SIZE) the kernel's state;
    :attr:`calibration` (B, 3) each base's offset Δ (with its drawn error)."""

    hooks = frozenset({"sense_state", "command"})
    fused_hooks = frozenset({"sense_state", "command"})

    def __init__(self, spec: Odometry | Localisation | Sequence[Localisation], idx: np.ndarray,
                 rng: np.random.Generator, dt: float | None = None) -> None:
        self.idx = np.array(idx, dtype=np.int64).ravel()
        n_bases, rest = divmod(self.idx.size, 3)
        if rest or not n_bases:
            raise ConfigError(f"LocalisationPiece: idx must hold x, y, yaw of each base (3B entries); received "
                              f"{self.idx.size}")
        specs = (spec.to_localisation() if isinstance(spec, Odometry) else spec,) * n_bases \
            if isinstance(spec, Odometry | Localisation) else tuple(spec)
        if len(specs) != n_bases or not all(isinstance(s, Localisation) for s in specs):
            raise ConfigError(f"LocalisationPiece: expected one Localisation per base ({n_bases}); received "
                              f"{[type(s).__name__ for s in specs]}")
        warm_up()  # compile or load the kernels once per process, here and not in a run's first step
        self.specs, self.rng = specs, rng  # the piece holds the generator its kernel draws from
        parameters = np.array([fill_parameters(s, dt, rng) for s in specs])
        self.sizes = (n_bases, int(parameters[:, PAR_FIX_LATENCY].max()) + 1)  # B, the rings' length H
        self.work = np.zeros(count_workspace(*self.sizes))
        self.parameters, self.state, self.reading, self.history = split_workspace(self.work, *self.sizes)
        self.parameters[:] = parameters
        self.calibration = self.parameters[:, [PAR_OFFSET_X, PAR_OFFSET_Y, PAR_OFFSET_YAW]]  # (a copy)
        self.ints = np.concatenate([self.idx, read_generator_addresses(rng).view(np.int64)])
        self._own = (self.ints, self.work, *self.sizes)  # the kernels' arguments after the hooks' arrays
        # the hooks' arrays last seen, and the kernels' entry points bound for their types
        self._q = self._v = self._computed = self._applied = None
        self._state_call = self._command_call = None

    @classmethod
    def build(cls, imp: Imperfections, ctx: RunContext) -> LocalisationPiece | None:
        idx = ctx.plant.layout.platform_v_index
        specs = list_base_localisations(imp, len(idx) // 3)
        return None if specs is None else cls(specs, idx, ctx.rng, ctx.dt)

    @property
    def yaw_error(self) -> np.ndarray:
        """(B,) θ − θ̂ [rad] of each base's reading this step."""
        return self.state[:, ST_YAW_ERROR]

    def sense_state(self, q: np.ndarray, v: np.ndarray) -> None:
        if q is not self._q or v is not self._v:  # new arrays: checked and bound once
            self._check_indices(q, v, "sense_state")
            self._state_call = _bind(localise, "sense_state", {"q": q, "v": v}, self._own)
            self._q, self._v = q, v
        self._state_call(q, v, *self._own)

    def fuse_sense_state(self, layer: ImpedanceLayer) -> None:
        """The fast path: :func:`sense_believed` as ``layer``'s sense, on this piece's buffers (the same kernel, the
        same draws, in the same order as :meth:`sense_state` after the stage's gather)."""
        self._check_indices(layer.q, layer.v, "fuse_sense_state")
        layer.bind_state_kernel(sense_believed, self.ints, self.work)

    def fuse_command(self, layer: ImpedanceLayer, computed: np.ndarray, applied: np.ndarray) -> None:
        """The fast path: the bound law's command turned by this piece's θ − θ̂ per base (the state's live column)
        into ``applied``, in ``layer``'s compiled tail (``computed`` is the law's command array there)."""
        layer.bind_platform_turn(self.state[:, ST_YAW_ERROR], applied)

    def _check_indices(self, q: np.ndarray, v: np.ndarray, hook: str) -> None:
        if self.idx.min() < 0 or self.idx.max() >= min(q.size, v.size):
            raise IndexError(f"LocalisationPiece.{hook}: the base dofs' indices {self.idx.tolist()} must lie in q "
                             f"({q.size}) and v ({v.size})")

    def command(self, computed: np.ndarray, applied: np.ndarray) -> None:
        if computed is not self._computed or applied is not self._applied:
            self._command_call = _bind(turn_command, "command", {"computed": computed, "applied": applied},
                                       self._own[1:], self.idx.size)
            self._computed, self._applied = computed, applied
        self._command_call(computed, applied, *self._own[1:])


def _bind(kernel, hook: str, arrays: dict[str, np.ndarray], own: tuple, size: int | None = None):
    """``kernel``'s compiled entry point (past numba's per-call type dispatch) for the hook's live ``arrays`` (each a
    contiguous float64 vector, of ``size`` entries if given; TypeError naming it otherwise) followed by the piece's
    ``own`` arrays: checked once per pair of arrays the loop passes, not at every step."""
    for name, a in arrays.items():
        if problem := find_vector_problem(a, size):
            raise TypeError(f"LocalisationPiece.{hook}: {name} {problem}")
    return entry_point(kernel, *arrays.values(), *own)


_WARMED: list[bool] = []


def warm_up() -> None:
    """Compile (or load from numba's cache) both kernels once per process, for the hooks' array types, on
    throw-away arrays (one base, no draws)."""
    if _WARMED:
        return
    _WARMED.append(True)
    work, sizes = np.zeros(count_workspace(1, 1)), (1, 1)
    split_workspace(work, *sizes)[0][0, [PAR_SCALE, PAR_YAW_SCALE]] = 1.0
    ints = np.concatenate([np.arange(3), read_generator_addresses(np.random.default_rng(0)).view(np.int64)])
    localise(np.zeros(3), np.zeros(3), ints, work, *sizes)
    turn_command(np.zeros(3), np.zeros(3), work, *sizes)

