"""Pushes on the object (:class:`~coopsim.scenario.imperfections.Push`, fixed or drawn by
:class:`~coopsim.scenario.imperfections.RandomPushes` from the run's generator): before each physics step k, the sum
over the active pushes (start ≤ k Δt < start + duration) of

    f,   τ + r × f,   r = p_body + R_body p − c_com   (the push's point p in the body's frame; world, about the com)

in the object's root body's ``xfrc_applied``; recorded as the field ``disturbance`` (6,) [N, N·m].
"""

from __future__ import annotations

import numpy as np

from coopsim.errors import ConfigError
from coopsim.scenario.imperfections import Imperfections, Push
from sim.pieces.base import Piece, RunContext


class PushPiece(Piece):
    """Writes the active pushes' wrench into ``xfrc_applied`` of the object's root body before each physics step
    (and zeros once a push ends); outside every push it does nothing."""

    hooks = frozenset({"disturb"})
    record_sources = ("disturbance",)

    def __init__(self, pushes: tuple[Push, ...], body: int, xfrc: np.ndarray, xpos: np.ndarray, xmat: np.ndarray,
                 xipos: np.ndarray, dt: float) -> None:
        self.pushes = pushes
        self.starts = [round(p.start / dt) for p in pushes]
        self.ends = [round((p.start + p.duration) / dt) for p in pushes]
        self.first, self.last = min(self.starts), max(self.ends)
        self.body, self.xfrc, self.xpos, self.xmat, self.xipos = body, xfrc, xpos, xmat, xipos
        self.wrench = np.zeros(6)  # the applied [f ; τ about the body's com] of the current step (world)
        self.on = False

    @classmethod
    def build(cls, imp: Imperfections, ctx: RunContext) -> PushPiece | None:
        pushes = (*imp.pushes, *imp.random_pushes.draw(ctx.rng))  # the random ones drawn from the run's generator
        if not pushes:
            return None
        body = ctx.plant.scene.ids.object_body_id
        if body is None:
            raise ConfigError(f"imperfections.pushes: scenario {ctx.name!r} has no object to push")
        d = ctx.data
        return cls(pushes, body, d.xfrc_applied, d.xpos, d.xmat, d.xipos, ctx.dt)

    def record_source(self, field: str) -> np.ndarray:
        return self.wrench

    def disturb(self, k: int) -> None:
        if k < self.first or k > self.last:
            return
        w = self.wrench
        w[:] = 0.0
        active = False
        for p, a, b in zip(self.pushes, self.starts, self.ends, strict=True):
            if a <= k < b:
                active = True
                f = np.asarray(p.force)
                R = self.xmat[self.body].reshape(3, 3)
                r = self.xpos[self.body] + R @ np.asarray(p.point) - self.xipos[self.body]  # lever about the com
                w[:3] += f
                w[3:] += np.asarray(p.torque) + np.cross(r, f)
        if active or self.on:
            self.xfrc[self.body] = w  # MuJoCo's xfrc_applied: force and torque at the body's com, world frame
        self.on = active
