"""The imperfections' engine side: one piece per imperfection, each a :class:`~sim.pieces.base.Piece` acting at the
step's stages (:mod:`sim.stages`) through the hooks it declares, found through one registry (:data:`PIECES`); their
descriptions (frozen, validated, off by default) are :mod:`coopsim.scenario.imperfections`.

This package owns the piece interface (:mod:`sim.pieces.base`), one module per imperfection — ``sensor``,
``torque_delay``, ``platform_servo``, ``pushes``, ``friction`` (constant and load-dependent), ``model_error``,
``safety``, ``grasp``, ``localisation`` (each base's, and the shared platform's odometry) — two helpers of compiled pieces (``compiled_rng``: the run's generator drawn in numba;
``cpython_math``: CPython's ``math.hypot`` in numba) and what the loop reads of the registry: :func:`build_pieces`,
the pieces' stop reasons (:class:`StopReasons`) and record sources (:func:`collect_record_sources`).

Adding an imperfection: its description in :mod:`coopsim.scenario.imperfections` (one dataclass and its ``TABLES``
entry), its piece (one module here: a :class:`Piece` subclass with its declarations and ``build``) and its line in
:data:`PIECES`. Nothing else: the loop reads the piece's hooks, stop reasons and record sources from its class.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from types import MappingProxyType

import numpy as np

from coopsim.errors import ConfigError
from coopsim.scenario.imperfections import Imperfections
from sim.pieces.base import HOOKS, ControlKnowledge, Piece, PieceDeclarationError, RunContext
from sim.pieces.friction import FrictionPiece, LoadFrictionPiece
from sim.pieces.grasp import GraspSlipPiece
from sim.pieces.localisation import LocalisationPiece
from sim.pieces.model_error import ModelErrorPiece
from sim.pieces.platform_servo import PlatformServoPiece
from sim.pieces.pushes import PushPiece
from sim.pieces.safety import SafetyPiece
from sim.pieces.sensor import SensorPiece
from sim.pieces.torque_delay import TorqueDelayPiece

#: an imperfection's name → its piece class; built, and chained at a stage, in this order (which is also the order
#: of their random draws at build time)
PIECES: Mapping[str, type[Piece]] = MappingProxyType({
    "model": ModelErrorPiece,
    "sensor": SensorPiece,
    "localisation": LocalisationPiece,  # each base's, and the shared platform's odometry (its one-base case)
    "actuation": TorqueDelayPiece,
    "friction": FrictionPiece,
    "load_friction": LoadFrictionPiece,  # after friction: its base is friction's grip_coulomb
    "grasp": GraspSlipPiece,
    "platform": PlatformServoPiece,
    "pushes": PushPiece,
    "safety": SafetyPiece,  # last: it sees the torques and the base command that reach the motors
})


def build_pieces(imp: Imperfections, ctx: RunContext) -> tuple[Piece, ...]:
    """The pieces of every active imperfection of ``imp``, in :data:`PIECES`' order."""
    pieces = []
    for name, cls in PIECES.items():
        if not (isinstance(cls, type) and issubclass(cls, Piece)):
            raise PieceDeclarationError(f"PIECES[{name!r}] must be a sim.pieces.Piece subclass; received {cls!r}")
        piece = cls.build(imp, ctx)
        if piece is not None and not isinstance(piece, cls):
            raise PieceDeclarationError(f"{cls.__name__}.build must return an instance of {cls.__name__} or None; "
                                        f"received {type(piece).__name__}")
        if piece is not None:
            pieces.append(piece)
    return tuple(pieces)


class StopReasons(Mapping[str, bool]):
    """Stop reason → abnormal?: the loop's ``own`` reasons and every piece class's of :data:`PIECES` (abnormal),
    read from the registry when asked, so that a piece's reason needs no edit where the table is kept. A piece's
    reason that is one of the loop's is an error naming the piece."""

    def __init__(self, own: Mapping[str, bool]) -> None:
        self._own = MappingProxyType(dict(own))

    def _merged(self) -> dict[str, bool]:
        out = dict(self._own)
        for cls in PIECES.values():
            for reason in cls.stop_reasons:
                if reason in self._own:
                    raise PieceDeclarationError(f"{cls.__name__}.stop_reasons: {reason!r} is one of the loop's own "
                                                f"({', '.join(self._own)}); choose another name")
                out[reason] = True
        return out

    def __getitem__(self, reason: str) -> bool:
        merged = self._merged()
        if reason not in merged:
            raise KeyError(f"unknown stop reason {reason!r}; the reasons: {', '.join(merged)}")
        return merged[reason]

    def __iter__(self) -> Iterator[str]:
        return iter(self._merged())

    def __len__(self) -> int:
        return len(self._merged())


def collect_record_sources(pieces: Sequence[Piece]) -> dict[str, np.ndarray | Callable[[], np.ndarray]]:
    """Field → live source of every record field the ``pieces`` declare they fill (``record_sources``), to replace
    the loop's default for it; two pieces filling one field is an error naming both."""
    out, owner = {}, {}
    for piece in pieces:
        for field in piece.record_sources:
            if field in owner:
                raise ConfigError(f"record field {field!r} is filled by two pieces: {type(owner[field]).__name__} "
                                  f"and {type(piece).__name__}; one imperfection may fill a field")
            source = piece.record_source(field)
            if not (isinstance(source, np.ndarray) or callable(source)):
                raise PieceDeclarationError(f"{type(piece).__name__}.record_source({field!r}) must return an array "
                                            f"or a callable; received {type(source).__name__}")
            out[field], owner[field] = source, piece
    return out


__all__ = ["HOOKS", "PIECES", "ControlKnowledge", "FrictionPiece", "GraspSlipPiece", "LoadFrictionPiece",
           "LocalisationPiece", "ModelErrorPiece", "Piece", "PieceDeclarationError", "PlatformServoPiece", "PushPiece",
           "RunContext", "SafetyPiece", "SensorPiece", "StopReasons", "TorqueDelayPiece", "build_pieces",
           "collect_record_sources", "describe_stop_reasons"]
