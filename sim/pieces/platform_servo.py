"""A base that cannot follow its command (:class:`~coopsim.scenario.imperfections.PlatformModel`): at the platform
stage, per axis i of each base's velocity command c (3B,: x [m/s], y [m/s], yaw [rad/s] per base, base-major),

    Δv = clip(α (c_i − v_i), ±a_max,i Δt),  α = Δt/(lag + Δt);   v_i ← clip(v_i + Δv, ±v_max,i)

and v goes to the servos. One spec acts on every base alike, or one spec per base (a sequence of B of them: a
base whose spec is off passes its command through).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from coopsim.errors import ConfigError
from coopsim.scenario.imperfections import Imperfections, PlatformModel
from sim.pieces.base import Piece, RunContext


class PlatformServoPiece(Piece):
    """Lag, acceleration limit and velocity limit between the platform law's commands and the servos (3 scalars per
    base: plain floats, cheaper than numpy on 3-vectors)."""

    hooks = frozenset({"command"})

    def __init__(self, spec: PlatformModel | Sequence[PlatformModel], dt: float, n_bases: int = 1) -> None:
        specs = (spec,) * n_bases if isinstance(spec, PlatformModel) else tuple(spec)
        if len(specs) != n_bases:
            raise ConfigError(f"imperfections.platform: expected one table (every base) or one per base "
                              f"({n_bases}); received {len(specs)}")
        inf = math.inf
        self.alpha, self.vmax, self.dvmax, self.through = [], [], [], []
        for sp in specs:
            on = sp.active
            self.through += [not on] * 3  # exactly the command (v + (c − v) may round off it)
            self.alpha += [dt / (sp.lag + dt) if on and sp.lag else 1.0] * 3
            self.vmax += [inf] * 3 if not on or sp.max_velocity is None else list(sp.max_velocity)
            self.dvmax += [inf] * 3 if not on or sp.max_acceleration is None else \
                [a * dt for a in sp.max_acceleration]
        self.v = [0.0] * (3 * n_bases)

    @classmethod
    def build(cls, imp: Imperfections, ctx: RunContext) -> PlatformServoPiece | None:
        spec = imp.platform  # one table (every base) or, where the scenario gives one per base, a sequence
        specs = (spec,) if isinstance(spec, PlatformModel) else tuple(spec)
        return cls(spec, ctx.dt, ctx.plant.n_bases) if any(s.active for s in specs) else None

    def command(self, computed: np.ndarray, applied: np.ndarray) -> None:
        v, alpha, dvmax, vmax, through = self.v, self.alpha, self.dvmax, self.vmax, self.through
        for i, c in enumerate(computed.tolist()):
            if through[i]:
                v[i] = c
                continue
            dv = alpha[i] * (c - v[i])
            lim = dvmax[i]
            dv = lim if dv > lim else -lim if dv < -lim else dv
            w = v[i] + dv
            lim = vmax[i]
            v[i] = lim if w > lim else -lim if w < -lim else w
        applied[:] = v
