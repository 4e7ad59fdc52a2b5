"""sim.scene: loading by name or path, names resolved to ids, the home keyframe and what it holds."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from coopsim.errors import ConfigError
from models import build
from models.layout import REACH, make_triangle_layout
from sim.scene import Scene, load_scene

PAPER_GRIPS = np.array([[1.769, 2.08, 1.0], [1.769, 1.52, 1.0]])
HOLD_STEPS = 1000
"""1 s at the files' 1 ms step."""


@pytest.fixture(scope="module")
def bar() -> Scene:
    return load_scene("bar")


@pytest.fixture(scope="module")
def free() -> Scene:
    return load_scene("free")


@pytest.fixture(scope="module")
def plate_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("plate") / "scene_plate3.xml"
    path.write_text(build.build_scene_xml(make_triangle_layout()), encoding="utf-8")
    return path


def hold_home(scene: Scene, steps: int = HOLD_STEPS) -> tuple[mujoco.MjData, np.ndarray, np.ndarray]:
    """Step from home with the arm motors set to the holding torques every step; (data, home qpos, home ee)."""
    data = scene.make_data()
    qpos0, ee0 = data.qpos.copy(), data.site_xpos[scene.ids.ee_site_ids].copy()
    for _ in range(steps):
        data.ctrl[scene.ids.actuator_ids] = scene.compute_holding_qfrc(data)[scene.ids.dof_adr]
        mujoco.mj_step(scene.model, data)
    mujoco.mj_forward(scene.model, data)
    return data, qpos0, ee0


def warnings_of(data: mujoco.MjData) -> dict[str, int]:
    return {
        mujoco.mjtWarning(i).name: int(data.warning[i].number)
        for i in range(len(data.warning))
        if data.warning[i].number
    }


def closure_violation(scene: Scene, data: mujoco.MjData) -> float:
    """Largest distance between the two sites of any closing connect [m]."""
    m = scene.model
    return max(
        (
            np.linalg.norm(data.site_xpos[m.eq_obj1id[e]] - data.site_xpos[m.eq_obj2id[e]])
            for e in scene.ids.closure_eq_ids
        ),
        default=0.0,
    )


def test_load_by_name_and_path(bar: Scene) -> None:
    assert bar.name == "bar" and bar.n_arms == 2
    by_path = load_scene(bar.path)
    np.testing.assert_array_equal(by_path.ids.arm_qpos_adr, bar.ids.arm_qpos_adr)


def test_unknown_scene_lists_the_scenes(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"unknown scenario 'barr'; built-in scenarios: paper_bar, paper_free.*bar = paper_bar"):
        load_scene("barr")
    with pytest.raises(
        ConfigError, match=r"scene '.*missing\.xml': expected a SceneLayout or the path of an existing .xml"
    ):
        load_scene(tmp_path / "missing.xml")
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body/></mujoco>", encoding="utf-8")
    with pytest.raises(ConfigError, match="does not load in MuJoCo"):
        load_scene(broken)


def test_bar_tension_needs_a_bar(free: Scene) -> None:
    assert free.ids.bar_axial_dof_adr is None and free.bar_axial_stiffness is None
    with pytest.raises(ConfigError, match="scene 'free' has no bar_axial joint"):
        free.read_bar_tension(free.make_data())


def test_missing_element_lists_the_available_names(tmp_path: Path) -> None:
    spec = mujoco.MjSpec.from_file(str(build.MODELS_DIR / "scene_paper_free.xml"))
    spec.delete(spec.sensor("arm2_wrist_torque"))
    path = tmp_path / "broken.xml"
    path.write_text(spec.to_xml(), encoding="utf-8")
    with pytest.raises(
        ConfigError, match=r"no sensor named 'arm2_wrist_torque'.*arm1_wrist_torque, arm2_wrist_force"
    ):
        Scene(path)


def test_two_objects_are_refused(tmp_path: Path) -> None:
    spec = mujoco.MjSpec.from_file(str(build.MODELS_DIR / "scene_paper_bar.xml"))
    spec.worldbody.add_body(name="plate", pos=[0.0, 0.0, 2.0])
    path = tmp_path / "two_objects.xml"
    path.write_text(spec.to_xml(), encoding="utf-8")
    with pytest.raises(ConfigError, match="expected at most one object body but found bar, plate"):
        Scene(path)


def test_ids_point_at_the_named_elements(bar: Scene) -> None:
    m, ids = bar.model, bar.ids
    for k in range(bar.n_arms):
        for i in range(7):
            assert m.joint(ids.arm_joint_ids[k, i]).name == f"arm{k + 1}_j{i + 1}"
            assert m.actuator(ids.arm_actuator_ids[k, i]).trnid[0] == ids.arm_joint_ids[k, i]
        assert m.site(ids.ee_site_ids[k]).name == f"arm{k + 1}_ee"
    assert [m.joint(j).name for j in ids.object_joint_ids] == ["bar_arm1_yaw", "bar_axial", "bar_arm2_yaw"]
    assert [m.equality(e).name for e in ids.closure_eq_ids] == ["bar_arm2_connect_a", "bar_arm2_connect_b"]
    assert bar.bar_axial_stiffness == 2e5 and bar.bar_axial_damping == 200.0


def test_joint_ranges_and_torque_limits_as_stated(bar: Scene) -> None:
    stated_range = np.deg2rad([170, 120, 170, 120, 170, 120, 170])
    stated_torque = np.array([176, 176, 100, 100, 100, 38, 38])
    for k in range(bar.n_arms):
        # the file keeps 6 significant digits: 2.0944 rad is 120.0003°
        np.testing.assert_allclose(bar.arm_joint_ranges[k, :, 1], stated_range, atol=1e-5)
        np.testing.assert_allclose(bar.arm_joint_ranges[k, :, 0], -stated_range, atol=1e-5)
        np.testing.assert_array_equal(bar.arm_torque_limits[k], stated_torque)
    assert np.all(bar.model.actuator_ctrllimited[bar.ids.arm_actuator_ids])


@pytest.mark.parametrize("name", ["bar", "free"])
def test_home_puts_the_grip_points_at_the_paper_positions(name: str) -> None:
    scene = load_scene(name)
    data = scene.make_data()
    np.testing.assert_allclose(data.site_xpos[scene.ids.ee_site_ids], PAPER_GRIPS, atol=1e-3)
    # the platform under them: the grip centroid 0.55 m ahead of its centre, level with the paper's formation
    platform = data.qpos[scene.ids.platform_qpos_adr]
    np.testing.assert_allclose(platform, [PAPER_GRIPS[:, 0].mean() - REACH, PAPER_GRIPS[:, 1].mean(), 0.0])
    assert np.all(data.qvel == 0.0)


def test_home_posture_is_comfortable(bar: Scene) -> None:
    """Joint margins ≥ 25° and the 6×7 ee Jacobian well away from rank loss."""
    data = bar.make_data()
    q = data.qpos[bar.ids.arm_qpos_adr]
    margin = np.minimum(bar.arm_joint_ranges[..., 1] - q, q - bar.arm_joint_ranges[..., 0])
    assert np.rad2deg(margin).min() > 25.0
    jacp, jacr = np.zeros((3, bar.model.nv)), np.zeros((3, bar.model.nv))
    for k in range(bar.n_arms):
        mujoco.mj_jacSite(bar.model, data, jacp, jacr, bar.ids.ee_site_ids[k])
        J = np.vstack([jacp, jacr])[:, bar.ids.arm_dof_adr[k]]
        assert np.linalg.svd(J, compute_uv=False).min() > 0.1


def test_home_satisfies_the_bar_equality_without_internal_force(bar: Scene) -> None:
    data = bar.make_data()
    assert closure_violation(bar, data) < 1e-4
    assert bar.read_bar_tension(data) == 0.0
    qfrc = bar.compute_holding_qfrc(data)
    passive = bar.model.jnt_dofadr[bar.ids.object_joint_ids]
    assert np.abs(qfrc[passive]).max() < 1e-9
    np.testing.assert_allclose(data.ctrl[bar.ids.arm_actuator_ids], qfrc[bar.ids.arm_dof_adr], atol=1e-3)


BUILT_INS = ["paper_bar", "paper_free", "panda_bar", "three_arm_plate", "four_arm_plate", "ur5_bar", "mixed_bar",
             "four_arm_box", "ur5_panda_bar", "two_base_bar", "four_base_box", "six_base_ring"]


@pytest.mark.parametrize("name", [*BUILT_INS, "plate_file"])
def test_home_holds_for_one_second(name: str, plate_path: Path) -> None:
    """Every built-in scenario's scene (and a plate scene read from a path) holds its home for 1 s."""
    scene = load_scene(plate_path) if name == "plate_file" else load_scene(name)
    data, qpos0, ee0 = hold_home(scene)
    assert warnings_of(data) == {}
    assert np.abs(data.qpos - qpos0).max() < 1e-4
    assert np.abs(data.site_xpos[scene.ids.ee_site_ids] - ee0).max() < 1e-5
    assert closure_violation(scene, data) < 1e-4


def test_holding_fails_without_compensation(free: Scene) -> None:
    """The hold test can fail: with the motors off the arms fall."""
    data = free.make_data()
    data.ctrl[:] = 0.0
    qpos0 = data.qpos.copy()
    for _ in range(200):
        mujoco.mj_step(free.model, data)
    assert np.abs(data.qpos - qpos0).max() > 0.01


@pytest.mark.parametrize("name", ["bar", "free", "panda_bar", "three_arm_plate", "four_arm_plate", "ur5_bar",
                                  "mixed_bar", "four_arm_box", "ur5_panda_bar", "two_base_bar", "four_base_box",
                                  "six_base_ring"])
def test_static_wrist_forces_add_up_to_the_carried_weight(name: str) -> None:
    """Read after 0.2 s of holding (the sensors are one step old and the soft equality settles): the flanges carry
    the tools, the grip body and the bar."""
    scene = load_scene(name)
    data, _, _ = hold_home(scene, steps=200)
    mujoco.mj_step(scene.model, data)
    m = scene.model
    carried = sum(m.body_subtreemass[b] for b in scene.ids.tool_body_ids)
    expected = carried * np.linalg.norm(m.opt.gravity)
    total = scene.read_wrist_forces_world(data).sum(axis=0)
    assert abs(total[2] - expected) < 0.01 * expected
    assert np.abs(total[:2]).max() < 0.01 * expected
    if name == "bar":
        assert carried == pytest.approx(2 * 0.3 + 2.0 + 0.05)
        # shared: each arm carries its tool and half the bar (arm 2 also the 0.05 kg grip body)
        per_arm = scene.read_wrist_forces_world(data)[:, 2] / np.linalg.norm(m.opt.gravity)
        np.testing.assert_allclose(per_arm, [0.3 + 1.0, 0.3 + 1.0 + 0.05], atol=0.01)


@pytest.mark.parametrize("name", ["bar", "panda_bar", "three_arm_plate", "four_arm_plate", "ur5_bar", "mixed_bar",
                                  "four_arm_box", "ur5_panda_bar", "two_base_bar", "four_base_box", "six_base_ring"])
def test_true_grip_forces_carry_the_object_without_internal_force(name: str) -> None:
    """At rest after 0.2 s of holding, the grips' true forces on the object (arm 1's hinge, the others' connects) add
    up to its weight, each carries its share (half the bar, a third of the triangle, ...), and their internal part
    (eq. 6) is near zero: the home's holding torques share the weight without squeezing."""
    from models.home import compute_grip_shares
    from sim.forces import compute_internal_forces

    scene = load_scene(name)
    data, _, _ = hold_home(scene, steps=200)
    mujoco.mj_step(scene.model, data)
    m, ob = scene.model, scene.ids.object_body_id
    weight = m.body_subtreemass[ob] * np.linalg.norm(m.opt.gravity)
    f = scene.read_grip_forces_true(data)
    assert f.shape == (scene.n_arms, 3)
    np.testing.assert_allclose(f.sum(axis=0), [0.0, 0.0, weight], atol=1e-3 * weight)
    shares = compute_grip_shares(data.site_xpos[scene.ids.ee_site_ids], data.subtree_com[ob], weight)
    np.testing.assert_allclose(f[:, 2], shares, atol=0.02 * weight)
    f_int = compute_internal_forces(f)
    np.testing.assert_allclose(f_int.sum(axis=0), 0.0, atol=1e-9)
    assert np.abs(f_int[:, :2]).max() < 0.02


def test_true_grip_forces_need_an_object(free: Scene) -> None:
    with pytest.raises(ConfigError, match="has no object"):
        free.read_grip_forces_true(free.make_data())


def test_make_data_is_at_rest_and_unwarned(free: Scene) -> None:
    data = free.make_data()
    assert warnings_of(data) == {}
    assert data.time == 0.0


def test_bar_axial_joint_reads_a_stretch_as_positive_tension(bar: Scene) -> None:
    """Pull the bar's halves apart by 10 N (equal and opposite, through their centres of mass): after settling,
    k q + c q̇ of ``bar_axial`` reads +10 N, while the holding arms do not notice."""
    data = bar.make_data()
    m = bar.model
    near, far = m.body("bar").id, m.body("bar_far").id
    axis = data.xmat[near].reshape(3, 3)[:, 0]  # the bar's x axis, from grip 1 towards grip 2
    for _ in range(300):
        data.ctrl[bar.ids.arm_actuator_ids] = bar.compute_holding_qfrc(data)[bar.ids.arm_dof_adr]
        data.xfrc_applied[near, :3] = -10.0 * axis
        data.xfrc_applied[far, :3] = 10.0 * axis
        mujoco.mj_step(m, data)
    assert bar.read_bar_tension(data) == pytest.approx(10.0, abs=0.05)
    assert data.qpos[bar.ids.bar_axial_qpos_adr] == pytest.approx(10.0 / bar.bar_axial_stiffness, rel=0.01)


def test_a_scene_built_on_demand_is_cached_per_layout_and_builder(tmp_path, monkeypatch):
    """A layout that is no built-in's is built into the cache under a key of the layout and the builder: the same
    file while both are the same, a new one (built again) once the builder's files or packages differ, so that a
    cache left by another version of coopsim is not read as this one's scene."""
    import dataclasses

    from models.layout import BUILT_IN_LAYOUTS

    layout = dataclasses.replace(BUILT_IN_LAYOUTS["paper_bar"], name="my_bar")
    first = build.find_scene_file(layout, tmp_path)
    assert first.parent == tmp_path and first.name.startswith("my_bar-")
    assert build.find_scene_file(layout, tmp_path) == first
    assert build.find_scene_file(BUILT_IN_LAYOUTS["paper_bar"], tmp_path) == build.MODELS_DIR / "scene_paper_bar.xml"
    monkeypatch.setattr(build, "fingerprint_builder", lambda: "another builder")
    second = build.find_scene_file(layout, tmp_path)
    assert second != first and second.is_file() and first.is_file()
    assert second.read_text() == first.read_text()  # (the same builder in fact: the same scene)
    assert build.hash_layout(dataclasses.replace(layout, name="my_bar_2")) != build.hash_layout(layout)
