"""The Panda through the URDF importer (its table in models/arms/builtin_arms.toml): imported as the URDF states, the
arm follows the ArmModel naming convention, MuJoCo and Pinocchio agree on the written file, the home IK and the
formation sweep keep clear of the joint limits, and the arm holds still under gravity compensation."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from coopsim.errors import ConfigError
from models import build, home
from models.arms import get_arm
from models.arms.catalog import find_example_robot_urdf
from models.arms.frames import compute_rotation_rpy
from models.arms.urdf_arm import read_arm
from models.build import find_model_text_difference
from models.layout import SCENE_FREE, rotation_z

TOLERANCE = 1e-8
"""MuJoCo vs Pinocchio, absolute, on mass matrix [kg·m²], bias [N·m] and Jacobian [m or 1]."""
N_SAMPLES = 100
XML_DIGITS = 1e-5
"""Relative rounding of MjSpec.to_xml, which prints numbers with %g (6 significant digits)."""
HOME_MARGIN_DEG = 15.0
"""Measured: 57.1° (J4) at the home of the paper's layout."""
SWEEP_MARGIN_DEG = 15.0
"""Measured: 20.4° (J2, formation 0.3 m back towards the platform)."""
SWEEP_MIN_SINGULAR = 0.05
"""Measured: 0.054 (formation 0.3 m forward: the arm is nearly stretched)."""
HOLD_DRIFT = 1e-4
"""[rad] after 1 s under gravity compensation."""
GAZ_MASSES = (4.970684, 0.646926, 3.228604, 3.587895, 1.225946, 1.666555, 0.735522)
"""Gaz et al., RA-L 2019, links 1..7 [kg]."""


# ---------------------------------------------------------------------------------------------------------------
# the imported URDF (its dynamics against Pinocchio's URDF reader: tests/test_arm_urdf.py)


def _urdf_dir() -> Path:
    """example-robot-data is a declared dependency: its absence is a failure, not a skip."""
    try:
        return find_example_robot_urdf("panda").parent
    except ConfigError as exc:
        pytest.fail(str(exc))


PANDA = get_arm("panda")
SPEC = PANDA.add.args[0]
"""The Panda's table (``models/arms/builtin_arms.toml``), validated."""
HINGES = read_arm(SPEC).hinges
FLANGE_OFFSET = 0.107
"""Link 7's origin to the flange (``panda_joint8``) [m]."""
HAND_YAW = -0.7853981633974483
"""The hand frame in the flange frame (``panda_hand_joint``) [rad]."""


def test_imported_as_the_urdf_states() -> None:
    """Gaz et al.'s link masses, the hand's 0.73 kg on the tool, the URDF's limits (J4 bends one way only)."""
    arm = read_arm(SPEC)
    assert tuple(b.inertial.mass for b in arm.bodies[1:]) == GAZ_MASSES
    assert arm.bodies[0].inertial.mass == 0.629769 and arm.tool_parts[0].inertial.mass == 0.73
    assert [h.effort for h in HINGES] == [87.0] * 4 + [12.0] * 3
    assert (HINGES[3].lower, HINGES[3].upper) == (-3.0718, -0.0698)
    np.testing.assert_array_equal(arm.flange.translation, [0.0, 0.0, FLANGE_OFFSET])
    assert SPEC.tool_length == 0.1034 and SPEC.tool_rpy == (0.0, 0.0, np.pi)


# ---------------------------------------------------------------------------------------------------------------
# the written file and the naming convention


@pytest.fixture(scope="module")
def arm_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(build.MODELS_DIR / "panda.xml"))


def test_committed_file_equals_the_builder_output() -> None:
    """The file made by the hand-written builder this importer replaced is what the importer makes: the same text,
    each number to the writer's last digit (the file was written on another CPU, whose kernels may round otherwise)."""
    committed = (build.MODELS_DIR / "panda.xml").read_text(encoding="utf-8")
    assert find_model_text_difference(committed, build.build_arm_xml("panda")) is None


def test_file_suits_pinocchio_reader(arm_model: mujoco.MjModel) -> None:
    root = ET.parse(build.MODELS_DIR / "panda.xml").getroot()
    assert root.find(".//frame") is None and root.find(".//include") is None and root.find(".//mesh") is None
    assert len(root.find("worldbody").findall("body")) == 1
    assert all(body.get("name") for body in root.iter("body"))
    pm = pin.buildModelFromMJCF(str(build.MODELS_DIR / "panda.xml"))
    assert [pm.names[j] for j in range(1, pm.njoints)] == [f"j{i}" for i in range(1, 8)]  # one joint per body
    assert sum(inertia.mass for inertia in pm.inertias) == pytest.approx(
        arm_model.body_subtreemass[0], abs=1e-9
    )


def _prefixed_arm(prefix: str = "arm1_") -> tuple[mujoco.MjModel, mujoco.MjsBody]:
    spec = mujoco.MjSpec()
    spec.compiler.degree = True
    platform = spec.worldbody.add_body(name="platform", pos=[0.3, -0.2, 0.0])
    tool = get_arm("panda").add(
        spec, platform, prefix, [0.1, 0.2, 0.45], [np.cos(0.3), 0.0, 0.0, np.sin(0.3)]
    )
    return spec.compile(), tool


def test_naming_convention_and_limits() -> None:
    arm = get_arm("panda")
    assert arm.n_joints == 7 and len(arm.posture) == 7
    assert arm.tool_length == 0.1034
    model, tool = _prefixed_arm()
    assert tool.name == "arm1_tool"
    J = arm.n_joints
    names = {
        mujoco.mjtObj.mjOBJ_BODY: ["arm1_base", *(f"arm1_link{i}" for i in range(1, J + 1)), "arm1_tool"],
        mujoco.mjtObj.mjOBJ_JOINT: [f"arm1_j{i}" for i in range(1, J + 1)],
        mujoco.mjtObj.mjOBJ_ACTUATOR: [f"arm1_j{i}_motor" for i in range(1, J + 1)],
        mujoco.mjtObj.mjOBJ_SITE: ["arm1_wrist", "arm1_ee"],
        mujoco.mjtObj.mjOBJ_SENSOR: ["arm1_wrist_force", "arm1_wrist_torque"],
    }
    for objtype, expected in names.items():
        assert all(mujoco.mj_name2id(model, objtype, name) >= 0 for name in expected), expected
    assert model.njnt == model.nu == J and model.nsensor == 2 and model.nsite == 2
    # the chain: base → link1..7 → tool, one hinge per link body
    chain = [model.body(n).id for n in names[mujoco.mjtObj.mjOBJ_BODY]]
    assert [model.body_parentid[b] for b in chain[1:]] == chain[:-1]
    for i in range(1, J + 1):
        joint = model.joint(f"arm1_j{i}")
        assert joint.bodyid[0] == model.body(f"arm1_link{i}").id and model.jnt_type[joint.id] == 3  # hinge
        link = HINGES[i - 1]
        assert model.jnt_limited[joint.id]
        np.testing.assert_allclose(model.jnt_range[joint.id], [link.lower, link.upper], rtol=0, atol=1e-12)
        actuator = model.actuator(f"arm1_j{i}_motor")
        assert model.actuator_trnid[actuator.id, 0] == joint.id and model.actuator_gear[actuator.id, 0] == 1.0
        assert model.actuator_ctrllimited[actuator.id]
        np.testing.assert_array_equal(model.actuator_ctrlrange[actuator.id], [-link.effort, link.effort])
    np.testing.assert_array_equal(model.actuator_ctrlrange[:, 1], [87, 87, 87, 87, 12, 12, 12])
    wrist, ee = model.site("arm1_wrist"), model.site("arm1_ee")
    assert wrist.bodyid[0] == ee.bodyid[0] == model.body("arm1_tool").id
    np.testing.assert_array_equal(wrist.pos, 0.0)
    np.testing.assert_array_equal(ee.pos, [0.0, 0.0, SPEC.tool_length])
    for name in ("arm1_wrist_force", "arm1_wrist_torque"):
        sensor = model.sensor(name)
        assert sensor.objtype[0] == mujoco.mjtObj.mjOBJ_SITE and sensor.objid[0] == wrist.id
    assert (model.geom_contype == 2).all() and (model.geom_conaffinity == 1).all()
    assert (model.geom_type == mujoco.mjtGeom.mjGEOM_CAPSULE).all()


def test_tool_frame_is_the_j7_axis_at_the_flange() -> None:
    """At random q: the tool's z axis is J7's axis, the wrist is 0.107 m beyond link 7's origin on it, and the ee
    site is the URDF's ``panda_hand_tcp`` frame as Pinocchio reads the URDF (turned by 180° about z)."""
    model, _ = _prefixed_arm("")
    data = mujoco.MjData(model)
    urdf = pin.buildModelFromUrdf(str(_urdf_dir() / "panda.urdf"))
    udata = urdf.createData()
    tcp = urdf.getFrameId("panda_hand_tcp")
    R_tcp_tool = compute_rotation_rpy((0.0, 0.0, -HAND_YAW + np.pi))
    rng = np.random.default_rng(11)
    T_world_base = pin.SE3(rotation_z(0.6), np.array([0.4, 0.0, 0.45]))  # the platform's and mount's offsets
    for _ in range(20):
        data.qpos[:] = rng.uniform(model.jnt_range[:, 0], model.jnt_range[:, 1])
        mujoco.mj_kinematics(model, data)
        z_tool = data.site("wrist").xmat.reshape(3, 3)[:, 2]
        np.testing.assert_allclose(z_tool, data.xaxis[model.joint("j7").id], atol=1e-12)
        np.testing.assert_allclose(
            data.site("wrist").xpos - data.xanchor[model.joint("j7").id],
            FLANGE_OFFSET * z_tool,
            atol=1e-12,
        )
        pin.framesForwardKinematics(urdf, udata, np.concatenate([data.qpos, [0.0, 0.0]]))
        T_world_tcp = T_world_base * udata.oMf[tcp]
        np.testing.assert_allclose(data.site("ee").xpos, T_world_tcp.translation, atol=1e-12)
        R_ee = data.site("ee").xmat.reshape(3, 3)
        np.testing.assert_allclose(R_ee, T_world_tcp.rotation @ R_tcp_tool, atol=1e-9)


def test_mass_and_inertias_are_physical(arm_model: mujoco.MjModel) -> None:
    assert 0.629769 + sum(GAZ_MASSES) + 0.73 == pytest.approx(17.421901, abs=1e-9)
    assert arm_model.body_subtreemass[0] == pytest.approx(17.421901, rel=XML_DIGITS)
    for b in range(1, arm_model.nbody):
        I1, I2, I3 = arm_model.body_inertia[b]
        assert min(I1, I2, I3) > 0 and I1 + I2 >= I3 and I2 + I3 >= I1 and I1 + I3 >= I2, arm_model.body(
            b
        ).name
    # the tool carries the hand: its mass, and its inertia about the flange as the URDF's hand has it
    tool = arm_model.body("tool").id
    assert arm_model.body_mass[tool] == 0.73
    R_tool_hand = compute_rotation_rpy((0.0, 0.0, HAND_YAW - np.pi))
    np.testing.assert_allclose(arm_model.body_ipos[tool], R_tool_hand @ [-0.01, 0.0, 0.03], atol=1e-6)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, arm_model.body_iquat[tool])
    R = R.reshape(3, 3)
    np.testing.assert_allclose(R @ np.diag(arm_model.body_inertia[tool]) @ R.T,
                               R_tool_hand @ np.diag([0.001, 0.0025, 0.0017]) @ R_tool_hand.T, atol=1e-8)


# ---------------------------------------------------------------------------------------------------------------
# MuJoCo and Pinocchio on the written file


def test_mujoco_and_pinocchio_agree(arm_model: mujoco.MjModel) -> None:
    model = arm_model
    pm = pin.buildModelFromMJCF(str(build.MODELS_DIR / "panda.xml"))
    assert pm.nv == model.nv == 7
    np.testing.assert_array_equal(pm.armature, model.dof_armature)
    np.testing.assert_array_equal(model.dof_armature, SPEC.armature)
    data, pdata = mujoco.MjData(model), pm.createData()
    ee, frame = model.site("ee").id, pm.getFrameId("ee")
    M = np.zeros((model.nv, model.nv))
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    rng = np.random.default_rng(7)
    worst = {"mass_matrix": 0.0, "bias": 0.0, "jacobian": 0.0, "position": 0.0}
    for _ in range(N_SAMPLES):
        data.qpos[:] = rng.uniform(model.jnt_range[:, 0], model.jnt_range[:, 1])
        data.qvel[:] = rng.normal(0.0, 1.0, model.nv)
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, M)
        q, v = data.qpos.copy(), data.qvel.copy()
        M_pin = pin.crba(pm, pdata, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        worst["mass_matrix"] = max(worst["mass_matrix"], np.abs(M - M_pin).max())
        bias = pin.rnea(pm, pdata, q, v, np.zeros(pm.nv))
        worst["bias"] = max(worst["bias"], np.abs(data.qfrc_bias - bias).max())
        pin.computeJointJacobians(pm, pdata, q)
        pin.updateFramePlacements(pm, pdata)
        J_pin = pin.getFrameJacobian(pm, pdata, frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        mujoco.mj_jacSite(model, data, jacp, jacr, ee)
        worst["jacobian"] = max(worst["jacobian"], np.abs(np.vstack([jacp, jacr]) - J_pin).max())
        worst["position"] = max(
            worst["position"], np.abs(data.site_xpos[ee] - pdata.oMf[frame].translation).max()
        )
    assert max(worst.values()) < TOLERANCE, worst


# ---------------------------------------------------------------------------------------------------------------
# home IK, formation sweep, holding still


@pytest.fixture(scope="module")
def two_panda_scene() -> mujoco.MjModel:
    """The paper's free scene's geometry (mounts, grip points, platform height) with Pandas, platform fixed."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = True
    x, y, yaw = SCENE_FREE.platform_home
    platform = spec.worldbody.add_body(
        name="platform", pos=[x, y, 0.0], quat=[np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
    )
    for k, (mx, my, myaw) in enumerate(SCENE_FREE.mounts):
        quat = [np.cos(myaw / 2), 0.0, 0.0, np.sin(myaw / 2)]
        PANDA.add(spec, platform, f"arm{k + 1}_", [mx, my, build.PLATFORM_TOP], quat)
    return spec.compile()


def _margins_deg(model: mujoco.MjModel, dof_adr: np.ndarray, q: np.ndarray) -> np.ndarray:
    limits = model.jnt_range[model.dof_jntid[dof_adr]]
    return np.rad2deg(np.minimum(limits[:, 1] - q, q - limits[:, 0]))


def _solve(model, data, k, target, start) -> np.ndarray:
    qpos_adr, dof_adr = home.find_arm_addresses(model, k)
    return home.solve_arm_ik(
        model,
        data,
        qpos_adr,
        dof_adr,
        model.site(f"arm{k + 1}_ee").id,
        target,
        SCENE_FREE.tool_rotation_home(k),
        start,
    )


def test_home_ik_converges_clear_of_the_limits(two_panda_scene: mujoco.MjModel) -> None:
    """Base on the platform top (0.45 m), grip 0.35 m in front of it at 1.0 m, tool down with x back at the base."""
    model, data = two_panda_scene, mujoco.MjData(two_panda_scene)
    for k in range(SCENE_FREE.n_arms):
        qpos_adr, dof_adr = home.find_arm_addresses(model, k)
        q = _solve(model, data, k, np.asarray(SCENE_FREE.grips[k]), np.asarray(PANDA.posture))
        mujoco.mj_kinematics(model, data)
        base = data.body(f"arm{k + 1}_base").xpos
        np.testing.assert_allclose(data.site(f"arm{k + 1}_ee").xpos - base, [0.35, 0.0, 0.55], atol=1e-9)
        assert _margins_deg(model, dof_adr, q).min() > HOME_MARGIN_DEG, np.rad2deg(q)
        # planar by symmetry: joints 1, 3, 5, 7 at zero, J7 mid-range as TOOL_YAW intends
        np.testing.assert_allclose(q[[0, 2, 4, 6]], 0.0, atol=1e-6)


RELATIVE_MOVES = (
    [(dx, 0.0, 0.0) for dx in (-0.3, -0.15, 0.15, 0.3)]
    + [(0.0, dy, 0.0) for dy in (-0.3, 0.3)]
    + [(0.0, 0.0, yaw) for yaw in (-45.0, -22.5, 22.5, 45.0)]
)


@pytest.mark.parametrize(("dx", "dy", "yaw_deg"), RELATIVE_MOVES)
def test_formation_moves_stay_clear_of_the_limits(
    two_panda_scene: mujoco.MjModel, dx: float, dy: float, yaw_deg: float
) -> None:
    """As for the LWR in tests/test_models.py: grip points moved ±0.3 m or turned ±45° about their centre, tools
    still down, are reached from home with every joint ≥ 15° inside its range and the Jacobian not singular."""
    model, data = two_panda_scene, mujoco.MjData(two_panda_scene)
    grips = np.asarray(SCENE_FREE.grips)
    centre = grips.mean(axis=0)
    targets = (grips - centre) @ rotation_z(np.deg2rad(yaw_deg)).T + centre + [dx, dy, 0.0]
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for k in range(SCENE_FREE.n_arms):
        _, dof_adr = home.find_arm_addresses(model, k)
        q_home = _solve(model, data, k, grips[k], np.asarray(PANDA.posture))
        q = _solve(model, data, k, targets[k], q_home)
        assert _margins_deg(model, dof_adr, q).min() > SWEEP_MARGIN_DEG, np.rad2deg(q)
        mujoco.mj_jacSite(model, data, jacp, jacr, model.site(f"arm{k + 1}_ee").id)
        assert np.linalg.svd(np.vstack([jacp, jacr])[:, dof_adr], compute_uv=False).min() > SWEEP_MIN_SINGULAR


def _hold(model: mujoco.MjModel, q0: np.ndarray, torques: str) -> tuple[float, mujoco.MjData]:
    """Largest joint drift [rad] over 1 s with ctrl = MuJoCo's ``qfrc_bias`` (computed in the same step), Pinocchio's
    g(q) on the same file (what a controller built on the twin would send), or zero."""
    data = mujoco.MjData(model)
    pm = pin.buildModelFromMJCF(str(build.MODELS_DIR / "panda.xml"))
    pdata = pm.createData()
    data.qpos[:] = q0
    drift = 0.0
    for _ in range(round(1.0 / model.opt.timestep)):
        mujoco.mj_step1(model, data)
        if torques == "mujoco":
            data.ctrl[:] = data.qfrc_bias
        elif torques == "pinocchio":
            data.ctrl[:] = pin.computeGeneralizedGravity(pm, pdata, data.qpos)
        else:
            data.ctrl[:] = 0.0
        mujoco.mj_step2(model, data)
        drift = max(drift, np.abs(data.qpos - q0).max())
    return drift, data


@pytest.mark.parametrize("torques", ["mujoco", "pinocchio"])
def test_holds_still_under_gravity_compensation(arm_model: mujoco.MjModel, torques: str) -> None:
    model, data = arm_model, mujoco.MjData(arm_model)
    adr = np.arange(model.nv)
    q_home = home.solve_arm_ik(
        model,
        data,
        adr,
        adr,
        model.site("ee").id,
        np.array([0.35, 0.0, 0.55]),
        np.diag([-1.0, 1.0, -1.0]),
        np.asarray(PANDA.posture),
    )
    rng = np.random.default_rng(3)
    inner = 0.8 * model.jnt_range + 0.2 * model.jnt_range.mean(axis=1, keepdims=True)
    for q0 in [q_home, *rng.uniform(inner[:, 0], inner[:, 1], (3, model.nq))]:
        drift, data = _hold(model, q0, torques)
        assert drift < HOLD_DRIFT, (drift, np.rad2deg(q0))
        assert all(w.number == 0 for w in data.warning), [w.number for w in data.warning]
        # the torques stayed inside the motors' ranges (ctrl would have been clamped otherwise)
        assert (np.abs(data.qfrc_bias) < model.actuator_ctrlrange[:, 1]).all()
    drift, _ = _hold(model, q_home, "none")
    assert drift > 100 * HOLD_DRIFT  # the check can fail: without compensation the arm falls
