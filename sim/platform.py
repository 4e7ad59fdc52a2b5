"""Workspace extension: the mobile platform follows the team so that the grip points stay near their home pose on it.

The platform has three velocity-servoed dofs (x [m], y [m], yaw [rad], world frame). At home the team's centroid c
and heading ψ (the direction of the first formation edge in the horizontal plane) sit at a fixed offset from the
platform: c = p + R_z(θ) r_c and ψ = θ + ψ_0. The law drives the platform to the pose that puts the *desired*
formation (ξ_d, integrated by the controller, so known exactly and smooth) at that offset:

    θ* = ψ_d − ψ_0,   p* = c_d − R_z(θ*) r_c
    v_cmd = ṗ* + k (p* − p),   ω_cmd = ψ̇_d + k (θ* − θ)

with the feed-forward ṗ* = ċ_d − ψ̇_d Sᵀ... computed from ξ̇_d in closed form (ψ̇ = (d × ḋ)_z / |d_xy|²). Scalars
are handled with :mod:`math` (numpy is slower on 2-vectors). The platform acceleration, which the arms' inverse
dynamics need, is estimated as the velocity difference over the last step (what the servo actually did then).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.errors import ConfigError


@dataclass(frozen=True)
class PlatformHome:
    """The team's centroid offset ``r_c`` (2,) [m] in the platform frame and heading offset ``psi_0`` [rad] at home."""

    r_c: tuple[float, float]
    psi_0: float

    @classmethod
    def from_poses(cls, platform: np.ndarray, xi: np.ndarray, edge: tuple[int, int] = (0, 1)) -> PlatformHome:
        """From the platform pose (x, y, yaw) and the grip points ξ (N, 3) [m] at home."""
        x, y, th = (float(v) for v in platform)
        cx, cy = float(np.mean(xi[:, 0])), float(np.mean(xi[:, 1]))
        c, s = math.cos(th), math.sin(th)
        dx, dy = cx - x, cy - y
        i, j = edge
        psi = math.atan2(xi[j, 1] - xi[i, 1], xi[j, 0] - xi[i, 0])
        return cls(r_c=(c * dx + s * dy, -s * dx + c * dy), psi_0=psi - th)


class PlatformFollower:
    """The velocity command of the platform from the desired formation; keeps the heading unwrapped."""

    def __init__(self, home: PlatformHome, gain: float = 8.0, edge: tuple[int, int] = (0, 1)) -> None:
        if not (np.isfinite(gain) and gain > 0):
            raise ConfigError(f"platform gain must be finite and > 0 [1/s]; received {gain}")
        self.home, self.gain, self.edge = home, float(gain), edge
        self.command = np.zeros(3)  # (v_x [m/s], v_y [m/s], ω [rad/s])
        self.target = np.zeros(3)
        self._psi_prev: float | None = None

    def compute_command(self, pose: np.ndarray, xi_d: np.ndarray, xi_dot_d: np.ndarray) -> np.ndarray:
        """Velocity command (3,) for the platform ``pose`` (x, y, yaw) and the desired ξ_d, ξ̇_d (N, 3)."""
        i, j = self.edge
        n = xi_d.shape[0]
        cx = cy = vx = vy = 0.0
        for r in range(n):  # N is 2-4: plain floats beat numpy reductions here
            cx += xi_d[r, 0]
            cy += xi_d[r, 1]
            vx += xi_dot_d[r, 0]
            vy += xi_dot_d[r, 1]
        cx, cy, vx, vy = cx / n, cy / n, vx / n, vy / n
        dx, dy = xi_d[j, 0] - xi_d[i, 0], xi_d[j, 1] - xi_d[i, 1]
        ddx, ddy = xi_dot_d[j, 0] - xi_dot_d[i, 0], xi_dot_d[j, 1] - xi_dot_d[i, 1]
        psi = math.atan2(dy, dx)
        if self._psi_prev is not None:  # unwrap: stay within π of the previous heading
            psi += 2.0 * math.pi * round((self._psi_prev - psi) / (2.0 * math.pi))
        self._psi_prev = psi
        psi_dot = (dx * ddy - dy * ddx) / (dx * dx + dy * dy)
        th_t = psi - self.home.psi_0
        c, s = math.cos(th_t), math.sin(th_t)
        rx, ry = self.home.r_c
        ox, oy = c * rx - s * ry, s * rx + c * ry  # R_z(θ*) r_c
        px, py = cx - ox, cy - oy
        k = self.gain
        cmd = self.command
        cmd[0] = vx + psi_dot * oy + k * (px - pose[0])
        cmd[1] = vy - psi_dot * ox + k * (py - pose[1])
        cmd[2] = psi_dot + k * (th_t - pose[2])
        t = self.target
        t[0], t[1], t[2] = px, py, th_t
        return cmd
