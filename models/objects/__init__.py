"""Object kinds behind one small interface, found through one registry (:data:`OBJECTS`, :func:`get_object_kind`).

A kind is one module (``bar``, ``plate``, ``box``) holding one :class:`ObjectKind`: its MJCF (bodies, geoms, mass
and inertia, its own joints), its default mass and dimensions, how many arms hold it, which formation edges are rigid
and where the ground truth of its internal force is. The scene builder (:mod:`models.build`) does what every kind
shares, so that a kind never repeats it:

- the object frame: origin at grip 1, z up, x towards grip 2 (a yaw only); the grip points and the tools' axes are
  handed to the kind in that frame (:class:`GripFrame`);
- the root body ``{kind}`` on arm 1's grip point through the passive hinge ``{kind}_arm1_yaw`` (about the object's
  vertical), and at every other arm k the grip body ``{kind}_armK_grip`` (hinge ``{kind}_armK_yaw``) tied to the
  object by two connects ``{kind}_armK_connect_a``/``_b``: passive joints closing the loop, as for the bar;
- the scene wrapper (:mod:`sim.scene`) finds the object by the kind's name and its joints by these names plus the
  kind's ``passive_joints``.

An :class:`ObjectSpec` is one object: a kind, its mass and its dimensions (each kind lists its own, with defaults).
"""

from __future__ import annotations

import importlib
import itertools
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from coopsim.checks import check_number, check_table, read_table
from coopsim.errors import ConfigError
from models.arms import ROBOT_CONAFFINITY, ROBOT_CONTYPE

if TYPE_CHECKING:
    import mujoco

OBJECT_RGBA = (0.2, 0.7, 0.3, 1.0)
OBJECT_CONTYPE, OBJECT_CONAFFINITY = ROBOT_CONTYPE, ROBOT_CONAFFINITY
"""Object geoms collide with the floor only, like the arms'."""


@dataclass(frozen=True)
class GripFrame:
    """What a kind is built from, in the object frame: the grip points ``points`` (N, 3) [m] (grip 1 at the origin)
    and each tool's z axis ``tool_axes`` (N, 3) at home (pointing into the object)."""

    points: np.ndarray
    tool_axes: np.ndarray


@dataclass(frozen=True)
class ObjectKind:
    """One kind of carried object (see the module docstring)."""

    name: str
    description: str
    default_mass: float
    """[kg]"""
    dims: tuple[tuple[str, float, str], ...]
    """Its own dimensions: (name, default [m], what it is)."""
    arms: tuple[int, int | None]
    """The fewest and most arms that hold it (None: no upper bound)."""
    add: Callable[[mujoco.MjSpec, mujoco.MjsBody, GripFrame, ObjectSpec], tuple[mujoco.MjsBody, np.ndarray]]
    """``add(spec, root, frame, obj)`` fills the root body (already on grip 1, with its yaw hinge) and returns the
    body that carries the closures of arms 2..N and their grip points in that body's frame (N, 3)."""
    passive_joints: tuple[str, ...] = ()
    """The object's own joints besides the grip hinges (the bar's ``bar_axial``)."""
    gauge_joint: str | None = None
    """A spring-damper joint whose force k q + c q̇ is the ground truth of the internal force along edge (0, 1) (the
    bar's); None: the truth is the internal part of the closures' constraint forces (``sim.scene``)."""
    rigid_edges: Callable[[int], tuple[tuple[int, int], ...]] = lambda n: tuple(itertools.combinations(range(n), 2))
    """The rigid formation edges of N grips (default: every pair)."""
    arms_message: str = ""
    """Why the arm count is what it is (for the error)."""

    def check_arm_count(self, n_arms: int, where: str) -> None:
        low, high = self.arms
        if n_arms < low or (high is not None and n_arms > high):
            expected = f"exactly {low}" if low == high else f"at least {low}" if high is None else f"{low}..{high}"
            raise ConfigError(f"{where}: a {self.name} is held by {expected} arms; received {n_arms}"
                              + (f" ({self.arms_message})" if self.arms_message else ""))

    def default_dims(self) -> dict[str, float]:
        return {name: default for name, default, _ in self.dims}


#: object kind name → module holding its ``KIND`` (imported on first use)
OBJECTS: Mapping[str, str] = {"bar": "models.objects.bar", "plate": "models.objects.plate", "box": "models.objects.box"}
OBJECT_KINDS = tuple(OBJECTS)


def get_object_kind(name: str) -> ObjectKind:
    """The object kind ``name``; ConfigError listing the kinds if unknown."""
    if name not in OBJECTS:
        raise ConfigError(f"object.kind: unknown object kind {name!r}; options: {', '.join(OBJECTS)}")
    return importlib.import_module(OBJECTS[name]).KIND


@dataclass(frozen=True)
class ObjectSpec:
    """One carried object: a ``kind`` of :data:`OBJECTS`, its ``mass`` [kg] (None: the kind's default) and its
    dimensions ``dims`` by name [m] (those not given: the kind's defaults; stored as (name, value) pairs in the
    kind's order)."""

    kind: str
    mass: float | None = None
    dims: Mapping[str, float] | tuple = ()

    def __post_init__(self) -> None:
        kind = get_object_kind(self.kind)
        mass = kind.default_mass if self.mass is None else self.mass
        object.__setattr__(self, "mass", check_number(mass, "object.mass", 0.0, strict=True))
        given = dict(self.dims)
        unknown = sorted(set(given) - set(kind.default_dims()))
        if unknown:
            raise ConfigError(f"object: unknown dimension(s) {', '.join(map(repr, unknown))} of a {self.kind}; its "
                              f"dimensions: {', '.join(f'{n} ({doc})' for n, _, doc in kind.dims) or 'none'}")
        dims = {**kind.default_dims(), **given}
        object.__setattr__(self, "dims", tuple(
            (name, check_number(dims[name], f"object.{name}", 0.0, strict=True)) for name, _, _ in kind.dims))

    def dim(self, name: str) -> float:
        """The dimension ``name`` [m]."""
        return dict(self.dims)[name]


def list_object_fields() -> tuple[str, ...]:
    """The keys of a scenario's ``[object]`` table: kind, mass, grasp_points and every kind's dimensions."""
    dims = dict.fromkeys(name for kind in OBJECTS for name, _, _ in get_object_kind(kind).dims)
    return ("kind", "mass", "grasp_points", *dims)


def build_object_spec(table: Mapping, current: ObjectSpec | None) -> ObjectSpec | None:
    """The object of a scenario's ``[object]`` table (without ``grasp_points``) over ``current``: ``kind = "none"``
    is no object; a table of the current kind changes only what it gives; a new kind starts from its defaults."""
    kind_name = check_table(table, "object").get("kind", current.kind if current is not None else "none")
    if kind_name == "none":
        return None
    if kind_name not in OBJECTS:
        raise ConfigError(f"object.kind: unknown object kind {kind_name!r}; options: {', '.join(OBJECTS)}, none")
    kind = get_object_kind(kind_name)
    values = read_table(table, ("kind", "mass", "grasp_points", *kind.default_dims()), "object",
                        note=f"for a {kind_name}")
    values.pop("kind", None)
    same = current is not None and current.kind == kind_name
    mass = values.pop("mass", current.mass if same else None)
    dims = {**(dict(current.dims) if same else {}), **values}
    return ObjectSpec(kind_name, mass, dims)
