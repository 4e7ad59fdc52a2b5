"""Wrong knowledge (:class:`~coopsim.scenario.imperfections.ModelError`), set once before the run: the payload
the controller feeds forward m̂ = m + Δm [kg], its Pinocchio twin's arm link masses and inertias scaled by
(1 + ε_j), ε_j ~ N(0, σ²) (drawn from the run's generator, clipped at −0.9), whether it knows the base's
acceleration."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin

from coopsim.errors import ConfigError
from coopsim.scenario.imperfections import Imperfections, ModelError
from sim.pieces.base import ControlKnowledge, Piece, RunContext


def perturb_link_masses(pm: pin.Model, arm_joint_ids: np.ndarray, sigma: float, rng: np.random.Generator,
                        ) -> tuple[pin.Model, np.ndarray]:
    """A copy of a Pinocchio model whose arm links (the bodies of ``arm_joint_ids``) have mass and inertia scaled by
    (1 + ε), ε ~ N(0, σ²) clipped at −0.9; returns (model, the factors)."""
    out = pin.Model(pm)
    factors = np.clip(1.0 + sigma * rng.standard_normal(len(arm_joint_ids)), 0.1, None)
    for j, s in zip(arm_joint_ids, factors, strict=True):
        inertia = out.inertias[int(j)]
        out.inertias[int(j)] = pin.Inertia(float(s) * inertia.mass, inertia.lever.copy(),
                                           float(s) * inertia.inertia.copy())
    return out, factors


class ModelErrorPiece(Piece):
    """What the controller is told, made wrong; the link-mass factors are drawn when the piece is built (the run's
    draws come in the registry's order)."""

    hooks = frozenset({"prepare_control"})

    def __init__(self, spec: ModelError, ctx: RunContext) -> None:
        self.spec, self.plant = spec, ctx.plant
        self.pin_model, self.link_mass_factors = None, None
        if spec.link_mass_error:
            plant = ctx.plant
            names = [mujoco.mj_id2name(plant.model, mujoco.mjtObj.mjOBJ_JOINT, int(j))
                     for j in plant.scene.ids.joint_ids]
            joints = np.array([plant.pin_model.getJointId(name) for name in names])
            self.pin_model, self.link_mass_factors = perturb_link_masses(plant.pin_model, joints,
                                                                         spec.link_mass_error, ctx.rng)

    @classmethod
    def build(cls, imp: Imperfections, ctx: RunContext) -> ModelErrorPiece | None:
        return cls(imp.model, ctx) if imp.model.active else None

    def prepare_control(self, control: ControlKnowledge) -> None:
        spec = self.spec
        if self.pin_model is not None:
            control.pin_model, control.link_mass_factors = self.pin_model, self.link_mass_factors
        assumed = control.payload_mass + spec.payload_mass_error
        if assumed < 0:
            raise ConfigError(f"imperfections.model.payload_mass_error {spec.payload_mass_error} kg makes the "
                              f"assumed payload negative (the true one is {control.payload_mass} kg)")
        control.payload_mass = assumed
        control.platform_acceleration_known = spec.platform_acceleration_known
