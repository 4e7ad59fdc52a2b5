"""The loop's view of a scene: every index and constant the 1 kHz loop needs, taken once from a :class:`Scene`.

The loop only gathers and scatters through the integer arrays of a :class:`Plant`; names are resolved by
``sim.scene`` (whose errors list the available names). What is computed here is what hangs beyond each wrist sensor:
the tool body and, for arms 2..N, the grip body (not part of the object either). The Pinocchio model the impedance
layer uses is the scene's control twin with the tool bodies' inertia taken out of the last links, so that everything
beyond the sensors — tool, grip, object — enters the arm torques through the measured wrench alone (weight and
inertia alike), while the object's force is the reading less the tool and grip bodies' m (g − a).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from coopsim.errors import ConfigError
from sim.impedance.layer import ArmLayout
from sim.scene import Scene, load_scene


@dataclass(frozen=True, eq=False)
class Plant:
    """Resolved indices of one scene. Arm arrays are flat and robot-major (ΣJ_k,) where noted (arm k's entries
    ``layout.arm_slices[k]``; arms may have different joint counts J_k)."""

    scene: Scene
    model: mujoco.MjModel
    pin_model: pin.Model
    layout: ArmLayout
    pin_from_mj_q: np.ndarray  # (nq_pin,) qpos index of each Pinocchio q entry
    pin_from_mj_v: np.ndarray  # (nv_pin,) qvel index of each Pinocchio v entry
    arm_actuators: np.ndarray  # (ΣJ_k,) ctrl index, in the order of the layout's arm joints
    platform_actuators: np.ndarray  # (3B,) velocity servos of x, y, yaw per base, base-major
    platform_qpos: np.ndarray  # (3B,) qpos index of x, y, yaw per base
    platform_qvel: np.ndarray  # (3B,)
    arm_qpos: np.ndarray  # (ΣJ_k,) MuJoCo qpos index of the arm joints
    joint_range: np.ndarray  # (ΣJ_k, 2) [rad]
    force_adr: np.ndarray  # (N, 3) sensordata index of the wrist forces (site frame)
    torque_adr: np.ndarray  # (N, 3) sensordata index of the wrist torques (site frame)
    sensor_site_ids: np.ndarray  # (N,)
    ee_site_ids: np.ndarray  # (N,)
    payload_mass: float  # [kg], 0 without an object
    axial_dof: int  # qvel index of ``bar_axial``, −1 without a bar
    home_qpos: np.ndarray  # (nq,) MuJoCo qpos at home
    drawn_bodies: tuple[str, ...]  # bodies with geometry, for the 3-D view
    gravity: np.ndarray  # (3,) [m/s²] the scene's gravity (MuJoCo's option, from the MJCF); Pinocchio's is set to it
    arm_base: np.ndarray  # (N,) the base each arm stands on (0..B−1), read from the kinematic tree

    @property
    def n_robots(self) -> int:
        return self.layout.n_robots

    @property
    def n_bases(self) -> int:
        """B, the team's bases (holonomic platforms), each with its x, y, yaw."""
        return len(self.platform_qpos) // 3


def _subtree(model: mujoco.MjModel, root: int) -> list[int]:
    out = [root]
    for b in range(root + 1, model.nbody):
        if model.body_parentid[b] in out:
            out.append(b)
    return out


def remove_tool_inertia(scene: Scene) -> pin.Model:
    """A copy of the scene's control twin whose last links no longer carry the tool bodies' inertia."""
    m, ids = scene.model, scene.ids
    pm = pin.Model(scene.pin_control.model)
    for k in range(scene.n_arms):
        body = ids.tool_body_ids[k]
        frame = pm.frames[pm.getFrameId(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, body))]
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, m.body_iquat[body])
        rot = rot.reshape(3, 3)
        tool = pin.Inertia(float(m.body_mass[body]), m.body_ipos[body].copy(),
                           rot @ np.diag(m.body_inertia[body]) @ rot.T)
        joint = frame.parentJoint
        rest = pm.inertias[joint].toDynamicParameters() - frame.placement.act(tool).toDynamicParameters()
        pm.inertias[joint] = pin.Inertia.FromDynamicParameters(rest)
    return pm


def find_arm_bases(pin_model: pin.Model, ee_frames, platform_v_index: np.ndarray) -> np.ndarray:
    """(N,) the base each grip stands on: the base b whose yaw dof (``platform_v_index[3b + 2]``) moves the grip
    (is in the support of its frame's parent joint), from the kinematic tree; ConfigError if not exactly one."""
    yaws = np.asarray(platform_v_index, int)[2::3]
    out = []
    for k, f in enumerate(ee_frames):
        joint = pin_model.frames[int(f)].parentJoint
        cols = {int(pin_model.idx_vs[j]) + d for j in list(pin_model.supports[joint])[1:]
                for d in range(pin_model.nvs[j])}
        found = [b for b, yaw in enumerate(yaws) if int(yaw) in cols]
        if len(found) != 1:
            raise ConfigError(f"arm {k + 1}'s grip must hang from exactly one base; it moves with the yaw of "
                              f"base(s) {found} (expected one of 0..{len(yaws) - 1})")
        out.append(found[0])
    return np.array(out, np.int64)


def build_plant(scene: Scene | str) -> Plant:
    """The :class:`Plant` of a :class:`~sim.scene.Scene` (or of a scene name, ``"bar"`` / ``"free"``)."""
    if not isinstance(scene, Scene):
        scene = load_scene(scene)
    m, ids, twin = scene.model, scene.ids, scene.pin_control
    data = scene.make_data()
    n = scene.n_arms
    arm_base = find_arm_bases(twin.model, twin.ee_frame_ids, twin.platform_v_idx)
    if not np.array_equal(arm_base, ids.arm_base):  # the control twin's tree against MuJoCo's
        raise ConfigError(f"{scene.path}: the arms' bases in Pinocchio's model, {arm_base.tolist()}, differ from "
                          f"MuJoCo's, {np.asarray(ids.arm_base).tolist()}; expected the same tree")
    obj = set(_subtree(m, ids.object_body_id)) if ids.object_body_id is not None else set()
    sensor_offset, sensor_rot, tool_mass, grip_mass, home_rot = [], [], [], [], []
    for k in range(n):
        e, w, tool = ids.ee_site_ids[k], ids.wrist_site_ids[k], ids.tool_body_ids[k]
        r_ee, r_w = data.site_xmat[e].reshape(3, 3), data.site_xmat[w].reshape(3, 3)
        sensor_offset.append(r_w.T @ (data.site_xpos[w] - data.site_xpos[e]))
        sensor_rot.append(r_ee.T @ r_w)
        tool_mass.append(float(m.body_mass[tool]))
        extra = [b for b in _subtree(m, tool)[1:] if b not in obj]
        grip_mass.append(float(sum(m.body_mass[b] for b in extra)))
        yaw = float(data.qpos[ids.platform_qpos_adr[3 * arm_base[k] + 2]])  # its own base's yaw
        c, s = np.cos(yaw), np.sin(yaw)
        rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        home_rot.append(rz.T @ r_ee)
    arm_q = ids.qpos_adr
    layout = ArmLayout(
        ee_frames=tuple(int(f) for f in twin.ee_frame_ids),
        q_index=twin.v_idx.copy(),  # every joint is 1-dof: q and v indices coincide
        v_index=twin.v_idx.copy(),
        platform_v_index=twin.platform_v_idx.copy(),
        sensor_offset=np.array(sensor_offset),
        tool_mass=np.array(tool_mass),
        home_rotation=np.array(home_rot),
        q_home=data.qpos[arm_q].copy(),
        torque_limit=np.abs(scene.joint_torque_limits).astype(float),
        grip_mass=np.array(grip_mass),
        sensor_rotation=np.array(sensor_rot),
        joint_counts=scene.joint_counts,
        arm_base=arm_base.copy(),
    )
    payload = float(m.body_subtreemass[ids.object_body_id]) if ids.object_body_id is not None else 0.0
    drawn = tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, m.nbody)
                  if np.any(m.geom_bodyid == b))
    gravity = np.array(m.opt.gravity, float)  # the one source of g: the scene file
    pin_model = remove_tool_inertia(scene)
    pin_model.gravity = pin.Motion(gravity.copy(), np.zeros(3))
    return Plant(
        scene=scene, model=m, pin_model=pin_model, layout=layout,
        pin_from_mj_q=twin.qpos_adr.copy(), pin_from_mj_v=twin.dof_adr.copy(),
        arm_actuators=ids.actuator_ids.copy(), platform_actuators=ids.platform_actuator_ids.copy(),
        platform_qpos=ids.platform_qpos_adr.copy(), platform_qvel=ids.platform_dof_adr.copy(),
        arm_qpos=arm_q.copy(), joint_range=scene.joint_ranges.copy(),
        force_adr=ids.wrist_force_adr.copy(), torque_adr=ids.wrist_torque_adr.copy(),
        sensor_site_ids=ids.wrist_site_ids.copy(), ee_site_ids=ids.ee_site_ids.copy(),
        payload_mass=payload,
        axial_dof=-1 if ids.bar_axial_dof_adr is None else int(ids.bar_axial_dof_adr),
        home_qpos=data.qpos.copy(), drawn_bodies=drawn, gravity=gravity, arm_base=arm_base,
    )
