"""Arm models behind one small interface (:mod:`models.arms.interface`), found through one registry (:data:`ARMS`,
:func:`get_arm`).

Two kinds of arm model: the hand-written LWR-like arm (:mod:`models.arms.lwr`), and URDF arms, each one table of
:mod:`models.arms.urdf_arm` (the built-ins' in ``builtin_arms.toml``; a scenario file's own in ``[arms.<name>]``).
Each one's module is loaded on first use. The interface's names are re-exported here, where the scene builder and
the objects import them.
"""

from __future__ import annotations

import functools
from collections.abc import Callable

from coopsim.errors import ConfigError
from models.arms.catalog import BUILTIN_TABLES, read_builtin_tables
from models.arms.interface import (
    ROBOT_CONAFFINITY,
    ROBOT_CONTYPE,
    ArmModel,
    add_driven_joint,
    add_wrist_and_grip,
    build_standalone_spec,
    set_body_inertia,
)

__all__ = ["ARMS", "ROBOT_CONAFFINITY", "ROBOT_CONTYPE", "ArmModel", "add_driven_joint", "add_wrist_and_grip",
           "build_standalone_spec", "get_arm", "set_body_inertia"]


def _lwr() -> ArmModel:
    from models.arms import lwr

    return lwr.ARM


@functools.cache
def _builtin_urdf_arm(name: str) -> ArmModel:
    from models.arms.urdf_arm import build_urdf_arm_spec, make_urdf_arm_model

    return make_urdf_arm_model(build_urdf_arm_spec(name, read_builtin_tables()[name], BUILTIN_TABLES.parent))


#: arm model name → loader: the hand-written LWR-like arm, and the URDF arms of ``builtin_arms.toml`` (each one table
#: of :mod:`models.arms.urdf_arm`, read on first use)
ARMS: dict[str, Callable[[], ArmModel]] = {
    "lwr": _lwr, **{name: functools.partial(_builtin_urdf_arm, name) for name in read_builtin_tables()}
}


def get_arm(name: str, custom_arms: tuple = ()) -> ArmModel:
    """The arm model named ``name``: one of ``custom_arms`` (:class:`models.arms.urdf_arm.UrdfArmSpec`, a scenario's
    own ``[arms.<name>]`` tables) or of :data:`ARMS`; ConfigError listing both if unknown."""
    for arm_spec in custom_arms:
        if arm_spec.name == name:
            from models.arms.urdf_arm import make_urdf_arm_model

            return make_urdf_arm_model(arm_spec)
    if name not in ARMS:
        own = f"; the scenario's own arms: {', '.join(a.name for a in custom_arms)}" if custom_arms else ""
        raise ConfigError(f"unknown arm model {name!r}; available arm models: {', '.join(ARMS)}{own}")
    return ARMS[name]()
