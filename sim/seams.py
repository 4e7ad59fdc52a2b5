"""The loop's seams: where imperfections and step hooks act on a run (see :mod:`sim.loop`).

:func:`build_seams` turns a run's :class:`~sim.imperfections.Imperfections` and its step hooks into one
:class:`Seams`: the controller's sensor reading, the torques' way to the motors, the platform command's way to the
servo, and callables before and after each physics step. Each is None unless something is active there, so that the
ideal run takes exactly the path it took before the seams existed. :func:`apply_friction` changes a run's model copy.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from coopsim.errors import ConfigError
from sim.imperfections import (
    Friction,
    Imperfections,
    PlatformPipeline,
    PushPipeline,
    SensorPipeline,
    TorquePipeline,
)
from sim.plant import Plant


@dataclass(frozen=True)
class Seams:
    """The loop's seams: the controller's sensor reading, the torques' way to the motors, the platform command's way
    to the servo, and hooks before and after each physics step (dm_control's before_step / after_step). None: off,
    the ideal path. ``wrench``: a live view of the disturbance applied in the current step, for the record."""

    sensors: Callable[[np.ndarray, np.ndarray], None] | None = None
    torques: Callable[[np.ndarray, np.ndarray], None] | None = None
    platform: Callable[[np.ndarray, np.ndarray], None] | None = None
    before_step: Callable[[int], None] | None = None
    after_step: Callable[[int], None] | None = None
    wrench: np.ndarray | None = None


def chain_calls(calls: list) -> Callable[[int], None] | None:
    """One callable of the step number for the loop's seam: None for none, the callable itself for one."""
    if not calls:
        return None
    if len(calls) == 1:
        return calls[0]

    def chained(k: int) -> None:
        for call in calls:
            call(k)

    return chained


def apply_friction(m: mujoco.MjModel, plant: Plant, friction: Friction) -> None:
    """Coulomb friction (frictionloss) and extra viscous damping on the run's model copy: arm joints and the object's
    passive yaw hinges (not the bar's axial slide, which is the force gauge)."""
    if not friction.active:
        return
    ids = plant.scene.ids
    arm = ids.arm_dof_adr.ravel()
    m.dof_frictionloss[arm] += friction.arm_coulomb
    m.dof_damping[arm] += friction.arm_viscous
    hinges = [int(m.jnt_dofadr[j]) for j in ids.object_joint_ids if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    m.dof_frictionloss[hinges] += friction.grip_coulomb
    m.dof_damping[hinges] += friction.grip_viscous


def build_seams(imp: Imperfections, rng: np.random.Generator, plant: Plant, d: mujoco.MjData, scene: str, state,
                hooks: tuple = ()) -> tuple[Seams, tuple]:
    """The active imperfections' pieces at the loop's seams (None where nothing is active) and the run's pushes;
    ``state``: the :class:`sim.loop.RunState` the step hooks receive; ``scene``: the scenario's name (messages)."""
    dt, n = state.dt, plant.n_robots
    sensors = SensorPipeline(imp.sensor, n, dt, rng) if imp.sensor.active else None
    torques = None
    if imp.actuation.active:
        home_ctrl = plant.model.key_ctrl[plant.scene.ids.home_key_id][plant.arm_actuators]
        torques = TorquePipeline(imp.actuation, home_ctrl)
    platform = PlatformPipeline(imp.platform, dt) if imp.platform.active else None
    pushes = (*imp.pushes, *imp.random_pushes.draw(rng))
    push = None
    if pushes:
        body = plant.scene.ids.object_body_id
        if body is None:
            raise ConfigError(f"imperfections.pushes: scenario {scene!r} has no object to push")
        push = PushPipeline(pushes, body, d.xfrc_applied, d.xpos, d.xmat, d.xipos, dt)
    befores = [push] if push is not None else []
    befores += [functools.partial(h.before_step, state=state) for h in hooks if hasattr(h, "before_step")]
    afters = [functools.partial(h.after_step, state=state) for h in hooks if hasattr(h, "after_step")]
    return Seams(sensors, torques, platform, chain_calls(befores), chain_calls(afters),
                 None if push is None else push.wrench), pushes
