"""models/objects: the registry, an object's dimensions checked by its kind, and the box: its frame from the side
grasps, its solid-box inertia in the compiled scene, the grasps it refuses, and a two-arm squeeze that holds still."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from coopsim.errors import ConfigError
from models import build
from models.layout import SCENE_BAR, SIDE_RPY, SceneLayout, make_box_layout
from models.objects import (
    OBJECTS,
    GripFrame,
    ObjectSpec,
    build_object_spec,
    get_object_kind,
    list_object_fields,
)
from models.objects.box import compute_box_inertia, fit_box


def test_registry_lists_the_kinds_and_an_unknown_kind_is_an_error() -> None:
    assert OBJECTS and [get_object_kind(k).name for k in OBJECTS] == list(OBJECTS)
    with pytest.raises(ConfigError, match=f"unknown object kind 'rope'; options: {', '.join(OBJECTS)}$"):
        get_object_kind("rope")
    # the [object] table's keys: the common ones, then every kind's dimensions, each once
    fields = list_object_fields()
    assert fields[:3] == ("kind", "mass", "grasp_points") and len(set(fields)) == len(fields)
    assert set(fields[3:]) == {name for k in OBJECTS for name, _, _ in get_object_kind(k).dims}


def test_an_object_takes_its_kinds_defaults_and_checks_its_dimensions() -> None:
    bar = ObjectSpec("bar")
    assert bar.mass == 2.0 and bar.dims == (("radius", 0.02),) and bar == ObjectSpec("bar", 2.0)
    box = ObjectSpec("box", 4.0, {"height": 0.3})
    assert box.dims == (("height", 0.3), ("length", 0.3), ("width", 0.3))
    with pytest.raises(ConfigError, match="unknown dimension\\(s\\) 'height' of a bar; its dimensions: radius"):
        ObjectSpec("bar", 2.0, {"height": 0.1})
    with pytest.raises(ConfigError, match="object.height must be a finite number > 0"):
        ObjectSpec("box", 1.0, {"height": -0.1})
    with pytest.raises(ConfigError, match="object.mass must be a finite number > 0"):
        ObjectSpec("plate", 0.0)


def test_an_object_table_changes_what_it_gives() -> None:
    bar = ObjectSpec("bar", 3.0, {"radius": 0.03})
    assert build_object_spec({"mass": 4.0}, bar) == ObjectSpec("bar", 4.0, {"radius": 0.03})
    assert build_object_spec({"kind": "box"}, bar) == ObjectSpec("box")  # a new kind starts from its defaults
    assert build_object_spec({"kind": "none"}, bar) is None
    with pytest.raises(ConfigError, match="unknown key\\(s\\) 'radius' for a box; valid keys: kind, mass"):
        build_object_spec({"kind": "box", "radius": 0.1}, bar)


def test_the_arm_count_is_the_kinds() -> None:
    box = make_box_layout()
    with pytest.raises(ConfigError, match="a bar is held by exactly 2 arms; received 4 \\(use a plate or a box"):
        dataclasses.replace(box, obj=ObjectSpec("bar"))
    with pytest.raises(ConfigError, match="a plate is held by at least 3 arms; received 2"):
        dataclasses.replace(SCENE_BAR, obj=ObjectSpec("plate"))


# --- the box -----------------------------------------------------------------------------------------------------
def _frame(points, tool_axes) -> GripFrame:
    return GripFrame(np.asarray(points, float), np.asarray(tool_axes, float))


def test_box_frame_from_four_side_grasps() -> None:
    """Four grips at the middles of the four faces (grip 1 at the origin, on the +x face): a 0.3 m square box."""
    points = [[0.0, 0.0, 0.0], [-0.15, 0.15, 0.0], [-0.3, 0.0, 0.0], [-0.15, -0.15, 0.0]]
    axes = [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
    centre, R, size = fit_box(_frame(points, axes), ObjectSpec("box", 3.0, {"height": 0.2}))
    np.testing.assert_allclose(centre, [-0.15, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(R, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(size, [0.3, 0.3, 0.2], atol=1e-15)


def test_box_frame_from_a_two_arm_squeeze_takes_its_width() -> None:
    """Two grips on opposite faces along the object's x, the faces' normals ±x: the width comes from the dims."""
    points, axes = [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]], [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]
    centre, R, size = fit_box(_frame(points, axes), ObjectSpec("box", 3.0, {"width": 0.25}))
    np.testing.assert_allclose(centre, [0.25, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(R[:, 0], [-1.0, 0.0, 0.0], atol=1e-15)  # x: grip 1's face normal, outwards
    np.testing.assert_allclose(size, [0.5, 0.25, 0.2], atol=1e-15)


@pytest.mark.parametrize(
    ("points", "axes", "message"),
    [
        ([[0, 0, 0], [0.5, 0, 0]], [[0, 0, -1], [0, 0, -1]], "arm 1's tool points .* not horizontally"),
        ([[0, 0, 0], [0.5, 0, 0.1]], [[1, 0, 0], [-1, 0, 0]], "grip points must be at one height"),
        ([[0, 0, 0], [0.5, 0, 0]], [[1, 0, 0], [-0.6, 0.8, 0]], "arm 2 grasps a face turned 126.9°"),
        ([[0, 0, 0], [0.5, 0, 0]], [[-1, 0, 0], [1, 0, 0]], "the tools on its x faces point away from each other"),
        ([[0, 0, 0], [0.5, 0.4, 0]], [[1, 0, 0], [-1, 0, 0]], "grip 1 is 0.200 m from the middle of its face"),
        ([[0, 0, 0], [0.0, 0.1, 0], [0.5, 0, 0]], [[1, 0, 0], [1, 0, 0], [-1, 0, 0]], None),
        ([[0, 0, 0], [0.01, 0.1, 0], [0.5, 0, 0]], [[1, 0, 0], [1, 0, 0], [-1, 0, 0]], "face are not coplanar"),
    ],
)
def test_box_refuses_what_is_not_a_side_grasp(points, axes, message) -> None:
    obj = ObjectSpec("box")
    if message is None:  # two grips on one face, one on the opposite face: a grasp
        assert fit_box(_frame(points, axes), obj)[2][0] == pytest.approx(0.5)
        return
    with pytest.raises(ConfigError, match=message):
        fit_box(_frame(points, axes), obj)


def test_four_arm_box_scene_has_the_solid_box_inertia() -> None:
    """The compiled scene's box body: 3 kg, its centre between the grips, inertia m (b² + c²)/12 ... about it, and
    one box geom of those edges."""
    model = mujoco.MjModel.from_xml_path(str(build.MODELS_DIR / "scene_four_arm_box.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    box = model.body("box").id
    assert model.body_mass[box] == 3.0 and model.body_subtreemass[box] == 3.0
    layout = make_box_layout()
    # (the keyframe's joint angles are written with 6 digits: positions within ~1e-5 m)
    np.testing.assert_allclose(data.xipos[box], np.mean(layout.grips, axis=0), atol=1e-5)
    R = data.ximat[box].reshape(3, 3)
    np.testing.assert_allclose(R @ np.diag(model.body_inertia[box]) @ R.T,
                               np.diag(compute_box_inertia(3.0, [0.3, 0.3, 0.2])), atol=1e-7)
    geom = model.geom("box_geom").id
    np.testing.assert_allclose(np.sort(model.geom_size[geom]), [0.1, 0.15, 0.15], atol=1e-12)
    # the tools point into the faces, horizontally
    for k in range(4):
        z = data.site_xmat[model.site(f"arm{k + 1}_ee").id].reshape(3, 3)[:, 2]
        to_centre = data.xipos[box] - data.site_xpos[model.site(f"arm{k + 1}_ee").id]
        np.testing.assert_allclose(z, to_centre / np.linalg.norm(to_centre), atol=1e-4)


def test_two_arms_squeezing_a_box_hold_it() -> None:
    """The paper's two arms with their tools turned inwards (a side grasp towards each other) hold a box between
    their grip points for 1 s: it builds, the grips carry its weight in halves, nothing drifts."""
    from sim.scene import load_scene

    inward = ((0.0, 0.5 * np.pi, -0.5 * np.pi), (0.0, 0.5 * np.pi, 0.5 * np.pi))  # tool z: −y for arm 1, +y for 2
    layout = dataclasses.replace(SCENE_BAR, name="scene_box_squeeze", obj=ObjectSpec("box", 2.0),
                                 tool_home_rpy=inward)
    scene = load_scene(layout)
    assert scene.ids.object_kind == "box" and scene.ids.bar_axial_dof_adr is None
    assert [scene.model.joint(j).name for j in scene.ids.object_joint_ids] == ["box_arm1_yaw", "box_arm2_yaw"]
    data = scene.make_data()
    qpos0 = data.qpos.copy()
    for _ in range(1000):
        data.ctrl[scene.ids.arm_actuator_ids] = scene.compute_holding_qfrc(data)[scene.ids.arm_dof_adr]
        mujoco.mj_step(scene.model, data)
    assert np.abs(data.qpos - qpos0).max() < 1e-4
    f = scene.read_grip_forces_true(data)
    np.testing.assert_allclose(f[:, 2], 0.5 * 2.0 * 9.81, rtol=0.02)
    box = scene.model.geom("box_geom").id
    np.testing.assert_allclose(np.sort(scene.model.geom_size[box]), [0.1, 0.15, 0.28], atol=1e-12)


def test_a_side_grasp_is_validated_on_the_layout() -> None:
    with pytest.raises(ConfigError, match="tool_home_rpy: expected one finite \\(roll, pitch, yaw\\) per arm"):
        dataclasses.replace(SCENE_BAR, tool_home_rpy=(SIDE_RPY,))
    with pytest.raises(ConfigError, match="mount_tilts\\[1\\]: an arm mounted on the platform top can be tilted"):
        dataclasses.replace(SCENE_BAR, mount_tilts=((0.0, 0.0), (0.0, 2.0)))
    tilted = SceneLayout("scene_tilted", SCENE_BAR.mounts, SCENE_BAR.grips, SCENE_BAR.platform_home,
                         mount_tilts=((0.0, 0.2), (0.0, 0.2)))
    model = build.build_scene_spec(tilted).compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    base_z = data.xmat[model.body("arm1_base").id].reshape(3, 3)[:, 2]
    np.testing.assert_allclose(base_z, [np.sin(0.2), 0.0, np.cos(0.2)], atol=1e-12)  # pitched forward by 0.2 rad
    np.testing.assert_allclose(data.site_xpos[model.site("arm1_ee").id], SCENE_BAR.grips[0], atol=1e-9)
