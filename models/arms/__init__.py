"""Arm models behind one small interface, found through one registry (:data:`ARMS`, :func:`get_arm`).

An arm model adds one arm to an ``MjSpec`` under a parent body (the platform) and names what the rest of coopsim
reads, with ``prefix`` = ``"arm{k}_"``:

    bodies     {prefix}base, {prefix}link1..J, {prefix}tool (the tool beyond the F/T sensor, carrying its own mass)
    joints     {prefix}j1..J (hinges, limited; ranges in degrees: the scene's ``compiler.degree`` is true)
    actuators  {prefix}j1..J_motor (torque motors on the joints, gear 1, ctrlrange = ± the torque limit [N·m])
    sites      {prefix}wrist (the F/T sensor, at the tool body's origin, the flange) and {prefix}ee (the grip point,
               at (0, 0, ``tool_length``) in the tool frame, on the last joint's axis)
    sensors    {prefix}wrist_force, {prefix}wrist_torque (force and torque sensors at the wrist site)

The tool frame's z axis is the last joint's axis pointing out of the flange, so that a grip point on it lets the
object's passive yaw hinge take the formation's rotation. At home every tool points down with its x axis towards the
arm's base (``models.layout``); ``posture`` is the null-space target of the home IK (a hint: elbow up, away from the
limits). Geoms collide with the floor only (``contype`` 2, ``conaffinity`` 1).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco

from coopsim.errors import ConfigError


@dataclass(frozen=True)
class ArmModel:
    """One arm model: how to add it to a scene, and what the scene builder needs to know of it."""

    name: str
    description: str
    n_joints: int
    posture: tuple[float, ...]
    """Null-space target of the home IK [rad] (J,)."""
    tool_length: float
    """Flange (wrist site) to the grip point along the tool's z axis [m]."""
    add: Callable[[mujoco.MjSpec, mujoco.MjsBody, str, list, list], mujoco.MjsBody]
    """``add(spec, parent, prefix, pos, quat)`` adds the arm with its base at pos/quat in ``parent``; returns the tool."""


def _lwr() -> ArmModel:
    from models.arms import lwr

    return lwr.ARM


def _panda() -> ArmModel:
    from models.arms import panda

    return panda.ARM


#: arm model name → loader (modules are imported on first use)
ARMS: dict[str, Callable[[], ArmModel]] = {"lwr": _lwr, "panda": _panda}


def get_arm(name: str) -> ArmModel:
    """The arm model named ``name``; ConfigError listing the available models if unknown."""
    if name not in ARMS:
        raise ConfigError(f"unknown arm model {name!r}; available arm models: {', '.join(ARMS)}")
    return ARMS[name]()
