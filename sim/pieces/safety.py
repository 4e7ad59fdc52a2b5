"""A safety monitor (:class:`~coopsim.scenario.imperfections.SafetyMonitor`), KUKA's STOP 0: at the actuate stage
it watches the wrist forces |R_s s_f + m_c g| [N] and the motor torques |τ_j| / τ_rated,j; once one stays above
its threshold for longer than ``over_time`` it stops the team — drives off (zero motor torque), brakes on (each
arm joint held by a dry-friction brake of ``brake_torque_ratio`` × its rated torque, MuJoCo's friction at its
stiffest stable time constant 2 Δt), the base commanded to stand still — and its monitor check ends the run
``brake_time`` later as ``safety_stop``.
"""

from __future__ import annotations

import mujoco
import numpy as np

from coopsim.scenario.imperfections import Imperfections, SafetyMonitor
from sim.pieces.base import Piece, RunContext
from sim.plant import Plant


class SafetyPiece(Piece):
    """Watches, stops, brakes, ends the run; the last piece of the registry, so that it sees the torques and the
    base command that reach the motors."""

    hooks = frozenset({"actuate", "command", "monitor"})
    stop_reasons = {"safety_stop": "a safety monitor (imperfections.safety) stopped the team: STOP 0 (drives off, "
                                   "brakes on, base stopped), then the run ended brake_time later"}

    def __init__(self, spec: SafetyMonitor, plant: Plant, model: mujoco.MjModel, data: mujoco.MjData,
                 dt: float) -> None:
        self.model, self.data, self.dt = model, data, dt
        self.spec = spec
        self.force_adr = np.asarray(plant.force_adr, dtype=int)  # (N, 3) wrist force, sensor frame
        self.site_ids = np.asarray(plant.sensor_site_ids, dtype=int)
        layout = plant.layout
        self.carried_weight = (np.asarray(layout.tool_mass) + np.asarray(layout.grip_mass))[:, None] * plant.gravity
        self.torque_limit = np.asarray(layout.torque_limit, dtype=float).ravel()
        # (arm, joint) of each flat robot-major entry (arms of different joint counts too), for the messages
        self.joint_names = [(k, i) for k, c in enumerate(layout.joint_counts) for i in range(c)]
        self.brake_dofs = np.asarray(plant.scene.ids.dof_adr, dtype=int)  # the torque limits' order
        # "for longer than over_time": the quantity above its threshold on more than over_time/dt steps in a row
        self.over_steps = spec.over_time / self.dt + 1e-9
        self.brake_steps = round(spec.brake_time / self.dt)
        self.count = 0  # consecutive steps above a threshold
        self.calls = 0
        self.stop_step: int | None = None
        self.stop_message = ""
        self.f_world = np.zeros((plant.n_robots, 3))

    @classmethod
    def build(cls, imp: Imperfections, ctx: RunContext) -> SafetyPiece | None:
        return cls(imp.safety, ctx.plant, ctx.model, ctx.data, ctx.dt) if imp.safety.active else None

    def read_wrist_forces(self) -> np.ndarray:
        """|f| (N,) [N] of each wrist sensor's force on what lies beyond its tool, world frame: R_s s_f + m_c g."""
        d = self.data
        R = d.site_xmat[self.site_ids].reshape(-1, 3, 3)
        np.einsum("nij,nj->ni", R, d.sensordata[self.force_adr], out=self.f_world)
        self.f_world += self.carried_weight
        return np.linalg.norm(self.f_world, axis=1)

    def _find_violation(self, torques: np.ndarray) -> str | None:
        spec = self.spec
        if spec.max_wrist_force is not None:
            forces = self.read_wrist_forces()
            i = int(np.argmax(forces))
            if forces[i] > spec.max_wrist_force:
                return f"arm {i + 1}'s wrist force {forces[i]:.2f} N > {spec.max_wrist_force:g} N"
        if spec.max_torque_ratio is not None:
            ratio = np.abs(torques) / self.torque_limit
            j = int(np.argmax(ratio))
            if ratio[j] > spec.max_torque_ratio:
                arm, joint = self.joint_names[j]
                return (f"arm {arm + 1}'s joint {joint + 1} torque {torques[j]:.1f} N·m = {ratio[j]:.2f} × its "
                        f"rated {self.torque_limit[j]:g} N·m > {spec.max_torque_ratio:g} ×")
        return None

    def actuate(self, computed: np.ndarray, applied: np.ndarray) -> None:
        k = self.calls
        self.calls += 1
        if self.stop_step is not None:
            applied[:] = 0.0  # drives off
            return
        applied[:] = computed
        found = self._find_violation(computed)
        self.count = self.count + 1 if found is not None else 0
        if found is not None and self.count > self.over_steps:
            self._stop(k, found)
            applied[:] = 0.0

    def _stop(self, k: int, found: str) -> None:
        spec, m = self.spec, self.model
        self.stop_step = k
        m.dof_frictionloss[self.brake_dofs] += spec.brake_torque_ratio * self.torque_limit  # the brakes
        # a brake is stiff dry friction: MuJoCo's soft friction creeps below breakaway at a speed proportional to its
        # time constant, so take the smallest stable one (2 Δt: 10× less creep than the default 0.02 s)
        m.dof_solref[self.brake_dofs] = (2.0 * self.dt, 1.0)
        self.stop_message = (f"safety monitor: {found} for {self.count * self.dt:.3f} s (> {spec.over_time:g} s) "
                             f"at t = {k * self.dt:.3f} s; STOP 0 (drives off, brakes on, base stopped); run ended "
                             f"{spec.brake_time:g} s later")

    def command(self, computed: np.ndarray, applied: np.ndarray) -> None:
        if self.stop_step is None:
            applied[:] = computed
        else:
            applied[:] = 0.0

    def monitor(self, k: int) -> str | None:
        if self.stop_step is not None and k - self.stop_step >= self.brake_steps:
            return "safety_stop"
        return None

    @property
    def holding(self) -> bool:
        """The team is braked (the monitor stage then skips the controller's checks)."""
        return self.stop_step is not None

    @property
    def stop_time(self) -> float | None:
        """When the monitor stopped the team [s] (None: it did not)."""
        return None if self.stop_step is None else self.stop_step * self.dt
