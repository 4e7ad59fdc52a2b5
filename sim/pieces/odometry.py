"""An odometry that drifts (:class:`~coopsim.scenario.imperfections.Odometry`): at the sense stage the
platform's pose (x, y, yaw) and velocity in the layer's Pinocchio q, v are replaced by what the odometry believes:
each step's base-frame translation Δb [m] scaled by (1 + drift per metre) plus a random walk ~ N(0, σ_m² |Δb|),
its turn Δθ [rad] by (1 + drift per radian) plus yaw drift per metre × |Δb| and a random walk ~ N(0, σ_r² |Δθ|),
integrated along the believed heading; the reading adds white noise. At the platform stage the law's world-frame command is turned by
θ − θ̂ (it is sent in the believed base frame).
"""

from __future__ import annotations

import math

import numpy as np

from coopsim.scenario.imperfections import Imperfections, Odometry
from sim.pieces.base import Piece, RunContext


class OdometryPiece(Piece):
    """The believed platform pose in the layer's q, v (indices ``idx`` of x, y, yaw, which are the same in q and v:
    1-dof joints); plain floats (three scalars)."""

    hooks = frozenset({"sense_state", "command"})

    def __init__(self, spec: Odometry, idx: np.ndarray, rng: np.random.Generator) -> None:
        self.spec, self.rng = spec, rng
        self.i = tuple(int(j) for j in idx)
        self.scale, self.yaw_scale = 1.0 + spec.drift_per_metre, 1.0 + spec.drift_per_radian
        self.true: tuple[float, float, float] | None = None  # the last true pose
        self.believed = [0.0, 0.0, 0.0]  # p̂, θ̂ (without the reading's white noise)
        self.reading = np.zeros(3)
        """What the controller read this step: p̂ + n_p, θ̂ + n_yaw."""
        self.yaw_error = 0.0  # θ − θ̂ of the reading

    @classmethod
    def build(cls, imp: Imperfections, ctx: RunContext) -> OdometryPiece | None:
        return cls(imp.odometry, ctx.plant.layout.platform_v_index, ctx.rng) if imp.odometry.active else None

    def sense_state(self, q: np.ndarray, v: np.ndarray) -> None:
        spec, rng = self.spec, self.rng
        i0, i1, i2 = self.i
        x, y, th = float(q[i0]), float(q[i1]), float(q[i2])
        b = self.believed
        if self.true is None:  # the odometry starts at the true pose
            b[0], b[1], b[2] = x, y, th
            self.true = (x, y, th)
        px, py, pth = self.true
        c, s = math.cos(pth), math.sin(pth)
        dx, dy = x - px, y - py
        bx, by = c * dx + s * dy, -s * dx + c * dy  # the step's translation in the base frame
        dist, dth = math.hypot(bx, by), th - pth
        bx, by = self.scale * bx, self.scale * by
        if spec.random_walk_per_metre and dist > 0.0:
            n = rng.standard_normal(2) * (spec.random_walk_per_metre * math.sqrt(dist))
            bx, by = bx + float(n[0]), by + float(n[1])
        dth_hat = self.yaw_scale * dth + spec.yaw_drift_per_metre * dist
        if spec.random_walk_per_radian and dth:
            dth_hat += float(rng.standard_normal()) * spec.random_walk_per_radian * math.sqrt(abs(dth))
        ce, se = math.cos(b[2]), math.sin(b[2])
        b[0] += ce * bx - se * by
        b[1] += se * bx + ce * by
        b[2] += dth_hat
        self.true = (x, y, th)
        r = self.reading
        r[0], r[1], r[2] = b
        if spec.noise_position:
            r[:2] += rng.standard_normal(2) * spec.noise_position
        if spec.noise_yaw:
            r[2] += float(rng.standard_normal()) * spec.noise_yaw
        # the velocity the belief implies: the base-frame velocity scaled, turned by the believed heading
        vx, vy, vth = float(v[i0]), float(v[i1]), float(v[i2])
        c, s = math.cos(th), math.sin(th)
        ux, uy = self.scale * (c * vx + s * vy), self.scale * (-s * vx + c * vy)
        ce, se = math.cos(b[2]), math.sin(b[2])
        q[i0], q[i1], q[i2] = r
        v[i0], v[i1] = ce * ux - se * uy, se * ux + ce * uy
        v[i2] = self.yaw_scale * vth + spec.yaw_drift_per_metre * math.hypot(vx, vy)
        self.yaw_error = th - float(r[2])

    def command(self, computed: np.ndarray, applied: np.ndarray) -> None:
        c, s = math.cos(self.yaw_error), math.sin(self.yaw_error)
        cx, cy, cth = computed.tolist()
        applied[0], applied[1], applied[2] = c * cx - s * cy, s * cx + c * cy, cth
