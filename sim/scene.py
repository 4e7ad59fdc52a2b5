"""A scene: the MuJoCo model, every id the simulation needs (resolved once, by name), and its Pinocchio twins.

    scene = load_scene(layout)                # a models.layout.SceneLayout (a scenario's ``team``), a built-in
                                              # scenario's name, or the path of an MJCF file made by models.build
    data = scene.make_data()                  # MjData at the `home` keyframe, mj_forward done
    ids = scene.ids                           # SceneIds: the arms' joints (flat, and (N, J) when J is common),
                                              # platform, object
    twin = scene.pin_control                  # Pinocchio: platform + arms, no object (use this for control)
    q, v = twin.q_from_mujoco(data.qpos), twin.v_from_mujoco(data.qvel)

Bases: one base is the platform (bodies ``platform_xstage`` → ``platform_ystage`` → ``platform``, joints
``platform_x``, ``platform_y``, ``platform_yaw``); a scene of B > 1 bases (``models.build``) names base b's
``base{b}_xstage`` → ``base{b}_ystage`` → ``base{b}`` and ``base{b}_x``, ``base{b}_y``, ``base{b}_yaw``. Every base
index array is flat and base-major, (3B,) (base b's x, y, yaw at ``[3 b : 3 b + 3]``; one base: (3,)), and
``ids.arm_base`` (N,) says which base each arm hangs from, found by walking the file's body tree.

Two Pinocchio models are offered, both read from MJCF by ``pin.buildModelFromMJCF``:

- ``pin_control``: the platform and the arms with their tools, the object and the grip bodies removed (their subtrees
  under each ``armK_tool`` are deleted with MjSpec before Pinocchio reads the text). This is what the impedance layer
  wants: per arm, ``M[np.ix_(v_arm, v_arm)]``, the bias and the ee Jacobian, with the platform's dofs in the same
  model so that its motion enters the arms' dynamics. For ``paper_bar`` it is the same model as ``paper_free``'s.
- ``pin_full``: everything in the tree, object included (the loop-closing equalities are dropped by the reader); the
  agreement tests compare it with MuJoCo.

Joint order: Pinocchio and MuJoCo both number joints depth-first in file order, but the control model lacks the
object's joints, so the mapping is explicit: ``twin.qpos_adr[i]`` is the MuJoCo ``qpos`` index of Pinocchio's
``q[i]``, ``twin.dof_adr[i]`` the MuJoCo ``qvel``/``qfrc`` index of ``v[i]``. Every joint is a 1-dof hinge or slide
(nq = nv), so one array each suffices.
"""

from __future__ import annotations

import functools
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from coopsim.errors import ConfigError, ShapeError
from coopsim.scenario import load_scenario
from models import home
from models.build import find_scene_file
from models.home import find_closures
from models.layout import SceneLayout
from models.objects import OBJECT_KINDS, get_object_kind
from sim.impedance import kernels

PLATFORM_JOINTS = ("platform_x", "platform_y", "platform_yaw")
"""The one base's joints (a scene of several bases names base b's ``base{b}_x``, ``base{b}_y``, ``base{b}_yaw``)."""
BASE_AXES = ("x", "y", "yaw")
HOME_KEY = "home"


def _stack(flat: np.ndarray, counts: tuple[int, ...], name: str) -> np.ndarray:
    """The robot-major flat array (ΣJ_k, ...) as (N, J, ...); ConfigError for arms of different joint counts."""
    if len(set(counts)) != 1:
        raise ConfigError(f"{name}: the arms have different joint counts {counts}, so there is no (N, J) array; use "
                          "the flat per-joint arrays with arm_slices")
    return flat.reshape(len(counts), counts[0], *flat.shape[1:])


def slice_by_counts(counts: tuple[int, ...]) -> tuple[slice, ...]:
    ends = np.cumsum((0, *counts))
    return tuple(slice(int(a), int(b)) for a, b in zip(ends[:-1], ends[1:], strict=True))


@dataclass(frozen=True)
class SceneIds:
    """MuJoCo ids and addresses. The arms' joints are stacked robot-major into flat (ΣJ_k,) arrays (arm k's are
    ``[arm_slices[k]]``, joint i + 1 its i-th); for arms of one joint count J the (N, J) views ``arm_joint_ids``,
    ``arm_qpos_adr``, ``arm_dof_adr``, ``arm_actuator_ids`` give row k = arm k + 1, column i = joint i + 1. Other
    per-arm arrays have one row per arm."""

    joint_counts: tuple[int, ...]
    """(N,) J_k, the joints ``armK_j1..J_k`` of each arm."""
    joint_ids: np.ndarray
    """(ΣJ_k,)"""
    qpos_adr: np.ndarray
    """(ΣJ_k,) indices into ``data.qpos``."""
    dof_adr: np.ndarray
    """(ΣJ_k,) indices into ``data.qvel``, ``qfrc_*``."""
    actuator_ids: np.ndarray
    """(ΣJ_k,) indices into ``data.ctrl`` (torque motors, gear 1)."""
    wrist_site_ids: np.ndarray
    """(N,) F/T sensor sites at the flanges."""
    ee_site_ids: np.ndarray
    """(N,) grip points, on the last joints' axes."""
    tool_body_ids: np.ndarray
    """(N,)"""
    wrist_force_adr: np.ndarray
    """(N, 3) indices into ``data.sensordata``: force on the tool in the wrist-site frame [N]."""
    wrist_torque_adr: np.ndarray
    """(N, 3) torque on the tool about the wrist site, in its frame [N·m]."""
    platform_joint_ids: np.ndarray
    """(3B,) x, y, yaw of each base, base-major (base b's are ``[3 b : 3 b + 3]``; one base: today's (3,))."""
    platform_qpos_adr: np.ndarray
    """(3B,) base-major, as ``platform_joint_ids``."""
    platform_dof_adr: np.ndarray
    """(3B,) base-major."""
    platform_actuator_ids: np.ndarray
    """(3B,) the bases' velocity servos, base-major."""
    platform_body_ids: np.ndarray
    """(B,) each base's body (``platform`` for one base, ``base{b}`` for several)."""
    platform_body_id: int
    """Base 0's body."""
    arm_base: np.ndarray
    """(N,) the base (0-based) each arm hangs from, read from the MJCF tree."""
    home_key_id: int
    object_kind: str | None
    """The object's kind (``models.objects``), None without an object."""
    object_body_id: int | None
    """The object's root body (named after its kind), None without an object."""
    object_joint_ids: np.ndarray
    """Unactuated joints of the object and its grip bodies (hinges, the kind's own such as ``bar_axial``)."""
    closure_eq_ids: np.ndarray
    """The connect equalities closing the loop."""
    bar_axial_qpos_adr: int | None
    """The object kind's force-gauge joint (the bar's ``bar_axial``), None if it has none."""
    bar_axial_dof_adr: int | None

    @property
    def arm_slices(self) -> tuple[slice, ...]:
        """Arm k's entries of the flat per-joint arrays."""
        return slice_by_counts(self.joint_counts)

    @property
    def arm_joint_ids(self) -> np.ndarray:
        """(N, J)"""
        return _stack(self.joint_ids, self.joint_counts, "arm_joint_ids")

    @property
    def arm_qpos_adr(self) -> np.ndarray:
        """(N, J) indices into ``data.qpos``."""
        return _stack(self.qpos_adr, self.joint_counts, "arm_qpos_adr")

    @property
    def arm_dof_adr(self) -> np.ndarray:
        """(N, J) indices into ``data.qvel``, ``qfrc_*``."""
        return _stack(self.dof_adr, self.joint_counts, "arm_dof_adr")

    @property
    def arm_actuator_ids(self) -> np.ndarray:
        """(N, J) indices into ``data.ctrl``."""
        return _stack(self.actuator_ids, self.joint_counts, "arm_actuator_ids")


@dataclass(frozen=True)
class PinocchioTwin:
    """A Pinocchio model read from the scene's MJCF, with the map from MuJoCo's state to it."""

    model: pin.Model
    qpos_adr: np.ndarray
    """(nq,) MuJoCo qpos index of each Pinocchio q entry."""
    dof_adr: np.ndarray
    """(nv,) MuJoCo dof index of each Pinocchio v entry."""
    joint_counts: tuple[int, ...]
    """(N,) J_k."""
    v_idx: np.ndarray
    """(ΣJ_k,) indices of the arms' joints into Pinocchio's q and v, robot-major (as ``SceneIds.dof_adr``)."""
    platform_v_idx: np.ndarray
    """(3B,) x, y, yaw of each base in Pinocchio's q and v, base-major (as ``SceneIds.platform_dof_adr``)."""
    ee_frame_ids: np.ndarray
    """(N,) frames of the ``armK_ee`` sites."""
    wrist_frame_ids: np.ndarray
    """(N,) frames of the ``armK_wrist`` sites."""

    @property
    def arm_v_idx(self) -> np.ndarray:
        """(N, J) indices of each arm's joints into Pinocchio's q and v (arms of one joint count J)."""
        return _stack(self.v_idx, self.joint_counts, "arm_v_idx")

    def q_from_mujoco(self, qpos: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Pinocchio's q from MuJoCo's ``qpos`` (into ``out`` if given, allocation-free)."""
        return np.take(qpos, self.qpos_adr, out=out)

    def v_from_mujoco(self, qvel: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Pinocchio's v from MuJoCo's ``qvel`` (or any dof-indexed vector such as ``qfrc_bias``)."""
        return np.take(qvel, self.dof_adr, out=out)


def _name_list(model: mujoco.MjModel, objtype: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, objtype, i) or f"<unnamed {i}>" for i in range(count)]


class Scene:
    """A loaded scene; see the module docstring. Build with :func:`load_scene`."""

    def __init__(self, path: Path, name: str | None = None) -> None:
        self.path = Path(path)
        self.name = name or self.path.stem
        try:
            self.model = mujoco.MjModel.from_xml_path(str(self.path))
        except ValueError as exc:
            raise ConfigError(f"scene file {self.path} does not load in MuJoCo: {exc}") from exc
        self.n_arms = self._count_arms()
        self.base_prefixes = self._find_base_prefixes()
        """Each base's name prefix: ``("platform",)`` for one base, ``("base0", "base1", ...)`` for several."""
        self.n_bases = len(self.base_prefixes)
        """B, the number of bases."""
        self.joint_counts = self._count_joints()
        self._closures = find_closures(self.model)
        self._eq_rows = 3 * self.model.neq
        self._connects_only = bool(np.all(self.model.eq_type == mujoco.mjtEq.mjEQ_CONNECT)) and \
            bool(np.all(self.model.eq_active0))
        self._eq_to_arm = np.zeros((self.n_arms, self.model.neq))  # (N, neq): which arm each connect closes
        for closure in self._closures:
            self._eq_to_arm[closure.arm, closure.eq_id] = 1.0
        # the compiled sum of read_grip_forces_true has the bits of A @ F when no arm has more than two connects
        self._sum_grip_forces = kernels.entry_point(
            kernels.sum_grip_forces, self._eq_to_arm, np.zeros(1), np.zeros((1, 6)), 0, np.zeros((1, 3))) \
            if np.all(self._eq_to_arm.sum(axis=1) <= 2) else None
        self.ids = self._resolve_ids()
        m, ids = self.model, self.ids
        self.joint_torque_limits = m.actuator_ctrlrange[ids.actuator_ids, 1].copy()
        """(ΣJ_k,) [N·m]"""
        self.joint_ranges = m.jnt_range[ids.joint_ids].copy()
        """(ΣJ_k, 2) [rad]"""
        self.joint_damping = m.dof_damping[ids.dof_adr].copy()
        """(ΣJ_k,) viscous joint friction [N·m·s/rad]: in MuJoCo's qfrc_passive, not in Pinocchio's rnea."""
        self.bar_axial_stiffness: float | None = None
        """k of the object's force-gauge joint (the bar's ``bar_axial``) [N/m]; None without one."""
        self.bar_axial_damping: float | None = None
        """c of the force-gauge joint [N·s/m]; None without one."""
        if ids.bar_axial_dof_adr is not None:
            gauge = int(m.dof_jntid[ids.bar_axial_dof_adr])
            self.bar_axial_stiffness = float(m.jnt_stiffness[gauge])
            self.bar_axial_damping = float(m.dof_damping[ids.bar_axial_dof_adr])

    @property
    def n_joints(self) -> int:
        """J, the joints of every arm; ConfigError for arms of different joint counts (see ``joint_counts``)."""
        if len(set(self.joint_counts)) != 1:
            raise ConfigError(f"scene {self.name!r}: the arms have different joint counts {self.joint_counts}; "
                              "there is no one J (use joint_counts and the flat per-joint arrays)")
        return self.joint_counts[0]

    @property
    def arm_torque_limits(self) -> np.ndarray:
        """(N, J) [N·m] (arms of one joint count)."""
        return _stack(self.joint_torque_limits, self.joint_counts, "arm_torque_limits")

    @property
    def arm_joint_ranges(self) -> np.ndarray:
        """(N, J, 2) [rad] (arms of one joint count)."""
        return _stack(self.joint_ranges, self.joint_counts, "arm_joint_ranges")

    @property
    def arm_joint_damping(self) -> np.ndarray:
        """(N, J) [N·m·s/rad] (arms of one joint count)."""
        return _stack(self.joint_damping, self.joint_counts, "arm_joint_damping")

    # --- names → ids -------------------------------------------------------------------------------------------------
    def _id(self, objtype: mujoco.mjtObj, name: str, count: int, kind: str) -> int:
        i = mujoco.mj_name2id(self.model, objtype, name)
        if i < 0:
            names = ", ".join(_name_list(self.model, objtype, count))
            raise ConfigError(
                f"scene {self.name!r} ({self.path}): no {kind} named {name!r}; available {kind}s: {names}"
            )
        return i

    def _joint(self, name: str) -> int:
        return self._id(mujoco.mjtObj.mjOBJ_JOINT, name, self.model.njnt, "joint")

    def _site(self, name: str) -> int:
        return self._id(mujoco.mjtObj.mjOBJ_SITE, name, self.model.nsite, "site")

    def _body(self, name: str) -> int:
        return self._id(mujoco.mjtObj.mjOBJ_BODY, name, self.model.nbody, "body")

    def _actuator(self, name: str) -> int:
        return self._id(mujoco.mjtObj.mjOBJ_ACTUATOR, name, self.model.nu, "actuator")

    def _sensor_adr(self, name: str) -> np.ndarray:
        sensor = self._id(mujoco.mjtObj.mjOBJ_SENSOR, name, self.model.nsensor, "sensor")
        adr = int(self.model.sensor_adr[sensor])
        return np.arange(adr, adr + int(self.model.sensor_dim[sensor]))

    def _count_arms(self) -> int:
        n = 0
        while mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"arm{n + 1}_base") >= 0:
            n += 1
        if n == 0:
            self._body("arm1_base")  # raises, listing the bodies
        return n

    def _find_base_prefixes(self) -> tuple[str, ...]:
        """``("platform",)`` if the scene has the one platform body, else the bodies ``base0``, ``base1``, ...;
        ConfigError listing the bodies if it has neither."""
        if mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "platform") >= 0:
            return ("platform",)
        b = 0
        while mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, f"base{b}") >= 0:
            b += 1
        if b == 0:
            self._body("platform")  # raises, listing the bodies
        return tuple(f"base{i}" for i in range(b))

    def _name_base_joints(self) -> list[str]:
        """(3B,) the bases' joint names, base-major."""
        return [f"{prefix}_{axis}" for prefix in self.base_prefixes for axis in BASE_AXES]

    def _find_arm_bases(self, base_bodies: np.ndarray) -> np.ndarray:
        """(N,) the base each arm hangs from: the first base body up the tree from ``armK_base``."""
        parent, found = self.model.body_parentid, []
        for k in range(self.n_arms):
            body = self._body(f"arm{k + 1}_base")
            while body > 0 and body not in base_bodies:
                body = int(parent[body])
            if body == 0:
                raise ConfigError(f"scene {self.name!r}: arm{k + 1}_base hangs from none of the bases "
                                  f"{', '.join(self.base_prefixes)}; expected every arm mounted on a base")
            found.append(int(np.flatnonzero(base_bodies == body)[0]))
        return np.array(found, dtype=int)

    def _count_joints(self) -> tuple[int, ...]:
        """J_k, the joints ``armK_j1..J_k`` of every arm; ConfigError for an arm without any."""
        counts = []
        for k in range(self.n_arms):
            j = 0
            while mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, f"arm{k + 1}_j{j + 1}") >= 0:
                j += 1
            counts.append(j)
        if min(counts) == 0:
            raise ConfigError(f"scene {self.name!r}: every arm needs joints armK_j1..J; received {counts} joints for "
                              f"arms 1..{self.n_arms}")
        return tuple(counts)

    def _find_object(self) -> tuple[str | None, int | None]:
        """The object's kind and root body: the one body named after an object kind (``models.objects``)."""
        found = [(kind, i) for kind in OBJECT_KINDS
                 if (i := mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, kind)) >= 0]
        if len(found) > 1:
            raise ConfigError(
                f"scene {self.name!r}: expected at most one object body but found "
                f"{', '.join(kind for kind, _ in found)}"
            )
        return found[0] if found else (None, None)

    def _resolve_ids(self) -> SceneIds:
        m = self.model
        arms = [f"arm{k + 1}_" for k in range(self.n_arms)]
        joints = [f"{a}j{i}" for a, j in zip(arms, self.joint_counts, strict=True) for i in range(1, j + 1)]
        joint_ids = np.array([self._joint(name) for name in joints])
        platform_joints = np.array([self._joint(j) for j in self._name_base_joints()])
        base_bodies = np.array([self._body(prefix) for prefix in self.base_prefixes], dtype=int)
        kind_name, object_body = self._find_object()
        object_joints: list[int] = []
        gauge = -1
        if kind_name is not None:
            kind = get_object_kind(kind_name)
            object_joints.append(self._joint(f"{kind_name}_arm1_yaw"))
            object_joints += [self._joint(name) for name in kind.passive_joints]
            object_joints += [self._joint(f"{kind_name}_arm{k + 1}_yaw") for k in range(1, self.n_arms)]
            if kind.gauge_joint is not None:
                gauge = self._joint(kind.gauge_joint)
        closures = np.array([c.eq_id for c in self._closures], dtype=int)
        if object_body is not None and len(closures) != 2 * (self.n_arms - 1):
            raise ConfigError(
                f"scene {self.name!r}: expected {2 * (self.n_arms - 1)} closing connect equalities "
                f"(named <object>_armK_connect_a/b), found {len(closures)}"
            )
        home_key = self._id(mujoco.mjtObj.mjOBJ_KEY, HOME_KEY, m.nkey, "keyframe")
        return SceneIds(
            joint_counts=self.joint_counts,
            joint_ids=joint_ids,
            qpos_adr=m.jnt_qposadr[joint_ids],
            dof_adr=m.jnt_dofadr[joint_ids],
            actuator_ids=np.array([self._actuator(f"{name}_motor") for name in joints]),
            wrist_site_ids=np.array([self._site(f"{a}wrist") for a in arms]),
            ee_site_ids=np.array([self._site(f"{a}ee") for a in arms]),
            tool_body_ids=np.array([self._body(f"{a}tool") for a in arms]),
            wrist_force_adr=np.array([self._sensor_adr(f"{a}wrist_force") for a in arms]),
            wrist_torque_adr=np.array([self._sensor_adr(f"{a}wrist_torque") for a in arms]),
            platform_joint_ids=platform_joints,
            platform_qpos_adr=m.jnt_qposadr[platform_joints],
            platform_dof_adr=m.jnt_dofadr[platform_joints],
            platform_actuator_ids=np.array([self._actuator(f"{j}_vel") for j in self._name_base_joints()]),
            platform_body_ids=base_bodies,
            platform_body_id=int(base_bodies[0]),
            arm_base=self._find_arm_bases(base_bodies),
            home_key_id=home_key,
            object_kind=kind_name,
            object_body_id=object_body,
            object_joint_ids=np.array(object_joints, dtype=int),
            closure_eq_ids=closures,
            bar_axial_qpos_adr=int(m.jnt_qposadr[gauge]) if gauge >= 0 else None,
            bar_axial_dof_adr=int(m.jnt_dofadr[gauge]) if gauge >= 0 else None,
        )

    # --- state ---------------------------------------------------------------------------------------------------------
    def make_data(self) -> mujoco.MjData:
        """A fresh MjData at the ``home`` keyframe (qpos, zero qvel, holding torques in ctrl), ``mj_forward`` done."""
        data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, data, self.ids.home_key_id)
        mujoco.mj_forward(self.model, data)
        return data

    def compute_holding_qfrc(self, data: mujoco.MjData) -> np.ndarray:
        """Generalised forces (nv) holding ``data``'s configuration at rest, the object's weight shared among the grip
        points without internal force (half each for the bar; see ``models.home.compute_holding_qfrc``). Needs
        ``mj_forward`` done; the arm motors take ``qfrc[ids.arm_dof_adr]`` (gear 1)."""
        return home.compute_holding_qfrc(
            self.model, data, self.ids.object_body_id, self.ids.ee_site_ids, self._closures
        )

    def read_wrist_forces_world(self, data: mujoco.MjData) -> np.ndarray:
        """(N, 3) force [N] each arm's flange exerts on its tool (and all it carries), in the world frame."""
        R = data.site_xmat[self.ids.wrist_site_ids].reshape(-1, 3, 3)
        return np.einsum("kij,kj->ki", R, data.sensordata[self.ids.wrist_force_adr])

    def read_bar_tension(self, data: mujoco.MjData) -> float:
        """Ground-truth internal force along the bar [N], + = stretch: k q + c q̇ of ``bar_axial`` (the object kind's
        force gauge, ``models.objects``)."""
        if self.ids.bar_axial_dof_adr is None:
            raise ConfigError(f"scene {self.name!r} has no bar_axial joint (no bar)")
        return (
            self.bar_axial_stiffness * data.qpos[self.ids.bar_axial_qpos_adr]
            + self.bar_axial_damping * data.qvel[self.ids.bar_axial_dof_adr]
        )

    def read_grip_forces_true(self, data: mujoco.MjData, model: mujoco.MjModel | None = None,
                              out: np.ndarray | None = None) -> np.ndarray:
        """(N, 3) force [N] each grip exerts on the object, world frame, as the simulator transmits it: for arm 1 the
        force through its yaw hinge (``cfrc_int`` of the object's root body, whose subtree is the object), for every
        other arm the sum of its two closing connects' constraint forces (``efc_force``, + on the object's site).

        This is the ground truth of the forces the wrist sensors estimate (no tool or grip mass to take off, no
        sensor frame): its internal part (eq. 6) is the truth of ``f_int``. Calls ``mj_rnePostConstraint`` (fills
        ``cacc``, ``cfrc_int``, ``cfrc_ext`` of the last step's forward pass; mj_step recomputes them, so the run is
        unchanged). ``model``: the run's copy of the scene's model (default the scene's); ``out``: an (N, 3) array
        to write into (default a new one). Raises ConfigError without an object."""
        out = self._check_grip_read(out)
        mujoco.mj_rnePostConstraint(self.model if model is None else model, data)
        return self._sum_grip_forces_of(data, out)

    def _check_grip_read(self, out: np.ndarray | None) -> np.ndarray:
        """``out`` (a new (N, 3) array for None), checked; ConfigError without an object."""
        if self.ids.object_body_id is None:
            raise ConfigError(f"scene {self.name!r} has no object: no grip forces to read")
        if out is None:
            return np.empty((self.n_arms, 3))
        if not (out.shape == (self.n_arms, 3) and out.dtype == np.float64 and out.flags.c_contiguous):
            raise ShapeError(f"read_grip_forces_true: out must be a contiguous float64 array of shape "
                             f"{(self.n_arms, 3)}; received {out.dtype} {out.shape}")
        return out

    def bind_grip_forces_true(self, data: mujoco.MjData, model: mujoco.MjModel, out: np.ndarray
                              ) -> Callable[[], np.ndarray]:
        """``read_grip_forces_true(data, model, out)`` as a call without arguments, its checks made and what does not
        move bound once (a run's row reads it; timing: docs/speed.md); the same numbers."""
        self._check_grip_read(out)
        rne, ids = mujoco.mj_rnePostConstraint, self.ids
        if not (self._connects_only and self._sum_grip_forces is not None):
            return functools.partial(self.read_grip_forces_true, data, model, out)
        kernel, eq_to_arm, cfrc_int, body, rows = self._sum_grip_forces, self._eq_to_arm, data.cfrc_int, \
            ids.object_body_id, self._eq_rows
        generic = self._sum_grip_forces_of

        def read() -> np.ndarray:
            rne(model, data)
            if data.nefc >= rows:
                kernel(eq_to_arm, data.efc_force, cfrc_int, body, out)  # (efc_force moves with nefc: read each time)
                return out
            return generic(data, out)
        return read

    def _sum_grip_forces_of(self, data: mujoco.MjData, out: np.ndarray) -> np.ndarray:
        """The last part of :meth:`read_grip_forces_true`, after ``mj_rnePostConstraint``: the forces into ``out``."""
        ids = self.ids
        rows = self._eq_rows
        # every equality of these scenes is a connect (3 rows), always active, and MuJoCo puts the equality rows
        # first in equality order: one compiled sum over each arm's connects (the checks are made once in __init__)
        if self._connects_only and data.nefc >= rows and self._sum_grip_forces is not None:
            self._sum_grip_forces(self._eq_to_arm, data.efc_force, data.cfrc_int, ids.object_body_id, out)
            return out
        out[:] = 0.0
        out[0] = data.cfrc_int[ids.object_body_id, 3:]
        if self._connects_only and data.nefc >= rows:
            out += self._eq_to_arm @ data.efc_force[:rows].reshape(-1, 3)
            return out
        eq_rows = np.flatnonzero(data.efc_type[: data.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY)
        forces = data.efc_force[eq_rows].reshape(-1, 3)
        ids_of_rows = data.efc_id[eq_rows][::3]
        for closure in self._closures:
            out[closure.arm] += forces[ids_of_rows == closure.eq_id].sum(axis=0)
        return out

    # --- Pinocchio ---------------------------------------------------------------------------------------------------
    @cached_property
    def pin_full(self) -> PinocchioTwin:
        """Pinocchio's model of the whole tree (object included, loop closures dropped)."""
        return self._make_twin(pin.buildModelFromMJCF(str(self.path)))

    @cached_property
    def pin_control(self) -> PinocchioTwin:
        """Pinocchio's model of the platform and the arms with their tools, without object or grip bodies."""
        spec = mujoco.MjSpec.from_file(str(self.path))
        for k in range(self.n_arms):
            for child in list(spec.body(f"arm{k + 1}_tool").bodies):
                spec.delete(child)
        for element in [*spec.equalities, *spec.keys]:
            spec.delete(element)
        with tempfile.TemporaryDirectory(prefix="coopsim_pin_") as tmp:
            path = Path(tmp) / f"{self.path.stem}_control.xml"
            path.write_text(spec.to_xml(), encoding="utf-8")
            return self._make_twin(pin.buildModelFromMJCF(str(path)))

    def _make_twin(self, pm: pin.Model) -> PinocchioTwin:
        qpos_adr, dof_adr = np.zeros(pm.nq, dtype=int), np.zeros(pm.nv, dtype=int)
        v_of_joint: dict[str, int] = {}
        for j in range(1, pm.njoints):
            name, joint = pm.names[j], pm.joints[j]
            if joint.nq != 1 or joint.nv != 1:
                raise ConfigError(
                    f"scene {self.name!r}: Pinocchio joint {name!r} has nq={joint.nq}, nv={joint.nv}; "
                    "only 1-dof hinges and slides are supported (one joint per body)"
                )
            mj_joint = self._joint(name)
            qpos_adr[joint.idx_q] = self.model.jnt_qposadr[mj_joint]
            dof_adr[joint.idx_v] = self.model.jnt_dofadr[mj_joint]
            v_of_joint[name] = joint.idx_v

        def frame(name: str) -> int:
            fid = pm.getFrameId(name)
            if fid >= pm.nframes:
                raise ConfigError(f"scene {self.name!r}: Pinocchio has no frame {name!r}")
            return fid

        arms = [f"arm{k + 1}_" for k in range(self.n_arms)]
        return PinocchioTwin(
            model=pm,
            qpos_adr=qpos_adr,
            dof_adr=dof_adr,
            joint_counts=self.joint_counts,
            v_idx=np.array([v_of_joint[f"{a}j{i}"] for a, j in zip(arms, self.joint_counts, strict=True)
                            for i in range(1, j + 1)]),
            platform_v_idx=np.array([v_of_joint[j] for j in self._name_base_joints()]),
            ee_frame_ids=np.array([frame(f"{a}ee") for a in arms]),
            wrist_frame_ids=np.array([frame(f"{a}wrist") for a in arms]),
        )


def load_scene(layout_or_path: SceneLayout | str | Path) -> Scene:
    """The scene of a built-in scenario by name (``"paper_bar"``, or its alias ``"bar"``), of a
    :class:`~models.layout.SceneLayout` (its committed file for a built-in, else built on demand by
    :func:`models.build.find_scene_file`), or of the path of an MJCF file made by ``models.build``."""
    if isinstance(layout_or_path, str) and not layout_or_path.endswith(".xml"):
        scenario = load_scenario(layout_or_path)
        return Scene(find_scene_file(scenario.team), layout_or_path)
    if isinstance(layout_or_path, SceneLayout):
        name = layout_or_path.name.removeprefix("scene_")
        return Scene(find_scene_file(layout_or_path), name)
    path = Path(layout_or_path)
    if path.suffix == ".xml" and path.is_file():
        return Scene(path)
    raise ConfigError(
        f"scene {str(layout_or_path)!r}: expected a SceneLayout or the path of an existing .xml file made by "
        "models.build (scenarios by name: coopsim.scenario.load_scenario; `coopsim scenarios` lists them)"
    )
