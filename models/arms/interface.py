"""The arm interface: what an arm model is (:class:`ArmModel`) and the MJCF every arm model writes.

An arm model adds one arm to an ``MjSpec`` under a parent body (the platform) and names what the rest of coopsim
reads, with ``prefix`` = ``"arm{k}_"``:

    bodies     {prefix}base, {prefix}link1..J, {prefix}tool (the tool beyond the F/T sensor, carrying its own mass)
    joints     {prefix}j1..J (hinges, limited; ranges in degrees: the scene's ``compiler.degree`` is true)
    actuators  {prefix}j1..J_motor (torque motors on the joints, gear 1, ctrlrange = ± the torque limit [N·m])
    sites      {prefix}wrist (the F/T sensor, at the tool body's origin, the flange) and {prefix}ee (the grip point,
               at (0, 0, ``tool_length``) in the tool frame, on the last joint's axis)
    sensors    {prefix}wrist_force, {prefix}wrist_torque (force and torque sensors at the wrist site)

The tool frame's z axis is the last joint's axis pointing out of the flange, so that the grip point is on it. At home
the tool points as the layout says (``models.layout``: down with its x axis towards the arm's base by default);
``posture`` is the home IK's start and, for a redundant arm, its null-space target (a hint: elbow up, away from the
limits). Geoms collide with the floor only (``contype`` 2, ``conaffinity`` 1).

The arm models (:mod:`models.arms.lwr`, :mod:`models.arms.urdf_arm`) import this module, never their package, so
that the registry (:mod:`models.arms`) can load them. MuJoCo is imported inside the functions that write MJCF, not at
import: reading a scenario asks the registry for an arm's joints and posture, and loads no engine.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import mujoco

ROBOT_CONTYPE = 2
ROBOT_CONAFFINITY = 1
"""Arm (and object) geoms collide with the floor only: the floor has both bits, so that self- and arm-arm contacts
never disturb the physics the controller is tested on."""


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


def add_driven_joint(spec: mujoco.MjSpec, body: mujoco.MjsBody, name: str, axis, range_deg, armature: float,
                     damping: float, torque_limit: float) -> None:
    """A limited hinge ``name`` on ``body`` (range in degrees [deg], armature [kg·m²], damping [N·m·s/rad]) and its
    torque motor ``{name}_motor`` (gear 1, ctrlrange ± ``torque_limit`` [N·m])."""
    import mujoco  # only when an arm is built (the module docstring says why)

    joint = body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=list(axis), range=list(range_deg),
                           armature=armature, damping=damping)
    joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    act = spec.add_actuator(name=f"{name}_motor", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                            ctrlrange=[-torque_limit, torque_limit])
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE


def add_wrist_and_grip(spec: mujoco.MjSpec, tool: mujoco.MjsBody, prefix: str, tool_length: float) -> None:
    """The convention's sites and sensors on an arm's tool body: ``{prefix}wrist`` at its origin (the F/T sensor,
    force and torque sensors ``{prefix}wrist_force`` / ``_torque``) and the grip point ``{prefix}ee`` at
    (0, 0, ``tool_length``) [m]."""
    import mujoco

    tool.add_site(
        name=f"{prefix}wrist", pos=[0.0, 0.0, 0.0], size=[0.012, 0.0, 0.0], rgba=[0.1, 0.6, 1.0, 1.0]
    )
    tool.add_site(
        name=f"{prefix}ee", pos=[0.0, 0.0, tool_length], size=[0.012, 0.0, 0.0], rgba=[1.0, 0.1, 0.1, 1.0]
    )
    for kind, sensor_type in (
        ("force", mujoco.mjtSensor.mjSENS_FORCE),
        ("torque", mujoco.mjtSensor.mjSENS_TORQUE),
    ):
        spec.add_sensor(
            name=f"{prefix}wrist_{kind}",
            type=sensor_type,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"{prefix}wrist",
        )


def set_body_inertia(body: mujoco.MjsBody, mass: float, com, inertia) -> None:
    """An explicit inertial: ``mass`` [kg] at ``com`` (3,) [m] with the full inertia (3, 3) about it [kg·m²]."""
    body.mass = mass
    body.ipos = list(com)
    body.fullinertia = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    body.explicitinertial = True


def build_standalone_spec(name: str, add: Callable) -> mujoco.MjSpec:
    """One arm alone, base fixed at the world origin (``models/<name>.xml``): for viewing and the agreement tests."""
    import mujoco

    spec = mujoco.MjSpec()
    spec.modelname = name
    spec.compiler.degree = True
    spec.option.timestep = 0.001
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    add(spec, spec.worldbody, "", pos=[0.0, 0.0, 0.0], quat=[1.0, 0.0, 0.0, 0.0])
    spec.worldbody.add_light(name="light", pos=[0.0, 0.0, 3.0], dir=[0.0, 0.0, -1.0])
    return spec
