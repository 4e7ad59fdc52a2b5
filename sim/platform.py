"""Workspace extension: the mobile platform follows the team so that the grip points stay near their home pose on it.

The platform has three velocity-servoed dofs (x [m], y [m], yaw [rad], world frame). At home the team's centroid c
and heading ψ sit at a fixed offset from the platform: c = p + R_z(θ) r_c and ψ = θ + ψ_0. The heading is that of
the whole formation: in complex notation (z = x + i y), ψ = arg h with h = Σ_i w_i ξ_i, w_i = conj(r_i) / Σ_j |r_j|²
and r_i the home grip points relative to their centroid — the least-squares (Procrustes) rotation of the formation
from its home shape, h = e^{iφ} exactly when the formation is its home shape turned by φ
(:func:`controller.formation.compute_heading_weights`). For two robots it is the direction of the edge (i, j), w = (−1, +1): the same
heading, with integer weights. The law drives the platform to the pose that puts the *desired*
formation (ξ_d, integrated by the controller, so known exactly and smooth) at that offset:

    θ* = ψ_d − ψ_0,   p* = c_d − R_z(θ*) r_c
    v_cmd = ṗ* + k (p* − p),   ω_cmd = ψ̇_d + k (θ* − θ)

with the feed-forward ṗ* = ċ_d − ψ̇_d e_z × o, o = R_z(θ*) r_c (ṗ*_x = ċ_x + ψ̇ o_y, ṗ*_y = ċ_y − ψ̇ o_x), and ψ̇ = (h × ḣ)_z / |h|² from ξ_d, ξ̇_d. The law is one compiled
function (:func:`follow`, numba, cached on disk) on named arrays: the parameters and the law's state (the unwrapped
heading, the target pose) in one float array whose entries are the ``LAW_*`` constants. The platform acceleration,
which the arms' inverse dynamics need, is estimated as the velocity difference over the last step (what the servo
actually did then).

B bases (``SceneLayout.bases``): base b runs the same law on its own pose with the centroid c taken over its own
arms' grip points and the heading h of the whole formation (one h for every base), its own offsets (r_c,b, ψ_0,b)
(:class:`PlatformHome` per base) and its own law state. The arrays are flat and base-major: pose and command (3B,)
(base b's x, y, yaw at 3b..3b+2), features (8B,), law (B · LAW_SIZE,). B = 1 is the one-platform law above, the same
operations.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numba
import numpy as np

from controller.formation import compute_heading_weights
from coopsim.errors import ConfigError, ShapeError
from sim.entry import entry_point


@dataclass(frozen=True)
class PlatformHome:
    """The team's centroid offset ``r_c`` (2,) [m] in the platform frame and heading offset ``psi_0`` [rad] at home."""

    r_c: tuple[float, float]
    psi_0: float

    @classmethod
    def from_poses(cls, platform: np.ndarray, xi: np.ndarray, weights: np.ndarray | None = None,
                   members: np.ndarray | None = None) -> PlatformHome:
        """From the platform pose (x, y, yaw) and the grip points ξ (N, 3) [m] at home; ``weights`` (N, 2): the
        heading weights of :func:`~controller.formation.compute_heading_weights` (default: those of ``xi``); ``members``: the indices of
        the arms on this base, whose centroid it follows (None: every arm; the heading is always the whole
        formation's)."""
        x, y, th = (float(v) for v in platform)
        own = xi if members is None else np.asarray(xi)[np.asarray(members, int)]
        if len(own) == 0:
            raise ConfigError("PlatformHome.from_poses: a base carries no arm (members is empty); expected the "
                              "indices of at least one arm")
        cx, cy = float(np.mean(own[:, 0])), float(np.mean(own[:, 1]))
        c, s = math.cos(th), math.sin(th)
        dx, dy = cx - x, cy - y
        w = compute_heading_weights(xi) if weights is None else np.asarray(weights, float)
        hx, hy = apply_heading_weights(w, xi)
        psi = math.atan2(hy, hx)
        return cls(r_c=(c * dx + s * dy, -s * dx + c * dy), psi_0=psi - th)


def apply_heading_weights(w: np.ndarray, xi: np.ndarray) -> tuple[float, float]:
    """h = Σ w_i ξ_i (complex product in the horizontal plane) as (h_x, h_y)."""
    a, b = w[:, 0], w[:, 1]
    x, y = xi[:, 0], xi[:, 1]
    return float(np.sum(a * x - b * y)), float(np.sum(b * x + a * y))


# the entries of PlatformFollower.law: the parameters r_c (x, y) [m], ψ_0 [rad], the gain k [1/s]; the state: whether
# a previous heading exists (1/0), the previous (unwrapped) heading [rad], the target pose (x, y, yaw)
LAW_RC_X, LAW_RC_Y, LAW_PSI_0, LAW_GAIN, LAW_HAS_PREV, LAW_PSI_PREV, LAW_TARGET_X, LAW_TARGET_Y, LAW_TARGET_YAW = \
    range(9)
LAW_SIZE = 9


@numba.njit(cache=True)
def follow(pose, features, law, out):
    """The platform law (module docstring) of every base: the velocity command (v_x [m/s], v_y [m/s], ω [rad/s])
    of base b into ``out[3b:3b + 3]`` from its ``pose[3b:3b + 3]`` (x, y, yaw) and the desired formation's
    ``features[8b:8b + 8]`` (see :meth:`PlatformFollower.compute_command`); ``law[LAW_SIZE b:]``: its parameters
    and state (``LAW_*``), updated. B = ``out.shape[0] // 3``. The same operations in the same order as its
    plain-float twin in tests/test_platform.py (the same bits); a NaN heading is left unwrapped (the loop's checks
    stop the run)."""
    for b in range(out.shape[0] // 3):
        _follow_base(pose, features, law, out, 3 * b, 8 * b, LAW_SIZE * b)


@numba.njit
def _follow_base(pose, features, law, out, p, f, w):
    """One base's law: pose and command at ``p``, features at ``f``, law entries at ``w`` (offsets)."""
    cx, cy, vx, vy, dx, dy, ddx, ddy = features[f], features[f + 1], features[f + 2], features[f + 3], \
        features[f + 4], features[f + 5], features[f + 6], features[f + 7]
    psi = math.atan2(dy, dx)
    if law[w + LAW_HAS_PREV]:  # unwrap: stay within π of the previous heading
        turns = (law[w + LAW_PSI_PREV] - psi) / (2.0 * math.pi)
        if turns == turns:
            psi += 2.0 * math.pi * round(turns)
    law[w + LAW_PSI_PREV] = psi
    law[w + LAW_HAS_PREV] = 1.0
    psi_dot = (dx * ddy - dy * ddx) / (dx * dx + dy * dy)
    th_t = psi - law[w + LAW_PSI_0]
    c, s = math.cos(th_t), math.sin(th_t)
    rx, ry = law[w + LAW_RC_X], law[w + LAW_RC_Y]
    ox, oy = c * rx - s * ry, s * rx + c * ry  # R_z(θ*) r_c
    px, py = cx - ox, cy - oy
    k = law[w + LAW_GAIN]
    out[p] = vx + psi_dot * oy + k * (px - pose[p])
    out[p + 1] = vy - psi_dot * ox + k * (py - pose[p + 1])
    out[p + 2] = psi_dot + k * (th_t - pose[p + 2])
    law[w + LAW_TARGET_X], law[w + LAW_TARGET_Y], law[w + LAW_TARGET_YAW] = px, py, th_t


class PlatformFollower:
    """The velocity command of every base from the desired formation; keeps each base's heading unwrapped. Its
    parameters and state are :attr:`law` (``LAW_*`` per base, base-major: (B · LAW_SIZE,)), the array the compiled
    :func:`follow` updates. ``home``: one :class:`PlatformHome` (one base) or one per base."""

    def __init__(self, home: PlatformHome | Sequence[PlatformHome], gain: float = 8.0) -> None:
        if not (np.isfinite(gain) and gain > 0):
            raise ConfigError(f"platform gain must be finite and > 0 [1/s]; received {gain}")
        homes = (home,) if isinstance(home, PlatformHome) else tuple(home)
        if not homes or not all(isinstance(h, PlatformHome) for h in homes):
            raise ConfigError(f"PlatformFollower: home must be a PlatformHome or a non-empty sequence of them (one "
                              f"per base); received {home!r}")
        self.homes, self.gain = homes, float(gain)
        self.home = homes[0]
        warm_up()  # compile or load the law once per process, here and not in a run's first step
        self.law = np.zeros(LAW_SIZE * len(homes))
        for b, h in enumerate(homes):
            w = LAW_SIZE * b
            self.law[[w + LAW_RC_X, w + LAW_RC_Y, w + LAW_PSI_0, w + LAW_GAIN]] = h.r_c[0], h.r_c[1], h.psi_0, \
                self.gain

    @property
    def n_bases(self) -> int:
        return len(self.homes)

    @property
    def target(self) -> tuple[float, ...]:
        """The poses the law drives the bases to, flat (x [m], y [m], yaw [rad]) per base (3B,); zeros before the
        first command."""
        law = self.law.reshape(self.n_bases, LAW_SIZE)
        return tuple(float(v) for v in law[:, [LAW_TARGET_X, LAW_TARGET_Y, LAW_TARGET_YAW]].ravel())

    def compute_command(self, pose, features, out: np.ndarray) -> None:
        """Write the velocity commands (v_x [m/s], v_y [m/s], ω [rad/s]) per base into ``out`` (3B,).

        ``pose``: the bases' (x, y, yaw) (3B,); ``features``: per base the desired formation's centroid of its own
        arms (x, y), their centroid velocity (x, y), the whole formation's heading vector h (x, y) and its rate ḣ
        (x, y) (8B,) — linear in ξ_d and u, so they are rows of the impedance layer's G
        (``ImpedanceLayer.platform_features``). Any sequences of floats; the loop calls the compiled law directly on
        its arrays (:meth:`bind`, or ``ImpedanceLayer.bind_platform``: in the step's compiled tail).
        """
        pose, features = np.asarray(pose, float), np.asarray(features, float)
        b = self.n_bases
        if pose.shape != (3 * b,) or features.shape != (8 * b,) or np.shape(out) != (3 * b,):
            raise ShapeError(f"PlatformFollower.compute_command: for {b} base(s) pose and out must be ({3 * b},) "
                             f"and features ({8 * b},); received {pose.shape}, {np.shape(out)}, {features.shape}")
        follow(pose, features, self.law, out)

    def bind(self, pose: np.ndarray, features: np.ndarray, out: np.ndarray):
        """A call ``law()`` writing the commands into ``out`` (3B,) from the live arrays ``pose`` (3B,) and
        ``features`` (8B,) (contiguous float64), through the compiled entry point (no per-call type dispatch)."""
        args = (pose, features, self.law, out)
        b = self.n_bases
        for name, a, size in (("pose", pose, 3 * b), ("features", features, 8 * b), ("out", out, 3 * b)):
            if problem := find_vector_problem(a, size):
                raise TypeError(f"PlatformFollower.bind: {name} {problem}")
        return functools.partial(entry_point(follow, *args), *args)


def find_vector_problem(a, size: int | None = None) -> str | None:
    """Why ``a`` is not what the compiled law reads and writes — a contiguous float64 vector (of ``size`` entries)
    — or None."""
    if isinstance(a, np.ndarray) and a.dtype == np.float64 and a.ndim == 1 and a.flags.c_contiguous and \
            (size is None or a.shape[0] == size):
        return None
    return (f"must be a contiguous float64 vector{'' if size is None else f' of {size}'}; received "
            f"{type(a).__name__} {getattr(a, 'dtype', '')} {np.shape(a)}")


_WARMED: list[bool] = []


def warm_up() -> None:
    """Compile (or load from numba's cache) the law once per process, on throw-away arrays."""
    if _WARMED:
        return
    _WARMED.append(True)
    law = np.zeros(LAW_SIZE)
    f = np.zeros(8)
    f[4] = 1.0
    follow(np.zeros(3), f, law, np.zeros(3))
