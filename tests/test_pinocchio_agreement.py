"""Pinocchio, reading the same file, computes the dynamics MuJoCo simulates: mass matrix (armature included), bias
forces, end-effector positions and Jacobians, on 100 random configurations and velocities each.

Covered: our arm alone (``models/lwr.xml``), both whole scenes (``pin_full``), the control model of the bar scene
(``pin_control``, against MuJoCo's bar scene through the explicit joint-order map), and example-robot-data's Panda, a
model no one here wrote (read from its URDF by both engines).
"""

from __future__ import annotations

import importlib.metadata
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from coopsim.errors import ConfigError
from models.arms.lwr import LWR_LINKS
from models.build import MODELS_DIR
from sim.scene import load_scene

TOLERANCE = 1e-8
N_SAMPLES = 100


@dataclass
class Errors:
    """Largest absolute differences over the samples."""

    mass_matrix: float = 0.0
    bias: float = 0.0
    position: float = 0.0
    jacobian: float = 0.0

    def worst(self) -> float:
        return max(self.mass_matrix, self.bias, self.position, self.jacobian)


def sample_qpos(model: mujoco.MjModel, rng: np.random.Generator) -> np.ndarray:
    """Uniform within the joint ranges; unlimited hinges in ±π, unlimited slides in ±2 m (all joints 1-dof)."""
    qpos = np.zeros(model.nq)
    for j in range(model.njnt):
        if model.jnt_limited[j]:
            low, high = model.jnt_range[j]
        elif model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE:
            low, high = -np.pi, np.pi
        else:
            low, high = -2.0, 2.0
        qpos[model.jnt_qposadr[j]] = rng.uniform(low, high)
    return qpos


def compare_dynamics(
    model: mujoco.MjModel,
    pm: pin.Model,
    qpos_adr: np.ndarray,
    dof_adr: np.ndarray,
    points: list[tuple[mujoco.mjtObj, int, int]],
    rng: np.random.Generator,
) -> Errors:
    """Max differences MuJoCo − Pinocchio. ``points``: (mjOBJ_SITE or mjOBJ_BODY, MuJoCo id, Pinocchio frame id);
    the MuJoCo quantities are restricted to the dofs Pinocchio has (``dof_adr``); the others must not matter."""
    data, pdata = mujoco.MjData(model), pm.createData()
    M = np.zeros((model.nv, model.nv))
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    errors = Errors()
    for _ in range(N_SAMPLES):
        data.qpos[:] = sample_qpos(model, rng)
        data.qvel[:] = rng.normal(0.0, 1.0, model.nv)
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, M)
        q, v = data.qpos[qpos_adr], data.qvel[dof_adr]
        M_pin = pin.crba(pm, pdata, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        errors.mass_matrix = max(errors.mass_matrix, np.abs(M[np.ix_(dof_adr, dof_adr)] - M_pin).max())
        bias = pin.nonLinearEffects(pm, pdata, q, v)
        errors.bias = max(errors.bias, np.abs(data.qfrc_bias[dof_adr] - bias).max())
        pin.computeJointJacobians(pm, pdata, q)
        pin.updateFramePlacements(pm, pdata)
        for objtype, mj_id, frame_id in points:
            if objtype == mujoco.mjtObj.mjOBJ_SITE:
                position = data.site_xpos[mj_id]
                mujoco.mj_jacSite(model, data, jacp, jacr, mj_id)
            else:
                position = data.xpos[mj_id]
                mujoco.mj_jacBody(model, data, jacp, jacr, mj_id)
            J_pin = pin.getFrameJacobian(pm, pdata, frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            errors.position = max(errors.position, np.abs(position - pdata.oMf[frame_id].translation).max())
            J_mj = np.vstack([jacp, jacr])
            errors.jacobian = max(errors.jacobian, np.abs(J_mj[:, dof_adr] - J_pin).max())
            others = np.setdiff1d(np.arange(model.nv), dof_adr)
            errors.jacobian = max(errors.jacobian, np.abs(J_mj[:, others]).max(initial=0.0))
    return errors


def test_arm_alone_agrees() -> None:
    path = MODELS_DIR / "lwr.xml"
    model = mujoco.MjModel.from_xml_path(str(path))
    pm = pin.buildModelFromMJCF(str(path))
    adr = np.arange(model.nv)
    points = [
        (mujoco.mjtObj.mjOBJ_SITE, model.site(name).id, pm.getFrameId(name)) for name in ("ee", "wrist")
    ]
    errors = compare_dynamics(model, pm, adr, adr, points, np.random.default_rng(1))
    assert errors.worst() < TOLERANCE, errors
    # the agreement covers the armature: it is the stated, non-zero one, and Pinocchio has it too
    np.testing.assert_array_equal(model.dof_armature, [link.armature for link in LWR_LINKS])
    assert model.dof_armature.min() > 0 and np.abs(pm.armature - model.dof_armature).max() == 0.0


@pytest.mark.parametrize("name", ["ur5.xml", "xarm7.xml", "panda.xml"])
def test_urdf_arm_files_agree(name: str) -> None:
    """The committed files of the URDF arms (6- and 7-DoF) alone."""
    path = MODELS_DIR / name
    model = mujoco.MjModel.from_xml_path(str(path))
    pm = pin.buildModelFromMJCF(str(path))
    adr = np.arange(model.nv)
    points = [(mujoco.mjtObj.mjOBJ_SITE, model.site(n).id, pm.getFrameId(n)) for n in ("ee", "wrist")]
    errors = compare_dynamics(model, pm, adr, adr, points, np.random.default_rng(6))
    assert errors.worst() < TOLERANCE, errors


def _ragged_layout():
    """A Panda (7 joints) and a UR5 (6 joints) carrying the paper's bar, each at its own reach and one height."""
    from models.layout import UR5_HEIGHT, UR5_REACH, ObjectSpec, make_pair_layout

    return make_pair_layout("scene_panda_ur5", ObjectSpec("bar"), ("panda", "ur5"), (0.35, UR5_REACH), UR5_HEIGHT)


@pytest.mark.parametrize("name", ["paper_bar", "paper_free", "panda_bar", "three_arm_plate", "four_arm_plate",
                                  "ur5_bar", "mixed_bar", "four_arm_box", "ur5_panda_bar", "panda_ur5",
                                  "two_base_bar", "four_base_box", "six_base_ring"])
def test_whole_scene_agrees(name: str) -> None:
    """Every built-in scenario's scene, and a team of a 7- and a 6-joint arm built on demand: mass matrix, bias and
    every grip and wrist site's position and Jacobian."""
    scene = load_scene(_ragged_layout()) if name == "panda_ur5" else load_scene(name)
    twin = scene.pin_full
    assert twin.model.nv == scene.model.nv
    points = [
        (mujoco.mjtObj.mjOBJ_SITE, int(s), int(f))
        for s, f in zip(scene.ids.ee_site_ids, twin.ee_frame_ids, strict=True)
    ]
    points += [
        (mujoco.mjtObj.mjOBJ_SITE, int(s), int(f))
        for s, f in zip(scene.ids.wrist_site_ids, twin.wrist_frame_ids, strict=True)
    ]
    errors = compare_dynamics(
        scene.model, twin.model, twin.qpos_adr, twin.dof_adr, points, np.random.default_rng(2)
    )
    assert errors.worst() < TOLERANCE, errors


def test_control_model_of_a_ragged_team_maps_onto_mujoco() -> None:
    """Arms of 7 and 6 joints: the flat per-joint indices of MuJoCo and of the control twin name the same joints, arm
    by arm, the (N, J) views refuse such a team with a clear error, and each arm's grip-point Jacobian agrees on its
    own joints."""
    scene = load_scene(_ragged_layout())
    ids, twin = scene.ids, scene.pin_control
    assert scene.joint_counts == ids.joint_counts == twin.joint_counts == (7, 6)
    assert [s.stop - s.start for s in ids.arm_slices] == [7, 6]
    names = [scene.model.joint(j).name for j in ids.joint_ids]
    assert names == [f"arm1_j{i}" for i in range(1, 8)] + [f"arm2_j{i}" for i in range(1, 7)]
    np.testing.assert_array_equal(twin.dof_adr[twin.v_idx], ids.dof_adr)
    name_of_v = {twin.model.joints[j].idx_v: twin.model.names[j] for j in range(1, twin.model.njoints)}
    assert [name_of_v[int(v)] for v in twin.v_idx] == names
    with pytest.raises(ConfigError, match=r"arm_qpos_adr: the arms have different joint counts \(7, 6\)"):
        _ = ids.arm_qpos_adr
    with pytest.raises(ConfigError, match="there is no one J"):
        _ = scene.n_joints
    rng = np.random.default_rng(8)
    data = mujoco.MjData(scene.model)
    pdata = twin.model.createData()
    jacp, jacr = np.zeros((3, scene.model.nv)), np.zeros((3, scene.model.nv))
    worst = 0.0
    for _ in range(20):
        data.qpos[:] = sample_qpos(scene.model, rng)
        mujoco.mj_kinematics(scene.model, data)
        mujoco.mj_comPos(scene.model, data)
        q = twin.q_from_mujoco(data.qpos)
        pin.computeJointJacobians(twin.model, pdata, q)
        pin.updateFramePlacements(twin.model, pdata)
        for k, (site, frame) in enumerate(zip(ids.ee_site_ids, twin.ee_frame_ids, strict=True)):
            mujoco.mj_jacSite(scene.model, data, jacp, jacr, int(site))
            J_pin = pin.getFrameJacobian(twin.model, pdata, int(frame), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            cols = ids.dof_adr[ids.arm_slices[k]]
            J_mj = np.vstack([jacp, jacr])[:, cols]
            worst = max(worst, np.abs(J_mj - J_pin[:, twin.v_idx[ids.arm_slices[k]]]).max())
    assert worst < TOLERANCE


def test_control_model_of_bar_scene_maps_onto_mujoco() -> None:
    """pin_control has no object: its mass matrix is MuJoCo's free scene's, and its ee frames, Jacobians and
    joint order match MuJoCo's bar scene through ``qpos_adr``/``dof_adr`` (the object columns are zero there)."""
    bar, free = load_scene("bar"), load_scene("free")
    twin = bar.pin_control
    assert twin.model.nv == free.model.nv == bar.model.nv - len(bar.ids.object_joint_ids)
    assert set(twin.dof_adr) == set(range(bar.model.nv)) - set(bar.model.jnt_dofadr[bar.ids.object_joint_ids])
    np.testing.assert_array_equal(twin.arm_v_idx, free.pin_full.arm_v_idx)
    np.testing.assert_array_equal(twin.dof_adr[twin.arm_v_idx], bar.ids.arm_dof_adr)
    np.testing.assert_array_equal(twin.qpos_adr[twin.platform_v_idx], bar.ids.platform_qpos_adr)
    points = [
        (mujoco.mjtObj.mjOBJ_SITE, int(s), int(f))
        for s, f in zip(bar.ids.ee_site_ids, twin.ee_frame_ids, strict=True)
    ]
    rng = np.random.default_rng(3)
    data = mujoco.MjData(bar.model)
    jacp, jacr = np.zeros((3, bar.model.nv)), np.zeros((3, bar.model.nv))
    pdata = twin.model.createData()
    worst = 0.0
    for _ in range(N_SAMPLES):
        data.qpos[:] = sample_qpos(bar.model, rng)
        mujoco.mj_kinematics(bar.model, data)
        mujoco.mj_comPos(bar.model, data)
        q = twin.q_from_mujoco(data.qpos)
        pin.computeJointJacobians(twin.model, pdata, q)
        pin.updateFramePlacements(twin.model, pdata)
        for _, site, frame in points:
            mujoco.mj_jacSite(bar.model, data, jacp, jacr, site)
            J_pin = pin.getFrameJacobian(twin.model, pdata, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            worst = max(
                worst,
                np.abs(data.site_xpos[site] - pdata.oMf[int(frame)].translation).max(),
                np.abs(np.vstack([jacp, jacr])[:, twin.dof_adr] - J_pin).max(),
            )
        # the control model's mass matrix is the free scene's, state for state
        M_control = pin.crba(twin.model, pdata, q)
        M_free = pin.crba(free.pin_full.model, free.pin_full.model.createData(), q)
        worst = max(worst, np.abs(np.triu(M_control) - np.triu(M_free)).max())
    assert worst < TOLERANCE


@pytest.mark.parametrize("name", ["two_base_bar", "four_base_box", "six_base_ring"])
def test_control_model_of_separate_bases_maps_onto_mujoco(name: str) -> None:
    """Teams of several bases: the control twin (no object) has every base and arm joint and no other, its grip
    points and their Jacobians are MuJoCo's through the joint-order map, and each grip point's Jacobian is zero on
    the dofs of every other base (in Pinocchio too the bases are separate bodies)."""
    scene = load_scene(name)
    twin, ids = scene.pin_control, scene.ids
    assert set(twin.dof_adr) == set(range(scene.model.nv)) - set(scene.model.jnt_dofadr[ids.object_joint_ids])
    rng = np.random.default_rng(9)
    data = mujoco.MjData(scene.model)
    pdata = twin.model.createData()
    jacp, jacr = np.zeros((3, scene.model.nv)), np.zeros((3, scene.model.nv))
    worst, others = 0.0, 0.0
    for _ in range(20):
        data.qpos[:] = sample_qpos(scene.model, rng)
        mujoco.mj_kinematics(scene.model, data)
        mujoco.mj_comPos(scene.model, data)
        q = twin.q_from_mujoco(data.qpos)
        pin.computeJointJacobians(twin.model, pdata, q)
        pin.updateFramePlacements(twin.model, pdata)
        for k, (site, frame) in enumerate(zip(ids.ee_site_ids, twin.ee_frame_ids, strict=True)):
            mujoco.mj_jacSite(scene.model, data, jacp, jacr, int(site))
            J_pin = pin.getFrameJacobian(twin.model, pdata, int(frame), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            worst = max(worst, np.abs(data.site_xpos[site] - pdata.oMf[int(frame)].translation).max(),
                        np.abs(np.vstack([jacp, jacr])[:, twin.dof_adr] - J_pin).max())
            foreign = [v for b in range(scene.n_bases) if b != ids.arm_base[k]
                       for v in twin.platform_v_idx[3 * b: 3 * b + 3]]
            others = max(others, np.abs(J_pin[:, foreign]).max())
    assert worst < TOLERANCE and others == 0.0


def _panda_urdf() -> Path:
    """The Panda URDF of example-robot-data, a declared dependency: its absence is a failure, not a skip."""
    try:
        robots = Path(
            importlib.metadata.distribution("example-robot-data").locate_file(
                "cmeel.prefix/share/example-robot-data/robots"
            )
        )
    except importlib.metadata.PackageNotFoundError:
        pytest.fail(
            "example-robot-data is not installed; it is a dependency of coopsim (pip install -e '.[test]')"
        )
    path = robots / "panda_description" / "urdf" / "panda.urdf"
    assert path.exists(), f"example-robot-data has no Panda URDF at {path}"
    return path


def test_panda_from_example_robot_data_agrees(tmp_path: Path) -> None:
    """MuJoCo reads URDF too, once ``package://`` mesh paths are made absolute (it skips the .dae visuals)."""
    urdf = _panda_urdf()
    robots = urdf.parents[2]
    text = urdf.read_text(encoding="utf-8").replace("package://example-robot-data/robots/", f"{robots}/")
    rewritten = tmp_path / "panda.urdf"
    rewritten.write_text(text, encoding="utf-8")
    model = mujoco.MjModel.from_xml_path(str(rewritten))
    pm = pin.buildModelFromUrdf(str(urdf))
    qpos_adr = np.array([model.joint(pm.names[j]).qposadr[0] for j in range(1, pm.njoints)])
    dof_adr = np.array([model.joint(pm.names[j]).dofadr[0] for j in range(1, pm.njoints)])
    assert pm.nv == model.nv == 9
    bodies = ("panda_link4", "panda_link7", "panda_leftfinger")
    points = [(mujoco.mjtObj.mjOBJ_BODY, model.body(b).id, pm.getFrameId(b)) for b in bodies]
    errors = compare_dynamics(model, pm, qpos_adr, dof_adr, points, np.random.default_rng(4))
    assert errors.worst() < TOLERANCE, errors


def test_comparison_detects_a_wrong_model() -> None:
    """The check can fail: a Pinocchio model whose link 4 is 1 % heavier is caught."""
    path = MODELS_DIR / "lwr.xml"
    model = mujoco.MjModel.from_xml_path(str(path))
    pm = pin.buildModelFromMJCF(str(path))
    j4 = pm.getJointId("j4")
    pm.inertias[j4] = pin.Inertia(1.01 * pm.inertias[j4].mass, pm.inertias[j4].lever, pm.inertias[j4].inertia)
    adr = np.arange(model.nv)
    errors = compare_dynamics(model, pm, adr, adr, [], np.random.default_rng(5))
    assert errors.mass_matrix > 1e-4 and errors.bias > 1e-3
