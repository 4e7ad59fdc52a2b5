"""Teams of several bases (issue 28): the layout's checks (each error names its field), the scene files of B > 1
bases (names, separate bodies, servos as the platform's, no MuJoCo warning), the scene's (3B,) index arrays, and
the TOML keys ``team.bases``, ``team.base_homes``, ``team.base_footprint``."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from coopsim.errors import ConfigError
from coopsim.scenario import build_scenario, load_scenario
from models import build
from models.bases import do_squares_overlap
from models.layout import BUILT_IN_LAYOUTS, SCENE_BAR, SceneLayout
from sim.scene import Scene, load_scene

MULTI = ("two_base_bar", "four_base_box", "six_base_ring")
TWO_HOMES = ((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))


def _two(**kw) -> SceneLayout:
    """The paper's bar team with its two arms on two bases 1 m apart (or as ``kw`` says)."""
    values = {"bases": (0, 1), "base_homes": TWO_HOMES, **kw}
    return dataclasses.replace(SCENE_BAR, name="scene_two", **values)


@pytest.fixture(scope="module", params=MULTI)
def multi(request) -> Scene:
    return load_scene(request.param)


# --- the layout --------------------------------------------------------------------------------------------------
def test_one_base_given_explicitly_is_the_built_in() -> None:
    """team.bases = [0, 0] and a one-row team.base_homes are stored as the one platform: equal to the built-in, the
    same file."""
    explicit = dataclasses.replace(SCENE_BAR, bases=(0, 0))
    assert explicit == SCENE_BAR and explicit.bases is None and explicit.base_homes is None
    moved = dataclasses.replace(SCENE_BAR, bases=(0, 0), base_homes=((1.0, 2.0, 0.5),))
    assert moved.platform_home == (1.0, 2.0, 0.5) and moved.n_bases == 1 and moved.base_poses == (moved.platform_home,)
    assert build.find_scene_file(explicit) == build.MODELS_DIR / "scene_paper_bar.xml"


def test_several_bases_are_described() -> None:
    layout = _two(base_homes=((0.0, 0.0, 0.0), (0.0, 1.0, 0.5)))
    assert layout.n_bases == 2 and layout.arm_bases == (0, 1) and layout.arms_of_base(1) == (1,)
    assert layout.platform_home == layout.base_poses[0] == (0.0, 0.0, 0.0)
    assert layout.compute_heading(1) == pytest.approx(0.5, abs=1e-15)  # its own base's yaw plus the mount's (0)
    assert SCENE_BAR.arm_bases == (0, 0) and SCENE_BAR.n_bases == 1


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"bases": (0, 2)}, r"team\.bases\[1\] = 2: no such base; expected a base index of an existing base \(2 bases "
                            r"in team\.base_homes, indices 0\.\.1\); received \[0, 2\]"),
        ({"bases": (0, -1)}, r"team\.bases\[1\] = -1: no such base"),
        ({"bases": (0, 1.0)}, r"team\.bases\[1\] = 1\.0: no such base"),
        ({"bases": (0, 1), "base_homes": None}, r"team\.bases\[1\] = 1: no such base; expected a base index of an "
                                                r"existing base \(one base \(team\.base_homes not given"),
        ({"bases": (1, 1)}, r"team\.bases: base\(s\) \[0\] of the 2 in team\.base_homes carry no arm; expected every "
                            r"base 0\.\.1 to carry at least one; received \[1, 1\]"),
        ({"bases": (0,)}, r"team\.bases: expected one base index per arm \(2\), so that no arm is on no base; "
                          r"received 1: \[0\]"),
        ({"bases": None}, r"team\.bases: expected the base of each arm \(2 indices 0\.\.1\) for the 2 bases of "
                          r"team\.base_homes; received none"),
        ({"base_homes": ((0.0, 0.0), (1.0, 0.0))}, r"team\.base_homes: expected one finite \(x \[m\], y \[m\], yaw\) "
                                                   r"per base, shape \(B, 3\)"),
        ({"base_homes": ((0.0, 0.0, 0.0), (1.0, np.nan, 0.0))}, r"team\.base_homes: expected one finite"),
        ({"base_footprint": 0.0}, r"team\.base_footprint must be > 0; received 0\.0"),
    ],
)
def test_bad_bases_are_refused_naming_the_field(kw: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=r"layout 'scene_two': " + message):
        _two(**kw)


def test_overlapping_footprints_name_both_bases() -> None:
    """Side by side, 0.5 m apart with half sides 0.3 m: refused, naming both bases, their distance and the
    footprint; 0.6 m (touching) is allowed."""
    with pytest.raises(ConfigError, match=r"team\.base_homes: bases 0 and 1, at \(0, 0\) m and \(0, 0\.5\) m, are 0\.5 m "
                                          r"apart and their square footprints \(half side team\.base_footprint = 0\.3 m, "
                                          r"turned by their yaws\) overlap"):
        _two(base_homes=((0.0, 0.0, 0.0), (0.0, 0.5, 0.0)))
    assert _two(base_homes=((0.0, 0.0, 0.0), (0.0, 0.6, 0.0))).n_bases == 2
    with pytest.raises(ConfigError, match=r"bases 0 and 1"):  # a smaller footprint would fit: this one does not
        _two(base_homes=((0.0, 0.0, 0.0), (0.0, 0.5, 0.0)), base_footprint=0.26)
    assert _two(base_homes=((0.0, 0.0, 0.0), (0.0, 0.5, 0.0)), base_footprint=0.25).n_bases == 2


def test_footprint_overlap_sees_the_yaw() -> None:
    """Squares of half side 0.3 m 0.65 m apart: clear when aligned; one turned by 45° reaches 0.3 √2 = 0.424 m
    towards the other (0.3 + 0.424 > 0.65): overlap; corner to corner along the diagonal they clear at 0.849 m."""
    assert not do_squares_overlap((0.0, 0.0, 0.0), (0.65, 0.0, 0.0), 0.3)
    assert do_squares_overlap((0.0, 0.0, 0.0), (0.65, 0.0, np.pi / 4), 0.3)
    diagonal = np.array([1.0, 1.0]) / np.sqrt(2.0)
    assert not do_squares_overlap((0.0, 0.0, 0.0), (*(0.86 * diagonal), 0.0), 0.3)
    assert do_squares_overlap((0.0, 0.0, 0.0), (*(0.84 * diagonal), 0.0), 0.3)
    with pytest.raises(ConfigError, match="bases 0 and 1"):
        _two(base_homes=((0.0, 0.0, 0.0), (0.0, 0.65, np.pi / 4)))


# --- the scene files ---------------------------------------------------------------------------------------------
def test_names_of_a_scene_of_several_bases(multi: Scene) -> None:
    """A jointless root ``bases`` at the origin, the world's only body, holding per base the stage chain
    base{b}_xstage → base{b}_ystage → base{b} with joints base{b}_x, _y, _yaw and servos base{b}_*_vel."""
    m = multi.model
    root = m.body("bases")
    assert root.parentid[0] == 0 and m.body_jntnum[root.id] == 0
    np.testing.assert_array_equal(m.body_pos[root.id], 0.0)  # exact: the builder writes no pose (MJCF's zero)
    np.testing.assert_array_equal(m.body_quat[root.id], [1.0, 0.0, 0.0, 0.0])
    assert [int(m.body_parentid[b]) for b in range(1, m.nbody)].count(0) == 1  # Pinocchio reads the first only
    assert multi.base_prefixes == tuple(f"base{b}" for b in range(multi.n_bases))
    for b in range(multi.n_bases):
        chain = [m.body(f"base{b}_xstage").id, m.body(f"base{b}_ystage").id, m.body(f"base{b}").id]
        assert [int(m.body_parentid[i]) for i in chain] == [root.id, chain[0], chain[1]]
        assert [m.joint(f"base{b}_{a}").bodyid[0] for a in ("x", "y", "yaw")] == chain
    names = [m.joint(j).name for j in multi.ids.platform_joint_ids]
    assert names == [f"base{b}_{a}" for b in range(multi.n_bases) for a in ("x", "y", "yaw")]
    assert [m.actuator(a).name for a in multi.ids.platform_actuator_ids] == [f"{n}_vel" for n in names]


def test_base_servos_are_the_platforms(multi: Scene) -> None:
    """Each base's velocity servos have the shared platform's gains and command limits."""
    bar = load_scene("paper_bar")
    for b in range(multi.n_bases):
        ours = multi.ids.platform_actuator_ids[3 * b: 3 * b + 3]
        for field in ("actuator_gainprm", "actuator_biasprm", "actuator_ctrlrange", "actuator_gear"):
            np.testing.assert_array_equal(getattr(multi.model, field)[ours],
                                          getattr(bar.model, field)[bar.ids.platform_actuator_ids], err_msg=field)


def test_home_is_unwarned_and_holds(multi: Scene) -> None:
    """The keyframe puts each base at its home and each grip point on the layout's (to the file's 6 digits), and
    one second of physics at home, the holding torques in ctrl, raises no MuJoCo warning and moves no grip point
    by more than 0.1 mm."""
    layout = BUILT_IN_LAYOUTS[multi.name]
    data = multi.make_data()
    np.testing.assert_allclose(data.qpos[multi.ids.platform_qpos_adr], np.ravel(layout.base_poses), atol=1e-5)
    np.testing.assert_allclose(data.site_xpos[multi.ids.ee_site_ids], layout.grips, atol=1e-5)
    for _ in range(1000):
        mujoco.mj_step(multi.model, data)
    assert data.warning.number.sum() == 0
    np.testing.assert_allclose(data.site_xpos[multi.ids.ee_site_ids], layout.grips, atol=1e-4)


def test_bases_are_separate_bodies(multi: Scene) -> None:
    """Each arm reaches the world through its own base (``arm_base`` read from the tree is the layout's), and moving
    base b's joints moves exactly its own arms' links: by the same displacement, the others not at all."""
    m, ids = multi.model, multi.ids
    layout = BUILT_IN_LAYOUTS[multi.name]
    np.testing.assert_array_equal(ids.arm_base, layout.arm_bases)
    arm_bodies = [[i for i in range(m.nbody) if m.body(i).name.startswith(f"arm{k + 1}_")] for k in range(multi.n_arms)]
    data = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, data, ids.home_key_id)
    mujoco.mj_kinematics(m, data)
    before = data.xpos.copy()
    for b in range(multi.n_bases):
        data.qpos[:] = m.key_qpos[ids.home_key_id]
        data.qpos[ids.platform_qpos_adr[3 * b: 3 * b + 2]] += (0.2, -0.1)
        mujoco.mj_kinematics(m, data)
        for k, bodies in enumerate(arm_bodies):
            moved = data.xpos[bodies] - before[bodies]
            if k in layout.arms_of_base(b):
                np.testing.assert_allclose(moved, np.tile([0.2, -0.1, 0.0], (len(bodies), 1)), atol=1e-12)
            else:
                np.testing.assert_array_equal(moved, 0.0)


def test_index_arrays_are_base_major_and_agree_with_the_twins(multi: Scene) -> None:
    ids = multi.ids
    B = multi.n_bases
    assert ids.platform_qpos_adr.shape == ids.platform_dof_adr.shape == ids.platform_actuator_ids.shape == (3 * B,)
    assert ids.platform_body_ids.shape == (B,) and ids.platform_body_id == ids.platform_body_ids[0]
    assert [multi.model.body(i).name for i in ids.platform_body_ids] == [f"base{b}" for b in range(B)]
    for twin in (multi.pin_control, multi.pin_full):
        np.testing.assert_array_equal(twin.dof_adr[twin.platform_v_idx], ids.platform_dof_adr)
        np.testing.assert_array_equal(twin.qpos_adr[twin.platform_v_idx], ids.platform_qpos_adr)
        np.testing.assert_array_equal(twin.dof_adr[twin.v_idx], ids.dof_adr)
    assert multi.pin_control.model.nv == multi.model.nv - len(ids.object_joint_ids)


def test_one_base_scene_keeps_its_names_and_shapes() -> None:
    bar = load_scene("paper_bar")
    assert bar.n_bases == 1 and bar.base_prefixes == ("platform",)
    assert [bar.model.joint(j).name for j in bar.ids.platform_joint_ids] == ["platform_x", "platform_y", "platform_yaw"]
    assert bar.ids.platform_qpos_adr.shape == bar.pin_control.platform_v_idx.shape == (3,)
    np.testing.assert_array_equal(bar.ids.arm_base, [0, 0])


# --- TOML --------------------------------------------------------------------------------------------------------
def test_toml_keys_make_a_team_of_bases() -> None:
    """team.bases and team.base_homes (yaw in degrees) over paper_bar: two bases, base 0's pose the platform home."""
    s = build_scenario({"name": "split", "team": {"bases": [0, 1], "base_homes": [[1.419, 2.08, 90], [1.419, 1.52, 0]],
                                                 "base_footprint": 0.25}})
    assert s.team.n_bases == 2 and s.team.bases == (0, 1) and s.team.base_footprint == 0.25
    assert s.team.base_homes[0] == (1.419, 2.08, np.pi / 2) and s.team.platform_home == s.team.base_homes[0]
    assert build_scenario({"team": {"bases": [0, 0]}}).team == load_scenario("paper_bar").team


@pytest.mark.parametrize(
    ("team", "message"),
    [
        ({"bases": [0, 3], "base_homes": [[0, 0, 0], [0, 1, 0]]}, r"team\.bases\[1\] = 3: no such base"),
        ({"bases": 1}, r"team\.bases: expected a list of base indices \(0-based\), one per arm; received 1"),
        ({"bases": [0, 1], "base_homes": [[0, 0], [0, 1]]}, r"team\.base_homes: expected rows \(x \[m\], y \[m\], yaw "
                                                            r"\[deg\]\), one per base"),
        ({"bases": [0, 1], "base_homes": [[0, 0, 0], [0, 0.3, 0]]}, r"team\.base_homes: bases 0 and 1"),
    ],
)
def test_bad_toml_bases_name_the_field(team: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        build_scenario({"name": "bad", "team": team})


def test_platform_home_of_a_team_of_bases_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"team\.platform_home: the team stands on 2 bases; expected their poses in "
                                          r"team\.base_homes"):
        build_scenario({"base": "two_base_bar", "team": {"platform_home": [1.0, 1.0, 0.0]}})
    moved = build_scenario({"base": "two_base_bar", "team": {"base_homes": [[1.419, 2.18, 0], [1.419, 1.42, 0]],
                                                             "grips": [[1.769, 2.18, 1.0], [1.769, 1.42, 1.0]]}})
    assert moved.team.base_poses[1][1] == 1.42


def _drive_bases(scene: Scene, velocity: np.ndarray, steps: int = 300) -> tuple[float, mujoco.MjData]:
    """``steps`` of physics from home with the bases' servos at ``velocity`` (3B,) and each arm's joints held at home
    by a stiff joint PD (1000 N·m/rad, 50 N·m·s/rad) over the holding torques; (bar tension [N], data)."""
    ids = scene.ids
    data = scene.make_data()
    q0 = data.qpos[ids.qpos_adr].copy()
    for _ in range(steps):
        hold = scene.compute_holding_qfrc(data)[ids.dof_adr]
        data.ctrl[ids.actuator_ids] = hold + 1000.0 * (q0 - data.qpos[ids.qpos_adr]) - 50.0 * data.qvel[ids.dof_adr]
        data.ctrl[ids.platform_actuator_ids] = velocity
        mujoco.mj_step(scene.model, data)
    return float(scene.read_bar_tension(data)), data


def test_a_base_that_moves_alone_pulls_on_the_bar() -> None:
    """Physics of separate bases: with both arms held stiffly at their home joints, base 1 driven away from base 0
    at 2 cm/s for 0.3 s stretches the bar by more than 3 N and drags base 0 after it through arm, bar and arm; both
    bases driven together carry the bar without stretching it (within 0.3 N of the tension at rest)."""
    # measured on this machine: 6.77 N alone, 0.09 N together; base 0 dragged 0.41 mm
    scene = load_scene("two_base_bar")
    rest, _ = _drive_bases(scene, np.zeros(6))
    alone, data = _drive_bases(scene, np.array([0.0, 0.0, 0.0, 0.0, -0.02, 0.0]))
    together, _ = _drive_bases(scene, np.array([0.0, -0.02, 0.0, 0.0, -0.02, 0.0]))
    assert alone - rest > 3.0
    assert abs(together - rest) < 0.3
    assert data.qpos[scene.ids.platform_qpos_adr[1]] < BUILT_IN_LAYOUTS["two_base_bar"].base_poses[0][1] - 1e-4
    assert data.warning.number.sum() == 0
