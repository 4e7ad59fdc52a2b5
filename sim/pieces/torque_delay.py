"""Torques applied late (:class:`~coopsim.scenario.imperfections.TorqueDelay`): at the actuate stage the motors get
τ_applied,k = τ_computed,k−d, and until the first computed torque arrives the home keyframe's holding torques."""

from __future__ import annotations

import numpy as np

from coopsim.scenario.imperfections import Imperfections, TorqueDelay
from sim.pieces.base import Piece, RunContext


class TorqueDelayPiece(Piece):
    """Holds computed torques ``delay_steps`` steps before they reach the motors; until the first arrives the motors
    hold ``initial`` (ΣJ,) [N·m]."""

    hooks = frozenset({"actuate"})

    def __init__(self, spec: TorqueDelay, initial: np.ndarray) -> None:
        self.delay = spec.delay_steps
        self.ring = np.zeros((self.delay + 1, np.size(initial)))
        self.initial = np.asarray(initial, dtype=float).copy()
        self.count = 0

    @classmethod
    def build(cls, imp: Imperfections, ctx: RunContext) -> TorqueDelayPiece | None:
        if not imp.actuation.active:
            return None
        plant = ctx.plant
        return cls(imp.actuation, plant.model.key_ctrl[plant.scene.ids.home_key_id][plant.arm_actuators])

    def actuate(self, computed: np.ndarray, applied: np.ndarray) -> None:
        d = self.delay
        self.ring[self.count % (d + 1)] = computed
        self.count += 1
        applied[:] = self.ring[(self.count - 1 - d) % (d + 1)] if self.count > d else self.initial
