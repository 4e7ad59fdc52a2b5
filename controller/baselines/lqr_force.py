"""``lqr_force``: the LQR's motion plus internal-force feedback through the desired force (P + I).

The internal force of a team holding one object is the part of the grip forces that moves nothing (eq. 6,
f_int = (I − G⁺G) f°); the cooperative-manipulation literature controls it to a desired value, here zero, beside the
object's motion ("internal force control" / "internal impedance": Caccavale, Chiacchio, Marino, Villani, "Six-DOF
impedance control of dual-arm cooperative manipulators", IEEE/ASME Trans. Mechatronics 13(5):576–586, 2008;
Caccavale & Uchiyama, "Cooperative Manipulation", ch. 39 of the Springer Handbook of Robotics, 2nd ed., 2016).
Here, per robot i, with the measured internal force f_int,i [N] (the observation's, eq. 6):

    [ξ̇_d,i ; f_d,i] = [−K_motion (x − x_e)]_i + [0 ; c_i],     c_i = −k_p f_int,i − k_i R ∫ Rᵀ f_int,i dt   [N]

R = R_z(ψ) the formation's heading (its grip points' yaw relative to the home formation), so that the integral turns
with the formation (``integral_frame = "object"``; ``"world"``: R = I, whose stored part stays behind after a turn);
|k_i ∫| ≤ ``max_integral`` per axis (anti-wind-up). K_motion is a gain of the design (``motion_gain``, default the
standard LQR ``lqr``; world frame). With k_p = k_i = 0 this is that gain.

Why the sign: at rest, eq. 1 with a held object gives the grip force f = f_d + K (ξ_d − ξ): a desired force adds to
the force on the object, and its internal part only squeezes (it moves nothing). So f_int → f_int / (1 + k_p) with the
P term and → 0 with the I term, whatever formation error K (ξ_d − ξ) the motion gain leaves. Without an object the
sensors read (nearly) zero and this controller is its motion gain. Eq. 6's G = (I3, …, I3) has no moment rows: a
force couple that turns the object counts as internal too, and this controller cancels it (``rigidity_force`` does
not).

Gains: ``kp`` [N/N]; ``ki`` [1/s]; ``max_integral`` [N]; ``rate_hz`` [1/s] (0: every physics step). Defaults k_p = 2,
k_i = 80 1/s, 20 N, every step: tuned in MuJoCo on the ideal paper_bar run (``python -m experiments.tune_baselines``)
and kept a factor 4 in k_p below where the robustness scenario's 2 ms sensing-to-torque delay makes the loop diverge
(k_p = 8); at 100 Hz these gains diverge even without it. What was tried and why this, with the figures:
``docs/baselines.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from controller.baselines.common import (
    ForceFeedbackParams,
    ForceRegulator,
    find_gain,
    rate_or_none,
    regulator_gains,
)
from controller.compiled import CompiledTeamController, ControlKernel
from controller.formation import compute_heading, rotation_z
from controller.model import DIM, INPUT_PER_ROBOT, STATE_PER_ROBOT
from controller.team import TeamDescription, TeamObservation
from coopsim.errors import ConfigError, ShapeError


@dataclass(frozen=True)
class LqrForceParams(ForceFeedbackParams):
    """``motion_gain``: the design gain for the motion; ``kp`` [−], ``ki`` [1/s]: the P and I gains on the internal
    force; ``max_integral`` [N]: the clamp of the integral term per axis; ``integral_frame``: ``object`` (the
    integral turns with the formation's heading) or ``world``; ``rate_hz`` [1/s] (0: every physics step)."""

    who: ClassVar[str] = "lqr_force"
    integral_frame: str = "object"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.integral_frame not in FRAMES:
            raise ConfigError(f"lqr_force.integral_frame must be one of {', '.join(FRAMES)}; received "
                              f"{self.integral_frame!r}")


FRAMES = ("object", "world")


class LqrForceController(CompiledTeamController):
    """See the module docstring. :meth:`compute_input` is the reference; the loop runs :meth:`compile_kernel`'s
    kernel (:func:`controller.baselines.kernels.lqr_force_update`, the same bits: tests/test_compiled_controllers.py).
    """

    Params = LqrForceParams

    def __init__(self, params: LqrForceParams, K_motion: np.ndarray) -> None:
        self.params = params
        self.name = "lqr_force"
        self.rate_hz = rate_or_none(params.rate_hz)
        self.K = np.asarray(K_motion, float)
        self.regulator = ForceRegulator(params.kp, params.ki, params.max_integral, 0)
        self.x_e: np.ndarray | None = None

    @classmethod
    def from_design(cls, params: LqrForceParams, gains) -> LqrForceController:
        """The controller with the design gain ``params.motion_gain`` of ``gains`` (world frame)."""
        return cls(params, find_gain(gains, params.motion_gain, "lqr_force"))

    def reset(self, team: TeamDescription) -> None:
        n = team.n_robots
        if self.K.shape != (INPUT_PER_ROBOT * n, STATE_PER_ROBOT * n):
            raise ShapeError(f"lqr_force: the motion gain {self.params.motion_gain!r} has shape {self.K.shape}; "
                             f"the team of {n} robots needs ({INPUT_PER_ROBOT * n}, {STATE_PER_ROBOT * n})")
        self.x_e, self.shape = team.x_e, team.home - team.home.mean(axis=0)
        self.regulator.reset(DIM * n)

    def compute_input(self, obs: TeamObservation) -> np.ndarray:
        x = obs.x
        u = (self.K @ (self.x_e - x.reshape(-1))).reshape(-1, INPUT_PER_ROBOT)
        if self.params.integral_frame == "world":
            u[:, DIM:] += self.regulator.update(obs.t, obs.f_int.reshape(-1)).reshape(-1, DIM)
            return u
        R = rotation_z(compute_heading(x[:, DIM : 2 * DIM], self.shape))  # the formation's heading
        c_body = self.regulator.update(obs.t, (obs.f_int @ R).reshape(-1))  # Rᵀ f_int,i per robot
        u[:, DIM:] += c_body.reshape(-1, DIM) @ R.T
        return u

    def compile_kernel(self) -> ControlKernel:
        """The compiled update from a fresh regulator (after :meth:`reset`)."""
        if self.x_e is None:
            raise ConfigError("lqr_force: reset(team) must come before compile_kernel")
        # numba: imported with the first compiled run, not with the registry
        from controller.baselines import kernels

        frame = 1.0 if self.params.integral_frame == "object" else 0.0
        arrays = kernels.new_force_feedback_arrays(
            K=self.K, x_e=self.x_e, gains=regulator_gains(self.regulator, frame),
            integral=np.zeros(self.regulator.integral.size), clock=np.zeros(2), shape_xy_t=self.shape[:, :2].T)
        return ControlKernel(kernels.lqr_force_update, (arrays,), "lqr_force_update")
