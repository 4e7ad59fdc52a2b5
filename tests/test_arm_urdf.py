"""models/arms/urdf*.py: a URDF arm becomes the MJCF arm whose dynamics are the URDF's (against Pinocchio's own URDF
reader), fixed links merge, moving side branches drop, collision primitives and STL meshes become capsules, every
table key is checked, and a scenario file brings a new arm in one table."""

from __future__ import annotations

import dataclasses
import math
import pickle
import shutil
import struct
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from test_pinocchio_agreement import TOLERANCE, compare_dynamics

from coopsim.errors import ConfigError
from models import build
from models.arms import ARMS, build_standalone_spec, get_arm
from models.arms.catalog import find_example_robot_urdf, read_builtin_tables
from models.arms.frames import compute_rotation_rpy
from models.arms.stl import fit_enclosing_capsule, read_stl_vertices
from models.arms.urdf import read_urdf_arm
from models.arms.urdf_arm import build_urdf_arm_spec, make_urdf_arm_model, read_arm

URDF_ARMS = ("panda", "ur5", "xarm7")


def _builtin_spec(name: str, **changes):
    spec = get_arm(name).add.args[0]
    return dataclasses.replace(spec, **changes) if changes else spec


def _urdf_without(path: Path, links: tuple[str, ...], folder: Path) -> Path:
    """A copy of the URDF without ``links`` and the joints to them (what the importer drops), for Pinocchio."""
    tree = ET.parse(path)
    root = tree.getroot()
    for element in list(root):
        if (element.tag == "link" and element.get("name") in links) or (
            element.tag == "joint" and element.find("child").get("link") in links
        ):
            root.remove(element)
    out = folder / path.name
    tree.write(out)
    return out


@pytest.mark.parametrize("name", URDF_ARMS)
def test_built_in_urdf_arm_has_the_dynamics_of_its_urdf(name: str, tmp_path: Path) -> None:
    """The MJCF arm (tool mass off: the URDF has none) against Pinocchio reading the URDF itself, with the table's
    armature: mass matrix, bias forces, the flange's position and Jacobian, at 100 random states; and the flange
    frame with the tool's rotation is the wrist site's orientation."""
    spec = _builtin_spec(name, tool_mass=0.0)
    arm = read_arm(spec)
    model = build_standalone_spec(name, make_urdf_arm_model(spec).add).compile()
    pm = pin.buildModelFromUrdf(str(_urdf_without(Path(spec.urdf), arm.dropped_links, tmp_path)))
    assert pm.nv == model.nv == len(arm.hinges)
    assert [pm.names[j] for j in range(1, pm.njoints)] == [h.urdf_name for h in arm.hinges]
    pm.armature = np.asarray(spec.armature)
    flange = pm.getFrameId(spec.flange_link)
    adr = np.arange(model.nv)
    points = [(mujoco.mjtObj.mjOBJ_SITE, model.site("wrist").id, flange)]
    errors = compare_dynamics(model, pm, adr, adr, points, np.random.default_rng(21))
    assert errors.worst() < TOLERANCE, errors
    # the joints' ranges, torque limits and the URDF's total mass
    np.testing.assert_allclose(model.jnt_range, np.column_stack([pm.lowerPositionLimit, pm.upperPositionLimit]),
                               atol=1e-12)
    np.testing.assert_array_equal(model.actuator_ctrlrange[:, 1], spec.torque_limits)
    assert model.body_subtreemass[0] == pytest.approx(sum(i.mass for i in pm.inertias), rel=1e-12)
    data, pdata = mujoco.MjData(model), pm.createData()
    for q in np.random.default_rng(22).uniform(model.jnt_range[:, 0], model.jnt_range[:, 1], (10, model.nq)):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        pin.framesForwardKinematics(pm, pdata, q)
        R_tool = pdata.oMf[flange].rotation @ compute_rotation_rpy(spec.tool_rpy)
        np.testing.assert_allclose(data.site("wrist").xmat.reshape(3, 3), R_tool, atol=1e-12)
        np.testing.assert_allclose(data.site("ee").xpos, pdata.oMf[flange].translation + spec.tool_length
                                   * R_tool[:, 2], atol=1e-12)


def test_the_dynamics_check_can_fail(tmp_path: Path) -> None:
    """A URDF arm whose armature the Pinocchio twin lacks is caught."""
    spec = _builtin_spec("ur5", tool_mass=0.0)
    model = build_standalone_spec("ur5", make_urdf_arm_model(spec).add).compile()
    pm = pin.buildModelFromUrdf(spec.urdf)
    adr = np.arange(model.nv)
    errors = compare_dynamics(model, pm, adr, adr, [], np.random.default_rng(23))
    assert errors.mass_matrix == pytest.approx(0.1, abs=1e-9)


def test_built_ins_are_listed_and_an_unknown_name_is_an_error() -> None:
    assert list(ARMS) == ["lwr", *read_builtin_tables()]  # the LWR in code, then one arm per catalogue table
    assert (get_arm("ur5").n_joints, get_arm("xarm7").n_joints) == (6, 7)
    with pytest.raises(ConfigError, match=f"unknown arm model 'ur9'; available arm models: {', '.join(ARMS)}$"):
        get_arm("ur9")
    with pytest.raises(ConfigError, match="unknown arm model 'kuka'"):  # no longer silently a Panda
        build.build_arm_xml("kuka")


def test_ur5_and_xarm7_read_as_stated() -> None:
    """Joint counts, torque limits, the UR5's 17.0 kg of moving links; nothing dropped, every mesh read (STL)."""
    ur5, xarm = read_arm(_builtin_spec("ur5")), read_arm(_builtin_spec("xarm7"))
    assert [h.effort for h in ur5.hinges] == [150.0] * 3 + [28.0] * 3
    assert [h.effort for h in xarm.hinges] == [50.0, 50.0, 30.0, 30.0, 30.0, 20.0, 20.0]
    assert [h.damping for h in xarm.hinges] == [10.0, 10.0, 5.0, 5.0, 5.0, 2.0, 2.0]
    assert sum(b.inertial.mass for b in ur5.bodies[1:]) == pytest.approx(17.0, abs=0.01)
    assert ur5.bodies[0].links == ("world", "base_link", "base") and "tool0" in ur5.bodies[-1].links
    for arm in (ur5, xarm):
        assert arm.dropped_links == () and arm.unread_meshes == ()
        assert all(g.kind == "capsule" for b in arm.bodies for g in b.geoms if g.size[0] > 0.01)


def test_panda_drops_its_fingers_and_hands_its_hand_to_the_tool() -> None:
    arm = read_arm(_builtin_spec("panda"))
    assert set(arm.dropped_links) == {"panda_leftfinger", "panda_rightfinger"}
    assert [p.link for p in arm.tool_parts] == ["panda_hand", "panda_hand_tcp"]
    assert arm.tool_parts[0].inertial.mass == 0.73
    # every cylinder of panda_collision.urdf has its two end spheres: all capsules
    assert {g.kind for b in arm.bodies for g in b.geoms} == {"capsule"}


# --- a small URDF written here: merging, dropping, geometry --------------------------------------------------------
def _write_stl(path: Path, vertices: np.ndarray) -> None:
    """A binary STL of triangles (v0, v_i, v_i+1) fanned over ``vertices``."""
    triangles = [(vertices[0], vertices[i], vertices[i + 1]) for i in range(1, len(vertices) - 1)]
    with path.open("wb") as fh:
        fh.write(b"\0" * 80 + struct.pack("<I", len(triangles)))
        for tri in triangles:
            fh.write(struct.pack("<12fH", 0, 0, 0, *np.ravel(tri), 0))


SMALL_URDF = """<robot name="small">
  <link name="base"><inertial><mass value="2"/><inertia ixx="0.01" iyy="0.01" izz="0.01"/></inertial>
    <collision><geometry><box size="0.2 0.2 0.1"/></geometry></collision></link>
  <joint name="a" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="40"/><dynamics damping="0.7"/></joint>
  <link name="l1"><inertial><origin xyz="0 0 0.2"/><mass value="1"/>
      <inertia ixx="0.02" iyy="0.02" izz="0.001"/></inertial>
    <collision><origin xyz="0 0 0.2"/><geometry><cylinder radius="0.05" length="0.3"/></geometry></collision>
    <collision><origin xyz="0 0 0.05"/><geometry><sphere radius="0.05"/></geometry></collision>
    <collision><origin xyz="0 0 0.35"/><geometry><sphere radius="0.05"/></geometry></collision></link>
  <joint name="lump" type="fixed"><parent link="l1"/><child link="motor"/><origin xyz="0.1 0 0.3" rpy="0 1.5707963267948966 0"/></joint>
  <link name="motor"><inertial><origin xyz="0 0 0.05"/><mass value="0.5"/>
      <inertia ixx="0.001" iyy="0.002" izz="0.003"/></inertial>
    <collision><geometry><mesh filename="motor.stl" scale="0.001 0.001 0.001"/></geometry></collision></link>
  <joint name="b" type="continuous"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.4" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/><limit effort="10"/></joint>
  <link name="l2"><inertial><mass value="0.8"/><inertia ixx="0.004" iyy="0.004" izz="0.002"/></inertial>
    <collision><geometry><mesh filename="package://small/meshes/l2.dae"/></geometry></collision></link>
  <joint name="flange_joint" type="fixed"><parent link="l2"/><child link="flange"/><origin xyz="0 0 0.15"/></joint>
  <link name="flange"/>
  <joint name="finger" type="prismatic"><parent link="flange"/><child link="finger"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.04" effort="5"/></joint>
  <link name="finger"><inertial><mass value="0.1"/><inertia ixx="1e-5" iyy="1e-5" izz="1e-5"/></inertial></link>
</robot>
"""


@pytest.fixture(scope="module")
def small_urdf(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("small")
    rng = np.random.default_rng(5)
    cloud = rng.normal(0.0, 1.0, (40, 3)) * [20.0, 20.0, 60.0]  # a cigar 6 cm long in mm, along z
    _write_stl(folder / "motor.stl", cloud)
    (folder / "small.urdf").write_text(SMALL_URDF, encoding="utf-8")
    return folder / "small.urdf"


def test_fixed_links_merge_by_the_parallel_axis_theorem(small_urdf: Path) -> None:
    arm = read_urdf_arm(small_urdf, "flange")
    l1 = arm.bodies[1]
    assert l1.links == ("l1", "motor") and len(arm.hinges) == 2
    # by hand: the motor's frame is turned 90° about y, its com 0.05 m along its own z: at (0.15, 0, 0.3) in l1
    R = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    c_motor = np.array([0.1, 0.0, 0.3]) + R @ [0.0, 0.0, 0.05]
    com = (1.0 * np.array([0.0, 0.0, 0.2]) + 0.5 * c_motor) / 1.5
    inertia = np.zeros((3, 3))
    for m, c, I in ((1.0, np.array([0, 0, 0.2]), np.diag([0.02, 0.02, 0.001])),
                    (0.5, c_motor, R @ np.diag([0.001, 0.002, 0.003]) @ R.T)):
        d = c - com
        inertia += I + m * (d @ d * np.eye(3) - np.outer(d, d))
    assert l1.inertial.mass == 1.5
    np.testing.assert_allclose(l1.inertial.com, com, atol=1e-15)
    np.testing.assert_allclose(l1.inertial.inertia, inertia, atol=1e-15)
    # the continuous joint gets ±360°, the finger (prismatic, beyond the flange) is dropped
    b = arm.hinges[1]
    assert (b.lower, b.upper, b.effort, b.damping) == (-2 * math.pi, 2 * math.pi, 10.0, 0.0)
    assert arm.hinges[0].damping == 0.7 and arm.dropped_links == ("finger",)


def test_collision_geometry_from_primitives_and_meshes(small_urdf: Path) -> None:
    arm = read_urdf_arm(small_urdf, "flange", link_radius=0.03)
    base, l1, l2 = arm.bodies
    assert [g.kind for g in base.geoms] == ["box"] and base.geoms[0].size == (0.1, 0.1, 0.05)
    capsule, motor = l1.geoms
    assert capsule.kind == "capsule" and capsule.size == (0.05,)
    np.testing.assert_allclose(capsule.fromto, [0, 0, 0.05, 0, 0, 0.35], atol=1e-15)
    # the STL (in mm, scaled) becomes a capsule holding every vertex, in l1's frame, along the motor's x
    vertices = read_stl_vertices(small_urdf.parent / "motor.stl") * 0.001
    R = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    in_l1 = vertices @ R.T + [0.1, 0.0, 0.3]
    a, b = motor.fromto[:3], motor.fromto[3:]
    assert abs((b - a) @ [1.0, 0.0, 0.0]) / np.linalg.norm(b - a) > 0.95  # the cigar's axis: the motor's z = l1's x
    assert _distance_to_segment(in_l1, a, b).max() <= motor.size[0] + 1e-12
    # the .dae cannot be read: a bone capsule from l2's origin to the flange, of link_radius
    assert arm.unread_meshes == ("l2: package://small/meshes/l2.dae",)
    assert l2.geoms[-1].size == (0.03,)
    np.testing.assert_allclose(l2.geoms[-1].fromto, [0, 0, 0, 0, 0, 0.15], atol=1e-15)


def _distance_to_segment(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    t = np.clip((points - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
    return np.linalg.norm(points - (a + np.outer(t, b - a)), axis=1)


def test_enclosing_capsule_is_tight_and_the_check_can_fail() -> None:
    rng = np.random.default_rng(9)
    for scale in ([1.0, 1.0, 4.0], [3.0, 0.5, 0.5], [1.0, 1.0, 1.0]):
        points = rng.normal(0.0, 1.0, (300, 3)) * scale
        cap = fit_enclosing_capsule(points)
        if cap.is_sphere:
            distance = np.linalg.norm(points - cap.start, axis=1)
        else:
            distance = _distance_to_segment(points, cap.start, cap.end)
        assert distance.max() <= cap.radius + 1e-12
        assert distance.max() > cap.radius - 1e-9  # touching: the radius is no larger than it must be
        assert (distance > 0.99 * cap.radius).any()  # a 1 % thinner capsule would leave a point out


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"flange_link": "nowhere"}, r"no link 'nowhere' for flange_link; links: base, l1"),
        ({"posture_deg": [0.0]}, r"posture_deg: expected 2 numbers"),
        ({"posture_deg": [0.0, 400.0]}, r"posture_deg\[1\] = 400.0° is outside joint 'b''s range"),
        ({"tool_rpy_deg": [90.0, 0.0, 0.0]}, r"tool_rpy_deg: the tool's z axis must be the last joint's \(b\) axis"),
        ({"armature": [0.1, 0.2, 0.3]}, r"armature: expected 2 numbers"),
        ({"damping": -1.0}, r"damping\[0\] must be a finite number >= 0"),
        ({"tool_mass": 0.5, "tool_length": 0.0}, r"tool_mass 0.5 kg needs tool_length > 0"),
        ({"colour": "red"}, r"unknown key\(s\) 'colour'; valid keys: urdf, example_robot_data"),
        ({"example_robot_data": "ur5"}, r"missing key\(s\) urdf or example_robot_data \(exactly one\)"),
        ({"urdf": "missing.urdf"}, r"arms.mine.urdf: no file at"),
        ({"torque_limits": [10.0, 0.0]}, r"torque_limits\[1\] must be a finite number > 0"),
    ],
)
def test_every_table_key_is_checked(small_urdf: Path, change: dict, message: str) -> None:
    table = {"urdf": small_urdf.name, "flange_link": "flange", "tool_length": 0.1, "posture_deg": [0.0, 30.0],
             **change}
    with pytest.raises(ConfigError, match=message):
        build_urdf_arm_spec("mine", table, small_urdf.parent)


def test_a_urdf_without_effort_needs_torque_limits(small_urdf: Path, tmp_path: Path) -> None:
    text = small_urdf.read_text().replace('effort="10"', 'effort="0"')
    (tmp_path / "noeffort.urdf").write_text(text)
    (tmp_path / "motor.stl").write_bytes((small_urdf.parent / "motor.stl").read_bytes())
    table = {"urdf": "noeffort.urdf", "flange_link": "flange", "tool_length": 0.1, "posture_deg": [0.0, 0.0]}
    with pytest.raises(ConfigError, match=r"torque_limits\[1\] must be a finite number > 0; received 0.0"):
        build_urdf_arm_spec("mine", table, tmp_path)
    spec = build_urdf_arm_spec("mine", {**table, "torque_limits": [40, 10]}, tmp_path)
    assert spec.torque_limits == (40.0, 10.0)


def test_example_robot_data_names_are_listed() -> None:
    assert find_example_robot_urdf("ur5").name == "ur5_robot.urdf"
    with pytest.raises(ConfigError, match="unknown robot 'kinova'; names: panda, ur3, ur5"):
        find_example_robot_urdf("kinova")


# --- a new arm in one table of a scenario file ------------------------------------------------------------------
def test_a_scenario_file_brings_its_own_urdf_arm(tmp_path: Path) -> None:
    """One [arms.*] table (a UR5 URDF copied next to the file, a relative path) and the team naming it: the scene
    builds, its arms are that URDF's, the scenario pickles (for a process pool), and the table name may not shadow a
    built-in."""
    from coopsim.scenario import load_scenario
    from sim.scene import load_scene

    robots = find_example_robot_urdf("ur5").parents[2]
    shutil.copytree(robots / "ur_description", tmp_path / "ur_description")
    text = """base = "ur5_bar"
[arms.lab_ur5]
urdf = "ur_description/urdf/ur5_robot.urdf"
flange_link = "tool0"
tool_length = 0.15
tool_mass = 1.0
posture_deg = [0, -60, 100, -130, -90, 0]
armature = 0.05
[team]
arms = ["lab_ur5", "ur5"]
"""
    (tmp_path / "lab.toml").write_text(text)
    scenario = load_scenario(tmp_path / "lab.toml")
    assert scenario.team.arms == ("lab_ur5", "ur5") and scenario.team.custom_arms[0].name == "lab_ur5"
    assert pickle.loads(pickle.dumps(scenario)) == scenario
    scene = load_scene(scenario.team)
    m = scene.model
    assert scene.joint_counts == (6, 6)
    assert m.body("arm1_tool").mass[0] == pytest.approx(1.0) and m.body("arm2_tool").mass[0] == pytest.approx(0.5)
    np.testing.assert_allclose(m.dof_armature[scene.ids.arm_dof_adr[0]], 0.05)
    np.testing.assert_allclose(m.site("arm1_ee").pos, [0.0, 0.0, 0.15])
    (tmp_path / "clash.toml").write_text(text.replace("lab_ur5", "ur5"))
    with pytest.raises(ConfigError, match=r"must have new, distinct names; \['ur5'\] already name a built-in"):
        load_scenario(tmp_path / "clash.toml")


def test_the_example_scenario_file_builds() -> None:
    """scenarios/urdf_arm.toml (docs/your_arm.md): a UR3 that is no built-in, from one table."""
    from coopsim.scenario import load_scenario
    from sim.scene import load_scene

    scenario = load_scenario(Path(__file__).resolve().parents[1] / "scenarios" / "urdf_arm.toml")
    assert scenario.team.arms == ("lab_ur3", "lab_ur3") and "lab_ur3" not in ARMS
    scene = load_scene(scenario.team)
    data = scene.make_data()
    np.testing.assert_allclose(data.site_xpos[scene.ids.ee_site_ids], scenario.team.grips, atol=1e-5)
    assert scene.joint_counts == (6, 6)
