"""Joint friction on the run's MuJoCo model copy (the controller does not know it): constant Coulomb and viscous
friction (:class:`~coopsim.scenario.imperfections.Friction`) and the object hinges' load-dependent friction
(:class:`~coopsim.scenario.imperfections.LoadFriction`).

:class:`LoadFrictionPiece`: before each physics step, each passive hinge of the object gets the Coulomb limit
τ_f = base + μ r |F| [N·m] from the force F [N] it transmitted in the last step. It sets MuJoCo's
``dof_frictionloss`` (a constraint: MuJoCo solves dry friction with its stiction, the torque anywhere in
[−τ_f, τ_f] as the motion needs) rather than applying −τ_f sign(ω) through ``qfrc_applied``, which needs a
velocity-sign model: at the hinges' near-zero speeds sign(ω) flips every step (a chatter that is the model's, not
the bearing's) unless smoothed, and a smoothed sign cannot hold the joint still. The price is one step of lag in F
(1 ms, against loads that change over tenths of seconds) and MuJoCo's soft friction (a creep below breakaway).
"""

from __future__ import annotations

import mujoco
import numpy as np

from coopsim.errors import ConfigError
from coopsim.scenario.imperfections import Friction, Imperfections, LoadFriction
from sim.pieces.base import Piece, RunContext
from sim.plant import Plant

#: sensor types whose evaluation makes ``mj_step`` fill ``cfrc_int`` (``mj_rnePostConstraint`` in the sensor pass)
_RNE_SENSORS = {mujoco.mjtSensor.mjSENS_FORCE, mujoco.mjtSensor.mjSENS_TORQUE, mujoco.mjtSensor.mjSENS_ACCELEROMETER,
                mujoco.mjtSensor.mjSENS_FRAMELINACC, mujoco.mjtSensor.mjSENS_FRAMEANGACC}


def fills_interaction_forces(model: mujoco.MjModel) -> bool:
    """Whether ``mj_step`` computes ``cfrc_int`` for ``model`` (it has a sensor that needs it)."""
    return any(int(t) in {int(s) for s in _RNE_SENSORS} for t in model.sensor_type)


def _object_hinges(m: mujoco.MjModel, plant: Plant) -> list[int]:
    """The object's passive yaw hinges (joint ids; not the bar's axial slide, which is the force gauge)."""
    return [int(j) for j in plant.scene.ids.object_joint_ids if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]


class FrictionPiece(Piece):
    """Coulomb friction (frictionloss) [N·m] and extra viscous damping [N·m·s/rad] on the arm joints and the
    object's passive yaw hinges."""

    hooks = frozenset({"prepare_model"})

    def __init__(self, spec: Friction, plant: Plant) -> None:
        self.spec, self.plant = spec, plant

    @classmethod
    def build(cls, imp: Imperfections, ctx: RunContext) -> FrictionPiece | None:
        return cls(imp.friction, ctx.plant) if imp.friction.active else None

    def prepare_model(self, model: mujoco.MjModel) -> None:
        spec, m = self.spec, model
        arm = self.plant.scene.ids.dof_adr
        m.dof_frictionloss[arm] += spec.arm_coulomb
        m.dof_damping[arm] += spec.arm_viscous
        hinges = [int(m.jnt_dofadr[j]) for j in _object_hinges(m, self.plant)]
        m.dof_frictionloss[hinges] += spec.grip_coulomb
        m.dof_damping[hinges] += spec.grip_viscous


class LoadFrictionPiece(Piece):
    """τ_f,j = base_j + μ r |F_j| on each hinge dof j, F_j the linear part of ``cfrc_int`` of the hinge's child
    body (the force its parent transmits to the subtree through the joint) of the last physics step; base_j the
    dof's frictionloss once the other pieces have prepared the model (``friction.grip_coulomb``)."""

    hooks = frozenset({"prepare_model", "disturb"})

    def __init__(self, spec: LoadFriction, model: mujoco.MjModel, data: mujoco.MjData, dofs: np.ndarray,
                 bodies: np.ndarray) -> None:
        self.mu_r = spec.coefficient * spec.radius
        self.model, self.data = model, data
        self.dofs, self.bodies = np.asarray(dofs, dtype=int), np.asarray(bodies, dtype=int)
        self.base = model.dof_frictionloss[self.dofs].copy()
        self.refresh = not fills_interaction_forces(model)  # without such sensors, compute cfrc_int here
        self.force = np.zeros(self.dofs.size)
        """|F| of each hinge in the last step [N]."""
        self.limit = self.base.copy()
        """The friction torque limit set for the coming step [N·m]."""

    @classmethod
    def build(cls, imp: Imperfections, ctx: RunContext) -> LoadFrictionPiece | None:
        if not imp.load_friction.active:
            return None
        m = ctx.model
        hinges = _object_hinges(m, ctx.plant)
        if not hinges:
            raise ConfigError(f"imperfections.load_friction: scenario {ctx.name!r} has no object hinges")
        return cls(imp.load_friction, m, ctx.data, m.jnt_dofadr[hinges], m.jnt_bodyid[hinges])

    def prepare_model(self, model: mujoco.MjModel) -> None:
        self.base = model.dof_frictionloss[self.dofs].copy()

    def disturb(self, k: int) -> None:
        m, d = self.model, self.data
        if self.refresh:
            mujoco.mj_rnePostConstraint(m, d)
        f = d.cfrc_int[self.bodies, 3:]
        np.sqrt(np.einsum("ij,ij->i", f, f), out=self.force)
        np.multiply(self.force, self.mu_r, out=self.limit)
        self.limit += self.base
        m.dof_frictionloss[self.dofs] = self.limit
