"""The wrist sensors' imperfections (:class:`~coopsim.scenario.imperfections.SensorModel`): at the sense stage,
MuJoCo's reading r (N, 6) [N, N·m] → what the controller reads,

    x_k = r_k + b + n_k,  n_k ~ N(0, diag(σ²))          (bias, white noise per axis)
    y_k = y_{k−1} + α (x_k − y_{k−1}),  α = Δt/(τ + Δt)   (first-order low-pass, y_0 = x_0)
    out_k = y_{k−d}                                       (d steps old; the first reading held until then)
"""

from __future__ import annotations

import numpy as np

from coopsim.scenario.imperfections import Imperfections, SensorModel
from sim.pieces.base import Piece, RunContext


class SensorPiece(Piece):
    """Writes the controller's reading (N, 6) from the raw one each step; in-place arithmetic on preallocated
    buffers (a few µs per step)."""

    hooks = frozenset({"sense"})

    def __init__(self, spec: SensorModel, n: int, dt: float, rng: np.random.Generator) -> None:
        self.rng, self.n = rng, n
        self.sigma = np.tile(np.r_[np.full(3, spec.noise_force), np.full(3, spec.noise_torque)], (n, 1))
        self.noisy = bool(spec.noise_force or spec.noise_torque)
        self.bias = np.tile(np.r_[spec.bias_force, spec.bias_torque], (n, 1))
        self.alpha = dt / (spec.filter_time_constant + dt) if spec.filter_time_constant else 1.0
        self.filtered = bool(spec.filter_time_constant)
        self.state = np.zeros((n, 6))
        self.started = False
        self.delay = spec.delay_steps
        self.ring = np.zeros((self.delay + 1, n, 6))
        self.count = 0
        self.x = np.zeros((n, 6))
        self.noise = np.zeros((n, 6))
        self.diff = np.zeros((n, 6))

    @classmethod
    def build(cls, imp: Imperfections, ctx: RunContext) -> SensorPiece | None:
        return cls(imp.sensor, ctx.plant.n_robots, ctx.dt, ctx.rng) if imp.sensor.active else None

    def sense(self, raw: np.ndarray, out: np.ndarray) -> None:
        x = self.x
        np.add(raw, self.bias, out=x)
        if self.noisy:
            self.rng.standard_normal(out=self.noise)
            self.noise *= self.sigma
            x += self.noise
        if self.filtered:
            if not self.started:  # the filter starts at the first reading (no start-up transient from zero)
                self.state[:] = x
                self.started = True
            else:
                np.subtract(x, self.state, out=self.diff)
                self.diff *= self.alpha
                self.state += self.diff
            x = self.state
        if not self.delay:
            out[:] = x
            return
        d1 = self.delay + 1
        self.ring[self.count % d1] = x
        self.count += 1
        # the reading of `delay` steps ago (the first one held until as many have come in)
        out[:] = self.ring[max(self.count - 1 - self.delay, 0) % d1]
