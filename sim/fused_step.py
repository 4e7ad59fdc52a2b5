"""The step's fast path: which parts of the stages run inside the impedance step's compiled calls.

The step is the stages of :mod:`sim.stages` in their documented order — sense → control → impedance → platform →
actuate → record → physics — each its own call (the stage-by-stage step, :data:`STAGE_BY_STAGE`). Four parts of it
read and write only arrays that nothing else touches between the impedance step's compiled calls, so the fast path
(:class:`FusedStep`) runs them there instead of as calls of their own:

- ``state`` — Sense's gather of MuJoCo's q, v into Pinocchio's (``sim.impedance.kernels.sense``), when no sensor or state piece
  acts and the wrist sensors are contiguous in ``sensordata``;
- ``history`` — Record's per-step row of each edge's force difference and length and the bar's spring force
  (``sim.impedance.kernels.finish_step``), always;
- ``platform`` — the platform law of every base (``finish_step``), when no platform piece acts: the kernel
  gathers the bases' poses from Pinocchio's q of this step (MuJoCo's, or the believed ones a state piece wrote:
  what the platform stage reads), whether or not they are contiguous in ``qpos``;
- ``advance`` — the controller's Euler step of ξ_d, ξ_d ← ξ_d + Δt ξ̇_d, deferred from after ``mj_step`` to the
  next step's ``sense`` kernel, when no step hook reads ξ_d in between.

Each fused part does the same operations on the same arrays as its stage (tests/test_loop.py checks both steps give
the same record, bit for bit, for every built-in); the loop chooses once, in :meth:`FusedStep.choose`, and each
stage's ``bind(step)`` binds its part into the layer or returns its own call.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class FusedStep:
    """Which parts of the step run inside the impedance step's compiled calls (see the module docstring); all False
    is the stage-by-stage step."""

    state: bool = False
    history: bool = False
    platform: bool = False
    advance: bool = False

    @classmethod
    def choose(cls, *, state: bool, platform: bool, after_hooks: Sequence) -> FusedStep:
        """The fast path where it applies: ``state`` and ``platform`` say whether those stages have nothing standing
        between them and the kernels (:attr:`sim.stages.Sense.fusable`, :attr:`sim.stages.Platform.fusable`);
        ``after_hooks`` are the step hooks that read ξ_d after the physics step (any: the Euler step stays there)."""
        return cls(state=bool(state), history=True, platform=bool(platform), advance=not after_hooks)

    @property
    def parts(self) -> tuple[str, ...]:
        """The fused parts' names, in the step's order."""
        return tuple(name for name in ("state", "history", "platform", "advance") if getattr(self, name))


STAGE_BY_STAGE = FusedStep()
"""Every stage its own call: the reference the fast path is checked against."""
