"""Teams of several bases (issue 28): each arm on its own holonomic base, each base following its own arms.

Physics: the bases are separate bodies (a base that lags changes the other arm's wrist force and leaves the other
base's path alone); two ideal bases carry the paper's bar to the goal with the internal force of the shared platform.
The law: per base, against a plain-float twin (as tests/test_platform.py does for one base); the platform features of
G per base (the centroid of the base's own arms, the whole formation's heading); the orientation hold of each arm
relative to its own base's yaw. Shapes: the record's and the observation's (3B,) platform arrays; the fused step,
the stage-by-stage step and the streamed record give the same bits for B > 1 too.
"""

import dataclasses
import math

import numpy as np
import pytest

from controller.formation import compute_heading_weights
from controller.pipeline import run_design
from coopsim.scenario import load_scenario
from coopsim.scenario.imperfections import PlatformModel
from sim.impedance.control_map import LawParameters, build_feature_map, feature_blocks, output_blocks
from sim.impedance.layer import ImpedanceLayer
from sim.loop import load_plant, run_simulation
from sim.pieces.platform_servo import PlatformServoPiece
from sim.platform import (
    LAW_SIZE,
    PlatformFollower,
    PlatformHome,
    apply_heading_weights,
)

TWO = load_scenario("two_base_bar")
BOX = load_scenario("four_base_box")


@pytest.fixture(scope="module")
def two_design():
    return run_design(TWO.design_config("fast")).to_design()


def _assert_same_records(a, b):
    """Two runs on this machine: the same bits (exact on purpose)."""
    for field in dataclasses.fields(a.record):
        assert np.array_equal(getattr(a.record, field.name), getattr(b.record, field.name), equal_nan=True), \
            field.name
    assert a.summary["steps"] == b.summary["steps"]


# --- the plant and the law ------------------------------------------------------------------------------------


def test_the_plant_knows_each_arm_s_base():
    """two_base_bar: 2 bases, arm k on base k, (3B,) index arrays base-major; four_base_box: 4."""
    two, box = load_plant(TWO), load_plant(BOX)
    assert two.n_bases == 2 and two.arm_base.tolist() == [0, 1]
    assert box.n_bases == 4 and box.arm_base.tolist() == [0, 1, 2, 3]
    for plant in (two, box):
        b = plant.n_bases
        assert plant.platform_qpos.shape == plant.platform_qvel.shape == plant.platform_actuators.shape == (3 * b,)
        assert plant.layout.platform_v_index.shape == (3 * b,)
    assert load_plant(load_scenario("paper_bar")).n_bases == 1


def _plain_base_law(r_c, psi_0, gain, psi_prev, pose, features):
    """One base's law in plain floats (the twin of sim.platform.follow, per base)."""
    cx, cy, vx, vy, dx, dy, ddx, ddy = features
    psi = math.atan2(dy, dx)
    if psi_prev is not None:
        psi += 2.0 * math.pi * round((psi_prev - psi) / (2.0 * math.pi))
    psi_dot = (dx * ddy - dy * ddx) / (dx * dx + dy * dy)
    th_t = psi - psi_0
    c, s = math.cos(th_t), math.sin(th_t)
    ox, oy = c * r_c[0] - s * r_c[1], s * r_c[0] + c * r_c[1]
    px, py = cx - ox, cy - oy
    return psi, [vx + psi_dot * oy + gain * (px - pose[0]), vy - psi_dot * ox + gain * (py - pose[1]),
                 psi_dot + gain * (th_t - pose[2])], [px, py, th_t]


def test_the_law_of_each_base_is_the_plain_law_to_the_bit():
    """Three bases with their own offsets, random poses and features over many turns of the heading: each base's
    command and target are the plain-float law's on its own slices, bit for bit (the compiled call and the bound
    one)."""
    rng = np.random.default_rng(11)
    homes = [PlatformHome(r_c=(0.35, -0.1), psi_0=-1.2), PlatformHome(r_c=(-0.2, 0.4), psi_0=0.7),
             PlatformHome(r_c=(0.0, 0.5), psi_0=3.0)]
    f, g = PlatformFollower(homes, gain=6.0), PlatformFollower(homes, gain=6.0)
    assert f.law.shape == (3 * LAW_SIZE,) and f.n_bases == 3
    pose, feats, out_bound = np.zeros(9), np.zeros(24), np.zeros(9)
    law = g.bind(pose, feats, out_bound)
    prev = [None, None, None]
    for step in range(1500):
        pose[:] = rng.normal(size=9)
        feats[:] = rng.normal(size=24)
        angle = 0.01 * step * 7.3
        for b in range(3):  # the heading's direction turns (one h for every base, as in the loop)
            feats[8 * b + 4 : 8 * b + 6] = math.cos(angle) * 1.3, math.sin(angle) * 0.9
        out = np.zeros(9)
        f.compute_command(pose, feats, out)
        law()
        for b, h in enumerate(homes):
            prev[b], cmd, target = _plain_base_law(h.r_c, h.psi_0, 6.0, prev[b], pose[3 * b : 3 * b + 3].tolist(),
                                                   feats[8 * b : 8 * b + 8].tolist())
            assert out[3 * b : 3 * b + 3].tolist() == cmd and out_bound[3 * b : 3 * b + 3].tolist() == cmd
            assert list(f.target[3 * b : 3 * b + 3]) == target
    assert all(abs(p) > 20 * math.pi for p in prev)


def test_each_base_s_home_is_its_own_arms_centroid():
    """A base's r_c is the offset of its own arms' centroid in its frame; ψ_0 is the whole formation's heading less
    its yaw; an empty base is refused."""
    xi = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0], [-1.0, 0.0, 1.0]])
    w = compute_heading_weights(xi)
    psi = math.atan2(*reversed(apply_heading_weights(w, xi)))
    home = PlatformHome.from_poses(np.array([0.5, -0.5, math.pi / 2]), xi, w, members=[1])
    np.testing.assert_allclose(home.r_c, (1.5, 0.5), atol=1e-12)  # (−0.5, 1.5) world, turned by −90°
    assert home.psi_0 == pytest.approx(psi - math.pi / 2, abs=1e-12)
    with pytest.raises(ValueError, match="carries no arm"):
        PlatformHome.from_poses(np.zeros(3), xi, w, members=[])


def test_the_platform_features_are_per_base_rows_of_g():
    """G's platform rows for three robots on two bases (0, 0, 1): base 0's centroid is that of robots 0 and 1, base
    1's is robot 2's; the heading h = Σ w_i ξ_d,i and its rate are the whole formation's, the same for both."""
    n, nj = 3, 3
    p = LawParameters(
        K=None, x_e=None, M=np.eye(3), D=np.eye(3), Kimp=np.eye(3), rot_stiffness=1.0, rot_damping=1.0,
        null_stiffness=1.0, null_damping=1.0, q_home=np.zeros(nj), home_rotation=np.tile(np.eye(3), (n, 1, 1)),
        arm_q=6 + np.arange(nj), arm_v=6 + np.arange(nj), joint_damping=np.zeros(nj), yaw_v=np.array([2, 2, 5]),
        tool_mass=np.zeros(n), grip_mass=np.zeros(n), payload_mass=0.0, gravity=np.array([0.0, 0.0, -9.81]),
        dt=1e-3, edges=np.array([[0, 1], [1, 2]]), heading_weights=compute_heading_weights(
            np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])), arm_base=np.array([0, 0, 1]))
    G0, Gu = build_feature_map(p, n, nj, 6 + nj, 6 + nj)
    zb, ob = feature_blocks(n, 6 + nj, 6 + nj, True, nj, 2), output_blocks(n, nj, 2, 2)
    assert ob.platform.stop - ob.platform.start == 16 and zb.v_prev.stop - zb.v_prev.start == 6
    z = np.random.default_rng(3).normal(size=zb.wrench.stop)
    feats = ((G0 + Gu) @ z)[ob.platform].reshape(2, 8)
    xi_d, u = z[zb.xi_d].reshape(n, 3), z[zb.u_in].reshape(n, 6)
    np.testing.assert_allclose(feats[0, :2], xi_d[:2, :2].mean(axis=0), atol=1e-14)
    np.testing.assert_allclose(feats[1, :2], xi_d[2, :2], atol=1e-14)
    np.testing.assert_allclose(feats[0, 2:4], u[:2, :2].mean(axis=0), atol=1e-14)
    np.testing.assert_allclose(feats[1, 2:4], u[2, :2], atol=1e-14)
    h, hdot = apply_heading_weights(p.heading_weights, xi_d), apply_heading_weights(p.heading_weights, u[:, :3])
    for b in range(2):
        np.testing.assert_allclose(feats[b, 4:6], h, atol=1e-14)
        np.testing.assert_allclose(feats[b, 6:8], hdot, atol=1e-14)


def _layer_at_home(plant):
    layer = ImpedanceLayer(plant.pin_model, plant.layout, None, None, 2.0 * np.eye(3), 40.0 * np.eye(3),
                           120.0 * np.eye(3), input="external", edges=np.array([[0, 1], [1, 2], [2, 3]]))
    layer.q[:] = plant.home_qpos[plant.pin_from_mj_q]
    layer.v[:] = 0.0
    return layer


def test_each_arm_holds_its_orientation_relative_to_its_own_base():
    """four_base_box (bases at yaws π, 3π/2, 2π, 5π/2): turning base 1 by 0.3 rad turns its arm's grip with it,
    which is no orientation error for that arm (its commanded angular acceleration stays 0, to 1e-9 rad/s²) and none
    for the others; turning arm 1 by the same angle about its first joint instead (vertical at home; its base
    still) is one: k_r sin(0.3) about z (k_r the rotational stiffness; to 1 %)."""
    plant = load_plant(BOX)
    n = plant.n_robots
    tau = np.zeros(plant.layout.n_joints)

    def angular_command(layer):
        layer.step(np.zeros((n, 6)), tau)
        b = layer.out[layer.ob.b].reshape(n, 6)
        return b[:, 3:]

    layer = _layer_at_home(plant)
    layer.q[plant.layout.platform_v_index[3 * 1 + 2]] += 0.3
    np.testing.assert_allclose(angular_command(layer), 0.0, atol=1e-9)
    layer = _layer_at_home(plant)
    first = plant.layout.q_index[plant.layout.arm_slices[1]][0]
    layer.q[first] += 0.3
    alpha = angular_command(layer)
    k_r = layer.gains.rot_stiffness
    assert abs(abs(alpha[1, 2]) - k_r * math.sin(0.3)) < 0.01 * k_r * math.sin(0.3)
    np.testing.assert_allclose(np.delete(alpha, 1, axis=0), 0.0, atol=1e-9)


def test_the_step_on_four_bases_is_the_reference_law_with_every_base_accelerating():
    """four_base_box, a random gain, state and readings, two steps with every base's velocity changed between them:
    the compiled step's torques are the plain reference's (sim.impedance.reference, arm by arm with the yaw of its
    own base and every base's acceleration (v₂ − v₁)/Δt) to 1e-9 N·m."""
    from sim.impedance.reference import reference_torques, reference_wrench

    plant = load_plant(BOX)
    n, lay = plant.n_robots, plant.layout
    rng = np.random.default_rng(5)
    gain, x_e = rng.normal(scale=0.3, size=(6 * n, 9 * n)), rng.normal(size=9 * n)
    M, D, K = 2.0 * np.eye(3), 40.0 * np.eye(3), 120.0 * np.eye(3)
    layer = ImpedanceLayer(plant.pin_model, lay, gain, x_e, M, D, K, payload_mass=plant.payload_mass,
                           edges=np.array([[0, 1], [1, 2], [2, 3]]))
    layer.impedance_data.lim[:] = 1e9  # unclipped torques
    layer.impedance_data.inv_lim[:] = 1e-9
    layer.q[:] = plant.home_qpos[plant.pin_from_mj_q] + rng.normal(scale=0.2, size=layer.q.size)
    v1 = rng.normal(scale=0.5, size=layer.v.size)
    layer.v[:] = v1
    out = np.zeros(lay.n_joints)
    layer.step(rng.normal(scale=5.0, size=(n, 6)), out)
    layer.advance()
    layer.v[:] = v2 = v1 + rng.normal(scale=0.01, size=v1.size)
    sensor = rng.normal(scale=5.0, size=(n, 6))
    layer.step(sensor, out)
    plat, yaw = lay.platform_v_index, lay.platform_v_index[2::3]
    xi_d, xi, xi_dot = layer.xi_d.copy(), layer.xi.copy(), layer.xi_dot.copy()
    x = np.concatenate([np.concatenate([xi_d[i], xi[i], xi_dot[i]]) for i in range(n)])
    u = (-gain @ (x - x_e)).reshape(n, 6)
    wrench = reference_wrench(lay, sensor, layer.impedance_data.R.copy())
    tau = reference_torques(plant.pin_model, lay, layer.q.copy(), v2, (v2[plat] - v1[plat]) / 1e-3, xi_d,
                            u[:, :3], u[:, 3:], wrench, layer.impedance_data.acc.copy(), layer.q[yaw].copy(),
                            v2[yaw], M, D, K, plant.payload_mass, layer.gains)
    np.testing.assert_allclose(out, tau, rtol=1e-9, atol=1e-9)


# --- runs ------------------------------------------------------------------------------------------------------


class _BaseServos:
    """A step hook applying a :class:`PlatformServoPiece` with one spec per base to the platform law's commands
    (MuJoCo's ctrl of the bases' servos) before each physics step: the reference a scenario's
    ``[[imperfections.platform]]`` run is checked against."""

    def __init__(self, specs, dt=1e-3):
        self.piece = PlatformServoPiece(specs, dt, len(specs))
        self.out = np.zeros(3 * len(specs))

    def before_step(self, k, state):
        idx = state.plant.platform_actuators
        self.piece.command(state.data.ctrl[idx], self.out)
        state.data.ctrl[idx] = self.out


LAGGING_BASE_1 = """
base = "two_base_bar"
[[imperfections.platform]]          # base 0: an ideal servo
[[imperfections.platform]]          # base 1: lagging
lag = 0.3
"""


def test_a_lagging_base_pulls_on_the_other_arm(two_design, tmp_path):
    """two_base_bar, relaxed, 6 s from IC 0 at 1 kHz rows, from a scenario file whose ``[[imperfections.platform]]``
    list lags base 1's servo by 0.3 s (a first-order lag on base 1 only): base 1 ends up to 0.15 m behind its path
    (measured 0.154 m) and base 0 keeps its own (within 1 mm: measured 2.6e-5 m) — separate bodies — and arm 0's
    wrist force changes by up to 0.87 N (measured; asserted between 0.2 N and 5 N): the lagging base moves arm 1,
    which pulls on the bar. The file's run is the servo piece's with those specs applied by a step hook, bit for bit
    (but the last row's command: a hook's before_step runs before physics steps only); the hook with both specs off
    gives the ideal run, bit for bit (the check can tell)."""
    from coopsim.scenario import read_scenario_file

    path = tmp_path / "lagging_base_1.toml"
    path.write_text(LAGGING_BASE_1)
    lagging = read_scenario_file(path)
    assert lagging.imperfections.platform == (PlatformModel(), PlatformModel(lag=0.3))
    cfg = {"gain": "relaxed", "duration": 6.0, "stop_when_settled": False, "record_every": 1}
    ideal = run_simulation(two_design, TWO, **cfg)
    through = run_simulation(two_design, TWO, **cfg, hooks=(_BaseServos((PlatformModel(), PlatformModel())),))
    _assert_same_records(ideal, through)
    lag = run_simulation(two_design, lagging, **cfg)
    hooked = run_simulation(two_design, TWO, **cfg, hooks=(_BaseServos((PlatformModel(), PlatformModel(lag=0.3))),))
    hooked.record.platform_command[-1] = lag.record.platform_command[-1]  # (no hook runs after the last row's step)
    _assert_same_records(lag, hooked)
    assert not lag.failed
    behind = np.abs(lag.record.platform[:, 3:5] - ideal.record.platform[:, 3:5]).max()
    own = np.abs(lag.record.platform[:, 0:3] - ideal.record.platform[:, 0:3]).max()
    assert 0.05 < behind < 0.5 and own < 1e-3
    change = np.abs(lag.record.f_wrist[:, 0] - ideal.record.f_wrist[:, 0]).max()
    assert 0.2 < change < 5.0


def test_two_ideal_bases_reach_the_goal_with_the_shared_platform_s_internal_force(two_design):
    """two_base_bar and paper_bar (the same arms, bar, grips and goal; one base each arm vs one shared platform),
    relaxed to the goal: both settle within settle_tol, and the RMS internal force along the bar of the two-base
    team is that of the shared platform to within a factor 2 (measured ratio 0.996: 0.0988 N vs 0.0993 N)."""
    paper = load_scenario("paper_bar")
    paper_design = run_design(paper.design_config("fast")).to_design()
    two = run_simulation(two_design, TWO, gain="relaxed", duration=40.0)
    one = run_simulation(paper_design, paper, gain="relaxed", duration=40.0)
    assert two.stop_reason == one.stop_reason == "settled"
    tol = TWO.run.settle_tol
    assert np.linalg.norm(two.record.xi[-1] - two.goal, axis=1).max() <= tol
    ratio = two.summary["rms_axial_force"] / one.summary["rms_axial_force"]
    assert 0.5 < ratio < 2.0


def test_the_record_and_the_observation_hold_every_base(two_design):
    """two_base_bar: the record's platform fields are (T, 6); a team controller's observation holds both bases'
    poses and velocities (6,), MuJoCo's at the bases' indices; its team description says which arm stands where."""
    seen = []

    class Hold:
        name, rate_hz = "hold", None

        def reset(self, team):
            seen.append(("team", team.n_bases, team.arm_base.tolist()))

        def compute_input(self, obs):
            seen.append((obs.platform_pose.copy(), obs.platform_velocity.copy()))
            return np.zeros((2, 6))

    res = run_simulation(two_design, TWO, controller=Hold(), duration=0.2, record_every=1)
    rec = res.record
    for name in ("platform", "platform_command", "platform_velocity", "platform_believed"):
        assert getattr(rec, name).shape == (len(rec.t), 6), name
    assert seen[0] == ("team", 2, [0, 1])
    pose, vel = seen[-1]
    assert pose.shape == vel.shape == (6,)
    # exact: copies of the same qpos entries (the last update and the last row: step 200; without a localisation
    # error the believed poses are MuJoCo's, copied at the sense stage)
    np.testing.assert_array_equal(rec.platform[-1], pose)
    np.testing.assert_array_equal(rec.platform, rec.platform_believed)


def test_fused_stage_by_stage_and_streamed_give_the_same_bits(two_design, tmp_path):
    """Two bases: the fast path (the law of both bases in the compiled tail, gathering their poses from q), every
    stage as its own call, and the record streamed to disk give the same record, bit for bit."""
    cfg = {"gain": "lqr", "ic": 1, "duration": 0.5, "stop_when_settled": False}
    fast = run_simulation(two_design, TWO, **cfg)
    _assert_same_records(fast, run_simulation(two_design, TWO, **cfg, fused_step=False))
    _assert_same_records(fast, run_simulation(two_design, TWO, **cfg, stream=tmp_path / "run.partial"))


def test_a_per_base_servo_spec_list_must_match_the_bases(two_design):
    """The piece refuses a list of the wrong length; a scenario's three tables for two bases are refused when the
    scenario is made (before any run), naming the field."""
    from coopsim.scenario import build_imperfections

    with pytest.raises(ValueError, match="one per base"):
        PlatformServoPiece((PlatformModel(lag=0.1),) * 3, 1e-3, 2)
    with pytest.raises(ValueError, match=r"imperfections.platform: 3 tables \(\[\[imperfections.platform\]\], one "
                                         r"per base\) for a team of 2 bases; expected 2"):
        dataclasses.replace(TWO, imperfections=build_imperfections({"platform": [{"lag": 0.1}] * 3}))


def test_a_dotted_platform_override_sets_every_base():
    """``imperfections.platform.lag = 0.1`` over one table per base sets the lag of each and keeps their other
    fields; over the one table, that table's."""
    from coopsim.scenario import apply_overrides, build_imperfections

    per_base = dataclasses.replace(TWO, imperfections=build_imperfections(
        {"platform": [{"max_velocity": [0.2, 0.2, 0.2]}, {"lag": 0.3}]}))
    over = apply_overrides(per_base, {"imperfections.platform.lag": 0.1}).imperfections.platform
    assert over == (PlatformModel(max_velocity=(0.2, 0.2, 0.2), lag=0.1), PlatformModel(lag=0.1))
    assert apply_overrides(TWO, {"imperfections.platform.lag": 0.1}).imperfections.platform == PlatformModel(lag=0.1)


def test_one_platform_table_limits_every_base(two_design):
    """``imperfections.platform`` as one table acts on each base alike: with max_velocity 0.05 (m/s, m/s, rad/s)
    every base's command stays within it (to 1e-12) and both bases reach it during the transfer."""
    from coopsim.scenario import apply_overrides

    limited = apply_overrides(TWO, {"imperfections.platform.max_velocity": [0.05, 0.05, 0.05]})
    res = run_simulation(two_design, limited, gain="relaxed", duration=1.5, stop_when_settled=False)
    peak = np.abs(res.record.platform_command).max(axis=0)
    assert peak.shape == (6,) and (peak <= 0.05 + 1e-12).all()
    assert peak[[0, 1]].max() == pytest.approx(0.05) and peak[[3, 4]].max() == pytest.approx(0.05)
