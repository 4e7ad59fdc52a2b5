"""models: the arm as stated, the builder's output equal to the committed files, and files Pinocchio reads whole."""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from coopsim.errors import ConfigError
from models import build, home
from models.arms import lwr as arm
from models.build import find_model_text_difference
from models.layout import SCENE_BAR, SCENE_FREE, ObjectSpec, SceneLayout, make_triangle_layout, rotation_z

FILES = ("lwr.xml", "panda.xml", "ur5.xml", "xarm7.xml", "scene_paper_bar.xml", "scene_paper_free.xml",
         "scene_panda_bar.xml", "scene_three_arm_plate.xml", "scene_four_arm_plate.xml", "scene_ur5_bar.xml",
         "scene_mixed_bar.xml", "scene_four_arm_box.xml", "scene_ur5_panda_bar.xml", "scene_two_base_bar.xml",
         "scene_four_base_box.xml", "scene_six_base_ring.xml")
NAMED = {
    "body": mujoco.mjtObj.mjOBJ_BODY,
    "joint": mujoco.mjtObj.mjOBJ_JOINT,
    "geom": mujoco.mjtObj.mjOBJ_GEOM,
    "site": mujoco.mjtObj.mjOBJ_SITE,
    "actuator": mujoco.mjtObj.mjOBJ_ACTUATOR,
    "sensor": mujoco.mjtObj.mjOBJ_SENSOR,
    "equality": mujoco.mjtObj.mjOBJ_EQUALITY,
    "key": mujoco.mjtObj.mjOBJ_KEY,
    "light": mujoco.mjtObj.mjOBJ_LIGHT,
}
COUNT = {
    "body": "nbody",
    "joint": "njnt",
    "geom": "ngeom",
    "site": "nsite",
    "actuator": "nu",
    "sensor": "nsensor",
    "equality": "neq",
    "key": "nkey",
    "light": "nlight",
}


@pytest.fixture(scope="module")
def built() -> dict[str, str]:
    return build.build_all()


@pytest.fixture(scope="module")
def plate_model() -> mujoco.MjModel:
    return build.build_scene_spec(make_triangle_layout()).compile()




def test_committed_files_equal_the_builder_output(built: dict[str, str]) -> None:
    stale = {name: find_model_text_difference((build.MODELS_DIR / name).read_text(encoding="utf-8"), text)
             for name, text in built.items()}
    stale = {name: where for name, where in stale.items() if where is not None}
    assert not stale, f"run python -m models.build: {stale} differ"


def test_the_text_comparison_sees_a_changed_digit_and_a_changed_word(built: dict[str, str]) -> None:
    text = built["scene_paper_bar.xml"]
    assert find_model_text_difference(text, text) is None
    assert 'mass="2.5"' in text  # the edits below change the file: the comparison can fail
    assert find_model_text_difference(text, text.replace('mass="2.5"', 'mass="2.50002"', 1)) is None  # last digit
    assert re.fullmatch(r"line \d+, number \d+: 2.5001 against 2.5",
                        find_model_text_difference(text, text.replace('mass="2.5"', 'mass="2.5001"', 1)))
    assert re.match(r"line \d+: ", find_model_text_difference(text, text.replace('mass="2.5"', 'mass="2.5" ', 1)))
    assert re.fullmatch(r"\d+ lines against \d+", find_model_text_difference(text, text + "\n<!-- -->"))


def test_check_mode_reports_a_stale_file(tmp_path: Path, built: dict[str, str]) -> None:
    for name, text in built.items():
        (tmp_path / name).write_text(text, encoding="utf-8")
    assert build.main(["--check", "--out", str(tmp_path)]) == 0
    (tmp_path / "scene_paper_bar.xml").write_text(built["scene_paper_bar.xml"].replace('mass="2.5"', 'mass="2.6"', 1))
    assert build.main(["--check", "--out", str(tmp_path)]) == 1


@pytest.mark.parametrize("name", FILES)
def test_every_element_is_named(name: str) -> None:
    model = mujoco.MjModel.from_xml_path(str(build.MODELS_DIR / name))
    for kind, objtype in NAMED.items():
        first = 1 if kind == "body" else 0  # the world body
        unnamed = [
            i for i in range(first, getattr(model, COUNT[kind])) if not mujoco.mj_id2name(model, objtype, i)
        ]
        assert not unnamed, f"{name}: unnamed {kind}s {unnamed}"


def test_every_element_of_the_plate_scene_is_named(plate_model: mujoco.MjModel) -> None:
    for kind, objtype in NAMED.items():
        first = 1 if kind == "body" else 0
        assert all(
            mujoco.mj_id2name(plate_model, objtype, i)
            for i in range(first, getattr(plate_model, COUNT[kind]))
        )


@pytest.mark.parametrize("name", FILES)
def test_files_suit_pinocchio_reader(name: str) -> None:
    """One root body holding everything, no <frame>/<include>, settings pinned; Pinocchio reads every joint and
    all the mass."""
    path = build.MODELS_DIR / name
    root = ET.parse(path).getroot()
    assert root.find(".//frame") is None and root.find(".//include") is None
    assert len(root.find("worldbody").findall("body")) == 1
    option = root.find("option")
    assert option.get("timestep") == "0.001" and option.get("integrator") == "implicitfast"
    for connect in root.iter("connect"):
        assert connect.get("solref") == "0.002" and connect.get("solimp") is not None
    model = mujoco.MjModel.from_xml_path(str(path))
    pm = pin.buildModelFromMJCF(str(path))
    assert pm.njoints - 1 == model.njnt and pm.nv == model.nv
    assert sum(inertia.mass for inertia in pm.inertias) == pytest.approx(model.body_subtreemass[0], abs=1e-9)


def test_arm_mass_and_inertias_are_physical() -> None:
    model = mujoco.MjModel.from_xml_path(str(build.MODELS_DIR / "lwr.xml"))
    assert arm.compute_arm_mass() == pytest.approx(16.0)
    assert model.body_subtreemass[0] == pytest.approx(16.0, abs=1e-6)
    for b in range(1, model.nbody):
        I1, I2, I3 = model.body_inertia[b]
        assert min(I1, I2, I3) > 0 and I1 + I2 >= I3 and I2 + I3 >= I1 and I1 + I3 >= I2, model.body(b).name


def test_arm_kinematics_as_stated() -> None:
    """At q = 0: joint 2 at 0.3105 m, joint 4 0.40 m above it, joint 6 0.39 m above that, flange 0.078 m further;
    axes z, y, z, y, z, y, z; the ee on the J7 axis."""
    model = mujoco.MjModel.from_xml_path(str(build.MODELS_DIR / "lwr.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    anchor = {i: data.xanchor[model.joint(f"j{i}").id] for i in range(1, 8)}
    assert anchor[2][2] == pytest.approx(0.3105)
    assert anchor[4][2] - anchor[2][2] == pytest.approx(0.40)
    assert anchor[6][2] - anchor[4][2] == pytest.approx(0.39)
    assert data.site("wrist").xpos[2] - anchor[6][2] == pytest.approx(0.078)
    axes = np.array([data.xaxis[model.joint(f"j{i}").id] for i in range(1, 8)])
    np.testing.assert_allclose(axes, [[0, 0, 1], [0, 1, 0]] * 3 + [[0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(data.site("ee").xpos[:2], 0.0, atol=1e-12)


def test_three_arm_plate_scene_builds_and_compiles(plate_model: mujoco.MjModel) -> None:
    data = mujoco.MjData(plate_model)
    mujoco.mj_resetDataKeyframe(plate_model, data, 0)
    mujoco.mj_forward(plate_model, data)
    layout = make_triangle_layout()
    ee = [data.site(f"arm{k + 1}_ee").xpos for k in range(3)]
    np.testing.assert_allclose(ee, layout.grips, atol=1e-3)
    assert plate_model.neq == 4 and plate_model.nu == 3 * 7 + 3


def test_bad_layouts_are_rejected() -> None:
    mounts, grips = SCENE_BAR.mounts, SCENE_BAR.grips
    with pytest.raises(ConfigError, match="one grip point per mount"):
        SceneLayout("x", mounts, grips[:1], (0.0, 0.0, 0.0))
    with pytest.raises(ConfigError, match="unknown object kind 'rope'"):
        SceneLayout("x", mounts, grips, (0.0, 0.0, 0.0), ObjectSpec("rope", 1.0))
    three = make_triangle_layout()
    with pytest.raises(ConfigError, match="a bar is held by exactly 2 arms; received 3"):
        SceneLayout("x", three.mounts, three.grips, (0.0, 0.0, 0.0), ObjectSpec("bar", 1.0))
    with pytest.raises(
        ConfigError,
        match=r"grips: expected one finite \(x, y, z\) per arm, shape \(2, 3\), but "
        r"received shape \(2, 2\)",
    ):
        SceneLayout("x", mounts, ((1.0, 2.0), (1.0, 1.5)), (0.0, 0.0, 0.0))
    with pytest.raises(ConfigError, match=r"postures\[0\]: expected 7 joint angles \[rad\] for arm model 'lwr'"):
        SceneLayout("x", mounts, grips, (0.0, 0.0, 0.0), postures=((0.0, 0.8), (0.0,) * 7))
    with pytest.raises(ConfigError, match="unknown arm model 'ur9'; available arm models: lwr, panda, ur5, xarm7"):
        SceneLayout("x", mounts, grips, (0.0, 0.0, 0.0), arms=("lwr", "ur9"))
    with pytest.raises(ConfigError, match="a plate is held by at least 3 arms; received 2"):
        SceneLayout("x", mounts, grips, (0.0, 0.0, 0.0), ObjectSpec("plate", 1.0))
    with pytest.raises(ConfigError, match=r"platform_home: expected \(x, y, yaw\)"):
        SceneLayout("x", mounts, grips, (0.0, 0.0))


def test_unreachable_grip_point_is_a_clear_error() -> None:
    far = SceneLayout(
        "far", SCENE_FREE.mounts, ((3.5, 2.08, 1.0), (3.5, 1.52, 1.0)), SCENE_FREE.platform_home
    )
    with pytest.raises(ConfigError, match="within the arm's reach"):
        build.build_scene_spec(far)


RELATIVE_MOVES = (
    [(dx, 0.0, 0.0) for dx in (-0.3, -0.15, 0.15, 0.3)]
    + [(0.0, dy, 0.0) for dy in (-0.3, 0.3)]
    + [(0.0, 0.0, yaw) for yaw in (-45.0, -22.5, 22.5, 45.0)]
)


@pytest.mark.parametrize(("dx", "dy", "yaw_deg"), RELATIVE_MOVES)
def test_arms_have_margin_for_the_formation_moving_on_the_platform(
    dx: float, dy: float, yaw_deg: float
) -> None:
    """With the platform at home, the grip points moved by ±0.3 m along x or y, or the formation turned ±45° about
    its centre, are reached with the tools still pointing down, every joint ≥ 3° inside its range, not singular."""
    model = mujoco.MjModel.from_xml_path(str(build.MODELS_DIR / "scene_paper_free.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    layout = SCENE_FREE
    grips = np.asarray(layout.grips)
    centre = grips.mean(axis=0)
    targets = (grips - centre) @ rotation_z(np.deg2rad(yaw_deg)).T + centre + [dx, dy, 0.0]
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for k in range(layout.n_arms):
        qpos_adr, dof_adr = home.find_arm_addresses(model, k)
        site = model.site(f"arm{k + 1}_ee").id
        q = home.solve_arm_ik(
            model,
            data,
            qpos_adr,
            dof_adr,
            site,
            targets[k],
            layout.tool_rotation_home(k),
            data.qpos[qpos_adr].copy(),
        )
        limits = model.jnt_range[model.dof_jntid[dof_adr]]
        assert np.rad2deg(np.minimum(limits[:, 1] - q, q - limits[:, 0])).min() > 3.0
        mujoco.mj_jacSite(model, data, jacp, jacr, site)
        assert np.linalg.svd(np.vstack([jacp, jacr])[:, dof_adr], compute_uv=False).min() > 0.05


SMALL_MOVES = (
    [(dx, 0.0, 0.0) for dx in (-0.15, 0.15)] + [(0.0, dy, 0.0) for dy in (-0.15, 0.15)]
    + [(0.0, 0.0, yaw) for yaw in (-22.5, 22.5)]
)
NEW_BUILT_IN_MARGINS = {"ur5_bar": (60.0, 0.12), "mixed_bar": (10.0, 0.1), "four_arm_box": (40.0, 0.12),
                        "ur5_panda_bar": (20.0, 0.12), "two_base_bar": (10.0, 0.15), "four_base_box": (40.0, 0.12),
                        "six_base_ring": (10.0, 0.15)}
"""Smallest joint margin [deg] and smallest ee-Jacobian singular value the sweep below must keep (measured: ur5_bar
72.0° / 0.150, mixed_bar 11.7° / 0.123 (the LWR's margin; the xArm7 keeps 51°), four_arm_box 47.7° / 0.165; a run
keeps the formation within millimetres of its home relative to the platform); ur5_panda_bar 26.0° / 0.150 (the
Panda's margin; the UR5 keeps 72°); the teams of several bases, bases at home: two_base_bar 11.7° / 0.178 (the paper's
arms where they stand on its platform), four_base_box 47.7° / 0.165 (four_arm_box's arms where they stand),
six_base_ring 11.7° / 0.178 (the paper's arm-to-grip geometry; turning the 1.5 m plate by 22.5° moves each grip
point 0.29 m)."""


@pytest.mark.parametrize("name", list(NEW_BUILT_IN_MARGINS))
def test_new_built_ins_have_margin_for_the_formation_moving_on_the_platform(name: str) -> None:
    """As above for the new built-ins, whose arms (UR5, xArm7, the LWR with a side grasp) were placed by this sweep:
    formation moved ±0.15 m or turned ±22.5° relative to the platform, tools as at home."""
    layout = build.BUILT_IN_LAYOUTS[name]
    model = mujoco.MjModel.from_xml_path(str(build.MODELS_DIR / f"{layout.name}.xml"))
    data = mujoco.MjData(model)
    grips = np.asarray(layout.grips)
    centre = grips.mean(axis=0)
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    margin, singular = np.inf, np.inf
    for dx, dy, yaw_deg in SMALL_MOVES:
        mujoco.mj_resetDataKeyframe(model, data, 0)
        targets = (grips - centre) @ rotation_z(np.deg2rad(yaw_deg)).T + centre + [dx, dy, 0.0]
        for k in range(layout.n_arms):
            qpos_adr, dof_adr = home.find_arm_addresses(model, k, layout.joint_counts[k])
            site = model.site(f"arm{k + 1}_ee").id
            q = home.solve_arm_ik(model, data, qpos_adr, dof_adr, site, targets[k], layout.tool_rotation_home(k),
                                  data.qpos[qpos_adr].copy())
            limits = model.jnt_range[model.dof_jntid[dof_adr]]
            margin = min(margin, np.rad2deg(np.minimum(limits[:, 1] - q, q - limits[:, 0])).min())
            mujoco.mj_jacSite(model, data, jacp, jacr, site)
            singular = min(singular, np.linalg.svd(np.vstack([jacp, jacr])[:, dof_adr], compute_uv=False).min())
    low_margin, low_singular = NEW_BUILT_IN_MARGINS[name]
    assert margin > low_margin and singular > low_singular, (margin, singular)
