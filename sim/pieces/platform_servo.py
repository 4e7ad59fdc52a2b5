"""A base that cannot follow its command (:class:`~coopsim.scenario.imperfections.PlatformModel`): at the platform
stage, per axis i of the law's velocity command c (3,) [m/s, m/s, rad/s],

    Δv = clip(α (c_i − v_i), ±a_max,i Δt),  α = Δt/(lag + Δt);   v_i ← clip(v_i + Δv, ±v_max,i)

and v goes to the servo.
"""

from __future__ import annotations

import math

import numpy as np

from coopsim.scenario.imperfections import Imperfections, PlatformModel
from sim.pieces.base import Piece, RunContext


class PlatformServoPiece(Piece):
    """Lag, acceleration limit and velocity limit between the platform law's command and the servo (three scalars:
    plain floats, cheaper than numpy on 3-vectors)."""

    hooks = frozenset({"command"})

    def __init__(self, spec: PlatformModel, dt: float) -> None:
        self.alpha = dt / (spec.lag + dt) if spec.lag else 1.0
        inf = math.inf
        self.vmax = (inf, inf, inf) if spec.max_velocity is None else tuple(spec.max_velocity)
        self.dvmax = (inf, inf, inf) if spec.max_acceleration is None else tuple(a * dt for a in spec.max_acceleration)
        self.v = [0.0, 0.0, 0.0]

    @classmethod
    def build(cls, imp: Imperfections, ctx: RunContext) -> PlatformServoPiece | None:
        return cls(imp.platform, ctx.dt) if imp.platform.active else None

    def command(self, computed: np.ndarray, applied: np.ndarray) -> None:
        a, v = self.alpha, self.v
        for i, c in enumerate(computed.tolist()):
            dv = a * (c - v[i])
            lim = self.dvmax[i]
            dv = lim if dv > lim else -lim if dv < -lim else dv
            w = v[i] + dv
            lim = self.vmax[i]
            v[i] = lim if w > lim else -lim if w < -lim else w
        applied[0], applied[1], applied[2] = v
