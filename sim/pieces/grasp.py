"""A grasp that slips along the bar (:class:`~coopsim.scenario.imperfections.GraspSlip`): before each physics
step, each grip's tangential force F_t [N] along the bar (the force its connection transmitted,
:meth:`sim.scene.Scene.read_grip_forces_true`, on the bar's axis) beyond the capacity μ f_grip moves the grip's
anchor on the bar at the regularised Coulomb rate

    ṡ = sign(F_t) max(|F_t| − μ f_grip, 0) / c     [m/s]  (c the slip damping [N·s/m])

— arm 1's hinge (its ``jnt_pos`` and the bar's ``body_pos``, so that the hinge stays at the grip point while the
bar moves under it), the others' connect sites on the bar (``site_pos``). No joint is added, so the scene files and
the state are unchanged. Recorded as the field ``grip_slip`` (N,) [m].
"""

from __future__ import annotations

import mujoco
import numpy as np

from coopsim.errors import ConfigError
from coopsim.scenario.imperfections import GraspSlip, Imperfections
from models.home import find_closures
from sim.pieces.base import Piece, RunContext
from sim.plant import Plant


class GraspSlipPiece(Piece):
    """The grips' slip along the bar; :attr:`slip` (N,) [m] is each grip's distance slid, + along the bar's axis
    (from grip 1 towards grip 2)."""

    hooks = frozenset({"disturb"})
    record_sources = ("grip_slip",)

    def __init__(self, spec: GraspSlip, plant: Plant, model: mujoco.MjModel, data: mujoco.MjData, dt: float,
                 name: str) -> None:
        m, scene, ids = model, plant.scene, plant.scene.ids
        if ids.object_body_id is None or plant.axial_dof < 0:
            raise ConfigError(f"imperfections.grasp: a grasp slips along a bar; scenario {name!r} has "
                              f"{'no object' if ids.object_body_id is None else 'a plate'}")
        self.model, self.data, self.dt, self.scene = m, data, dt, scene
        self.root = int(ids.object_body_id)
        root_name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, self.root)
        self.hinge = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"{root_name}_arm1_yaw")
        if self.hinge < 0:
            raise ConfigError(f"imperfections.grasp: scene {scene.name!r} has no hinge {root_name}_arm1_yaw")
        self.root_pos0 = m.body_pos[self.root].copy()
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, m.body_quat[self.root])
        self.axis_in_parent = rot.reshape(3, 3)[:, 0].copy()  # the bar's axis in arm 1's tool frame
        n = plant.n_robots
        closures = find_closures(m)  # the connects tying the bar's sites (site1) to the grips
        self.sites = [np.array([c.site1 for c in closures if c.arm == k], dtype=int) for k in range(n)]
        self.site_x0 = [m.site_pos[s, 0].copy() for s in self.sites]
        self.capacity = spec.capacity
        self.rate = self.dt / spec.slip_damping  # [m/N] per step
        self.slip = np.zeros(n)
        self.tangential = np.zeros(n)
        """F_t (N,) [N] of the last step: each grip's force on the bar along its axis (+ towards grip 2)."""

    @classmethod
    def build(cls, imp: Imperfections, ctx: RunContext) -> GraspSlipPiece | None:
        return cls(imp.grasp, ctx.plant, ctx.model, ctx.data, ctx.dt, ctx.name) if imp.grasp.active else None

    def record_source(self, field: str) -> np.ndarray:
        return self.slip

    def disturb(self, k: int) -> None:
        d = self.data
        f = self.scene.read_grip_forces_true(d, self.model)  # (N, 3), world, the last step's
        axis = d.xmat[self.root].reshape(3, 3)[:, 0]
        np.dot(f, axis, out=self.tangential)
        excess = np.abs(self.tangential) - self.capacity
        if not (excess > 0.0).any():
            return
        self.slip += np.sign(self.tangential) * np.maximum(excess, 0.0) * self.rate
        self._apply()

    def _apply(self) -> None:
        m, s = self.model, self.slip
        # grip 1: the hinge sits at s₁ on the bar (jnt_pos in the bar's frame) and the bar's frame moves back by s₁
        # along its axis under it, so that the hinge stays on arm 1's grip point whatever the hinge's angle
        m.jnt_pos[self.hinge] = (s[0], 0.0, 0.0)
        m.body_pos[self.root] = self.root_pos0 - s[0] * self.axis_in_parent
        for k in range(1, s.size):  # the others: the bar's connect anchors move along the bar's x
            m.site_pos[self.sites[k], 0] = self.site_x0[k] + s[k]
