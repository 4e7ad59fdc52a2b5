"""What an imperfection piece is: the class :class:`Piece`, the hooks it may act at (:data:`HOOKS`) and what it is
built from (:class:`RunContext`) or may change (:class:`ControlKnowledge`).

A piece declares, as class attributes, everything the loop needs to know of it; the loop reads these declarations
and never probes a piece for a method:

- ``hooks`` — the hooks of :data:`HOOKS` it acts at (each one a method it implements: checked when the class is
  made, so a declared hook it lacks, or a hook it implements but does not declare, is an error naming the class);
- ``stop_reasons`` — reason → what it means, the reasons its ``monitor`` may return (all abnormal); the loop's
  :data:`sim.loop.STOP_REASONS` holds them with its own;
- ``record_sources`` — the sampled fields of :data:`sim.record.schema.SAMPLED_FIELDS` it fills (each row copies
  :meth:`Piece.record_source`'s live array; without the piece the loop records its own default there);
- ``fused_hooks`` — the hooks of its ``hooks`` (of :data:`FUSABLE_HOOKS`) that it can also run inside the impedance
  step's compiled calls (the step's fast path, :class:`sim.fused_step.FusedStep`): for each one ``h`` it implements
  ``fuse_h``, which binds its compiled version into the layer (the same operations, the same bits).

A piece is made by its classmethod :meth:`Piece.build` from the run's imperfections and :class:`RunContext` (None
when its description is off, so that the ideal run takes exactly the ideal path); the registry
:data:`sim.pieces.PIECES` lists the piece classes in the order they are built and chained.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import ClassVar

import mujoco
import numpy as np
import pinocchio as pin

from coopsim.errors import CoopsimError
from coopsim.scenario.imperfections import Imperfections
from sim.impedance.layer import ImpedanceLayer
from sim.plant import Plant
from sim.record.schema import SAMPLED_FIELDS

#: hook → the stage it runs at and its signature, in the order of the step (sim.stages). In-place hooks write their
#: second array; pieces declaring one hook are chained in the registry's order through buffers between them.
HOOKS: Mapping[str, str] = MappingProxyType({
    "prepare_model": "build, once: prepare_model(model: MjModel) — change the run's MuJoCo model copy",
    "prepare_control": "build, once: prepare_control(control: ControlKnowledge) — change what the controller knows",
    "sense_state": "sense: sense_state(q, v) — the layer's Pinocchio q (nq,), v (nv,) → what the controller "
                   "believes (the platform law then reads the believed pose too)",
    "sense": "sense: sense(raw, out) — the wrist readings (N, 6) [N, N·m] → what the controller reads (N, 6)",
    "command": "platform: command(computed, applied) — the law's velocity command (3,) [m/s, rad/s] → the servo's",
    "actuate": "actuate: actuate(computed, applied) — the computed arm torques (ΣJ,) [N·m] → the motors'",
    "disturb": "actuate, before physics step k < the last: disturb(k) — a push, a model parameter set from the "
               "last step's forces",
    "monitor": "monitor, every CHECK_EVERY steps: monitor(k) -> str | None — one of the piece's stop_reasons ends "
               "the run (with its stop_message); while its holding is True the controller's checks are off",
})


#: hook → what the piece's ``fuse_<hook>`` binds into the impedance step's compiled calls instead
FUSABLE_HOOKS: Mapping[str, str] = MappingProxyType({
    "sense_state": "fuse_sense_state(layer) — its compiled sense in place of the kernel's "
                   "(ImpedanceLayer.bind_state_kernel: the gather of q, v, its update, the bases' acceleration)",
    "command": "fuse_command(layer, computed, applied) — its compiled command after the bound platform law "
               "(ImpedanceLayer.bind_platform_turn: the law's computed (3B,) turned into applied (3B,))",
})


class PieceDeclarationError(CoopsimError, TypeError):
    """A piece class's declarations (``hooks``, ``stop_reasons``, ``record_sources``) do not match what it
    implements, or a piece broke them at run time."""


@dataclass(frozen=True)
class RunContext:
    """What an imperfection's piece is built from: the run's ``plant``, its MuJoCo ``model`` copy and ``data``, its
    random generator ``rng`` (every draw of a run comes from it), the step ``dt`` [s] and the scenario's ``name``."""

    plant: Plant
    model: mujoco.MjModel
    data: mujoco.MjData
    rng: np.random.Generator
    dt: float
    name: str


@dataclass
class ControlKnowledge:
    """What the arms' controller knows of the plant, which a piece may make wrong before the run: its Pinocchio
    ``pin_model``, the ``payload_mass`` [kg] it feeds forward, whether it knows the base's acceleration; and what
    was drawn (``link_mass_factors``, for the record)."""

    pin_model: pin.Model
    payload_mass: float
    platform_acceleration_known: bool = True
    link_mass_factors: np.ndarray | None = None


class Piece:
    """An imperfection's engine side (see the module docstring). The hook methods here are documented no-ops that
    the step never calls: a stage calls only the hooks a piece declares, which it must implement."""

    hooks: ClassVar[frozenset[str]] = frozenset()
    """The hooks of :data:`HOOKS` this piece acts at."""
    stop_reasons: ClassVar[Mapping[str, str]] = MappingProxyType({})
    """Stop reason → what it means: what ``monitor`` may return (abnormal ends)."""
    record_sources: ClassVar[tuple[str, ...]] = ()
    """The sampled record fields this piece fills (:meth:`record_source` gives each one's live array)."""
    fused_hooks: ClassVar[frozenset[str]] = frozenset()
    """The hooks of :attr:`hooks` it can run in the impedance step's compiled calls (:data:`FUSABLE_HOOKS`)."""
    stop_message: str = ""
    """Why the piece's ``monitor`` stopped the run (read when it returns a stop reason)."""

    def __init_subclass__(cls, **kwargs) -> None:
        super().__init_subclass__(**kwargs)
        _check_declarations(cls)

    @classmethod
    def build(cls, imp: Imperfections, ctx: RunContext) -> Piece | None:
        """The piece of ``imp`` for the run of ``ctx``; None when its description is off."""
        raise NotImplementedError(f"{cls.__name__}.build")

    def prepare_model(self, model: mujoco.MjModel) -> None:
        """Build, once: change the run's MuJoCo ``model`` copy (before the run's first ``mj_forward``)."""

    def prepare_control(self, control: ControlKnowledge) -> None:
        """Build, once: change what the controller knows (``control``, in place)."""

    def sense_state(self, q: np.ndarray, v: np.ndarray) -> None:
        """Sense stage: the layer's Pinocchio ``q``, ``v`` (just copied from MuJoCo) → what the controller believes,
        in place."""

    def sense(self, raw: np.ndarray, out: np.ndarray) -> None:
        """Sense stage: the wrist readings ``raw`` (N, 6) [N, N·m] (sensor frame) → what the controller reads,
        into ``out`` (N, 6)."""

    def command(self, computed: np.ndarray, applied: np.ndarray) -> None:
        """Platform stage: the law's velocity command ``computed`` (3,) [m/s, m/s, rad/s] (world) → the servo's,
        into ``applied`` (3,)."""

    def fuse_sense_state(self, layer: ImpedanceLayer) -> None:
        """Fast path, once: bind the compiled ``sense_state`` into ``layer`` (the stage then makes no call of it)."""

    def fuse_command(self, layer: ImpedanceLayer, computed: np.ndarray, applied: np.ndarray) -> None:
        """Fast path, once: bind the compiled ``command`` from the law's ``computed`` (3B,) into ``applied`` (3B,)
        into ``layer``'s compiled tail (the stage then makes no call of it)."""

    def actuate(self, computed: np.ndarray, applied: np.ndarray) -> None:
        """Actuate stage: the computed arm torques (ΣJ,) [N·m] → the motors', into ``applied``."""

    def disturb(self, k: int) -> None:
        """Before physics step ``k`` (after the actuate stage; not after the last row)."""

    def monitor(self, k: int) -> str | None:
        """Monitor stage, every :data:`~sim.stages.CHECK_EVERY` steps at step ``k``: one of :attr:`stop_reasons`
        to end the run (its :attr:`stop_message` says why), else None."""
        return None

    @property
    def holding(self) -> bool:
        """The piece holds the team (e.g. braked after a safety stop): the monitor stage then skips the controller's
        checks — joint range, tracking, settling. Only a piece declaring ``monitor`` may say so."""
        return False

    def record_source(self, field: str) -> np.ndarray | Callable[[], np.ndarray]:
        """The live array (or a callable returning it) the record copies at each row for ``field``, one of
        :attr:`record_sources`, of the field's row shape."""
        raise KeyError(f"{type(self).__name__} records no field {field!r}; it records {list(self.record_sources)}")


_SAMPLED = tuple(f.name for f in SAMPLED_FIELDS)


def _overrides(cls: type, name: str) -> bool:
    """Whether ``cls`` (or a base below :class:`Piece`) defines ``name`` itself."""
    return any(name in vars(c) for c in cls.__mro__[:cls.__mro__.index(Piece)])


def _check_declarations(cls: type[Piece]) -> None:
    """Check (and freeze) a piece class's declarations against what it implements; raises
    :class:`PieceDeclarationError` naming the class, what was wrong and the options."""
    name = cls.__name__
    hooks = cls.hooks
    if isinstance(hooks, str) or not all(isinstance(h, str) for h in hooks):
        raise PieceDeclarationError(f"{name}.hooks must be a set of hook names; received {hooks!r}")
    cls.hooks = hooks = frozenset(hooks)
    unknown = sorted(hooks - set(HOOKS))
    if unknown:
        raise PieceDeclarationError(f"{name}.hooks: unknown hook(s) {unknown}; the hooks: {', '.join(HOOKS)}")
    implemented = {h for h in HOOKS if _overrides(cls, h)}
    if implemented != hooks:
        raise PieceDeclarationError(
            f"{name}: its hooks must be the hook methods it implements; declared but not implemented: "
            f"{sorted(hooks - implemented)}, implemented but not declared: {sorted(implemented - hooks)}")
    if not _overrides(cls, "build"):
        raise PieceDeclarationError(f"{name} must define the classmethod build(imp, ctx) -> {name} | None")

    reasons = cls.stop_reasons
    if not isinstance(reasons, Mapping) or not all(isinstance(r, str) and r.isidentifier() and isinstance(m, str)
                                                   and m for r, m in reasons.items()):
        raise PieceDeclarationError(f"{name}.stop_reasons must map each reason (an identifier) to what it means "
                                    f"(a sentence); received {reasons!r}")
    cls.stop_reasons = MappingProxyType(dict(reasons))
    if bool(reasons) != ("monitor" in hooks):
        raise PieceDeclarationError(f"{name}: a piece declares stop_reasons exactly when it declares the hook "
                                    f"'monitor' (which returns them); received hooks {sorted(hooks)}, "
                                    f"stop_reasons {sorted(reasons)}")

    fused = cls.fused_hooks
    if isinstance(fused, str) or not all(isinstance(h, str) for h in fused):
        raise PieceDeclarationError(f"{name}.fused_hooks must be a set of hook names; received {fused!r}")
    cls.fused_hooks = fused = frozenset(fused)
    if not fused <= hooks & set(FUSABLE_HOOKS):
        raise PieceDeclarationError(f"{name}.fused_hooks: {sorted(fused - (hooks & set(FUSABLE_HOOKS)))} — expected "
                                    f"hooks it declares among {', '.join(FUSABLE_HOOKS)}; its hooks: {sorted(hooks)}")
    binders = {h for h in FUSABLE_HOOKS if _overrides(cls, f"fuse_{h}")}
    if binders != fused:
        raise PieceDeclarationError(
            f"{name}: its fused_hooks must be the hooks whose fuse_<hook> it implements; declared but not "
            f"implemented: {sorted(fused - binders)}, implemented but not declared: {sorted(binders - fused)}")

    fields = cls.record_sources
    if isinstance(fields, str) or not all(isinstance(f, str) for f in fields):
        raise PieceDeclarationError(f"{name}.record_sources must be a tuple of field names; received {fields!r}")
    cls.record_sources = fields = tuple(fields)
    wrong = [f for f in fields if f not in _SAMPLED]
    if wrong or len(set(fields)) != len(fields):
        raise PieceDeclarationError(f"{name}.record_sources: {wrong or fields} — expected distinct sampled fields "
                                    f"of sim.record.schema: {', '.join(_SAMPLED)}")

    defined = _overrides(cls, "record_source")
    if defined != bool(fields):
        raise PieceDeclarationError(f"{name}: a piece defines record_source exactly when its record_sources names "
                                    f"a field; received record_sources {fields!r} and record_source "
                                    f"{'defined' if defined else 'not defined'}")
    if _overrides(cls, "holding") and "monitor" not in hooks:
        raise PieceDeclarationError(f"{name}: only a piece declaring the hook 'monitor' may define holding; "
                                    f"received hooks {sorted(hooks)}")
