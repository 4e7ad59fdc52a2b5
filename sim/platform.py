"""Workspace extension: the mobile platform follows the team so that the grip points stay near their home pose on it.

The platform has three velocity-servoed dofs (x [m], y [m], yaw [rad], world frame). At home the team's centroid c
and heading ψ sit at a fixed offset from the platform: c = p + R_z(θ) r_c and ψ = θ + ψ_0. The heading is that of
the whole formation: in complex notation (z = x + i y), ψ = arg h with h = Σ_i w_i ξ_i, w_i = conj(r_i) / Σ_j |r_j|²
and r_i the home grip points relative to their centroid — the least-squares (Procrustes) rotation of the formation
from its home shape, h = e^{iφ} exactly when the formation is its home shape turned by φ
(:func:`compute_heading_weights`). For two robots it is the direction of the edge (i, j), w = (−1, +1): the same
heading, with integer weights. The law drives the platform to the pose that puts the *desired*
formation (ξ_d, integrated by the controller, so known exactly and smooth) at that offset:

    θ* = ψ_d − ψ_0,   p* = c_d − R_z(θ*) r_c
    v_cmd = ṗ* + k (p* − p),   ω_cmd = ψ̇_d + k (θ* − θ)

with the feed-forward ṗ* = ċ_d − ψ̇_d e_z × o, o = R_z(θ*) r_c (ṗ*_x = ċ_x + ψ̇ o_y, ṗ*_y = ċ_y − ψ̇ o_x), and ψ̇ = (h × ḣ)_z / |h|² from ξ_d, ξ̇_d. The law is one compiled
function (:func:`follow`, numba, cached on disk) on named arrays: the parameters and the law's state (the unwrapped
heading, the target pose) in one float array whose entries are the ``LAW_*`` constants. The platform acceleration,
which the arms' inverse dynamics need, is estimated as the velocity difference over the last step (what the servo
actually did then).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba
import numpy as np

from coopsim.errors import ConfigError
from sim.entry import entry_point


@dataclass(frozen=True)
class PlatformHome:
    """The team's centroid offset ``r_c`` (2,) [m] in the platform frame and heading offset ``psi_0`` [rad] at home."""

    r_c: tuple[float, float]
    psi_0: float

    @classmethod
    def from_poses(cls, platform: np.ndarray, xi: np.ndarray, weights: np.ndarray | None = None) -> PlatformHome:
        """From the platform pose (x, y, yaw) and the grip points ξ (N, 3) [m] at home; ``weights`` (N, 2): the
        heading weights of :func:`compute_heading_weights` (default: those of ``xi``)."""
        x, y, th = (float(v) for v in platform)
        cx, cy = float(np.mean(xi[:, 0])), float(np.mean(xi[:, 1]))
        c, s = math.cos(th), math.sin(th)
        dx, dy = cx - x, cy - y
        w = compute_heading_weights(xi) if weights is None else np.asarray(weights, float)
        hx, hy = apply_heading_weights(w, xi)
        psi = math.atan2(hy, hx)
        return cls(r_c=(c * dx + s * dy, -s * dx + c * dy), psi_0=psi - th)


def compute_heading_weights(xi_home: np.ndarray, edge: tuple[int, int] = (0, 1)) -> np.ndarray:
    """(N, 2) complex weights w_i = (Re, Im) of the formation's heading h = Σ w_i ξ_i (module docstring), from the
    home grip points ``xi_home`` (N, 3) [m]. For N = 2: −1 on ``edge``'s first robot, +1 on its second (h = ξ_j − ξ_i).
    """
    xi = np.asarray(xi_home, float)
    n = len(xi)
    if n == 2:
        return compute_edge_heading_weights(n, edge)
    w = np.zeros((n, 2))
    r = xi[:, :2] - xi[:, :2].mean(axis=0)
    norm = float(np.sum(r * r))
    if norm <= 0:
        raise ConfigError("the home grip points coincide in the horizontal plane: the formation has no heading")
    w[:, 0], w[:, 1] = r[:, 0] / norm, -r[:, 1] / norm  # conj(r_i) / Σ |r_j|²
    return w


def compute_edge_heading_weights(n: int, edge: tuple[int, int]) -> np.ndarray:
    """(N, 2) weights whose heading is the direction of ``edge`` (i, j): −1 on i, +1 on j (h = ξ_j − ξ_i)."""
    w = np.zeros((n, 2))
    i, j = edge
    w[i, 0], w[j, 0] = -1.0, 1.0
    return w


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
    """The platform law (module docstring): the velocity command (v_x [m/s], v_y [m/s], ω [rad/s]) into ``out``
    (3,) from the platform's ``pose`` (x, y, yaw) and the desired formation's ``features`` (8,) (see
    :meth:`PlatformFollower.compute_command`); ``law``: parameters and state (``LAW_*``), updated. The same
    operations in the same order as its plain-float twin in tests/test_platform.py (the same bits); a NaN heading
    is left unwrapped (the loop's checks stop the run)."""
    cx, cy, vx, vy, dx, dy, ddx, ddy = features[0], features[1], features[2], features[3], features[4], \
        features[5], features[6], features[7]
    psi = math.atan2(dy, dx)
    if law[LAW_HAS_PREV]:  # unwrap: stay within π of the previous heading
        turns = (law[LAW_PSI_PREV] - psi) / (2.0 * math.pi)
        if turns == turns:
            psi += 2.0 * math.pi * round(turns)
    law[LAW_PSI_PREV] = psi
    law[LAW_HAS_PREV] = 1.0
    psi_dot = (dx * ddy - dy * ddx) / (dx * dx + dy * dy)
    th_t = psi - law[LAW_PSI_0]
    c, s = math.cos(th_t), math.sin(th_t)
    rx, ry = law[LAW_RC_X], law[LAW_RC_Y]
    ox, oy = c * rx - s * ry, s * rx + c * ry  # R_z(θ*) r_c
    px, py = cx - ox, cy - oy
    k = law[LAW_GAIN]
    out[0] = vx + psi_dot * oy + k * (px - pose[0])
    out[1] = vy - psi_dot * ox + k * (py - pose[1])
    out[2] = psi_dot + k * (th_t - pose[2])
    law[LAW_TARGET_X], law[LAW_TARGET_Y], law[LAW_TARGET_YAW] = px, py, th_t


class PlatformFollower:
    """The velocity command of the platform from the desired formation; keeps the heading unwrapped. Its
    parameters and state are :attr:`law` (``LAW_*``), the array the compiled :func:`follow` updates."""

    def __init__(self, home: PlatformHome, gain: float = 8.0) -> None:
        if not (np.isfinite(gain) and gain > 0):
            raise ConfigError(f"platform gain must be finite and > 0 [1/s]; received {gain}")
        self.home, self.gain = home, float(gain)
        warm_up()  # compile or load the law once per process, here and not in a run's first step
        self.law = np.zeros(LAW_SIZE)
        self.law[[LAW_RC_X, LAW_RC_Y, LAW_PSI_0, LAW_GAIN]] = home.r_c[0], home.r_c[1], home.psi_0, self.gain

    @property
    def target(self) -> tuple[float, float, float]:
        """The platform pose the law drives to (x [m], y [m], yaw [rad]); zeros before the first command."""
        return (float(self.law[LAW_TARGET_X]), float(self.law[LAW_TARGET_Y]), float(self.law[LAW_TARGET_YAW]))

    def compute_command(self, pose, features, out: np.ndarray) -> None:
        """Write the velocity command (v_x [m/s], v_y [m/s], ω [rad/s]) into ``out`` (3,).

        ``pose``: the platform's (x, y, yaw); ``features``: the desired formation's centroid (x, y), centroid velocity
        (x, y), heading vector h (x, y) and its rate ḣ (x, y) — linear in ξ_d and u, so they are rows of the
        impedance layer's G (``ImpedanceLayer.platform_features``). Any sequences of floats; the loop calls the
        compiled law directly on its arrays (:meth:`bind`, or ``ImpedanceLayer.bind_platform``: in the step's
        compiled tail).
        """
        follow(np.asarray(pose, float), np.asarray(features, float), self.law, out)

    def bind(self, pose: np.ndarray, features: np.ndarray, out: np.ndarray):
        """A call ``law()`` writing the command into ``out`` (3,) from the live arrays ``pose`` (3,) and
        ``features`` (8,) (contiguous float64), through the compiled entry point (no per-call type dispatch)."""
        args = (pose, features, self.law, out)
        for name, a in zip(("pose", "features", "out"), (pose, features, out), strict=True):
            if problem := find_vector_problem(a):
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
