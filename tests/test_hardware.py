"""The hardware's suspects (sim.pieces: load friction, safety, grasp, odometry): each does what its description
says, in physics with stated tolerances (tiny inline models where a law can be isolated, the paper's bar scene with
the ``fast`` design or a zero gain otherwise); every new field is settable from a scenario and refused when wrong.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from helpers import make_zero_gain_design

from controller.config import preset
from controller.pipeline import run_design
from coopsim.errors import ConfigError
from coopsim.scenario import (
    apply_overrides,
    build_imperfections,
    build_scenario,
    list_scenario_fields,
    load_scenario,
)
from coopsim.scenario.imperfections import LoadFriction, Odometry
from sim.loop import STOP_REASONS, _Run, load_plant, run_simulation
from sim.pieces.friction import LoadFrictionPiece, fills_interaction_forces
from sim.pieces.localisation import LocalisationPiece

DT = 1e-3
G = 9.81


@pytest.fixture(scope="module")
def design():
    return run_design(preset("fast")).to_design()


@pytest.fixture(scope="module")
def zero(design):
    """The fast design with both gains zero: u = 0, ξ_d stays where it starts (the impedances hold the object)."""
    return make_zero_gain_design(design)


def _scenario(values: dict, name: str = "paper_bar"):
    return dataclasses.replace(load_scenario(name), imperfections=build_imperfections(values))


def _execute(design, values, name="paper_bar", gain="relaxed", hooks=(), **settings):
    """(the run's object, its SimResult): the _Run is kept to look at its pieces and model after the loop."""
    sc = _scenario(values, name)
    run = _Run(design, sc, sc.run.replace(stop_when_settled=False, **settings), gain, 0, load_plant(sc.team),
               tuple(hooks))
    return run, run.execute(None)


# --- load-dependent hinge friction ------------------------------------------------------------------------------
HINGE_XML = """<mujoco><option timestep="0.001" integrator="implicitfast"/><worldbody><body name="b">
  <joint name="j" type="hinge" axis="0 0 1"/><geom type="cylinder" size=".1 .05" mass="{mass}"/></body></worldbody>
  <actuator><motor joint="j"/></actuator></mujoco>"""


def _spin(mass: float, torque: float, mu_r: float = 0.05, steps: int = 500) -> tuple[float, float, LoadFrictionPiece]:
    """A body of ``mass`` on a vertical hinge through its centre (the hinge carries its weight, no gravity torque)
    driven by ``torque`` [N·m] against μ r |F|: (speed at the end, at the middle, the piece)."""
    m = mujoco.MjModel.from_xml_string(HINGE_XML.format(mass=mass))
    d = mujoco.MjData(m)
    piece = LoadFrictionPiece(LoadFriction(coefficient=mu_r / 0.01, radius=0.01), m, d, np.array([0]),
                              np.array([1]))
    piece.prepare_model(m)
    mujoco.mj_forward(m, d)
    d.ctrl[0] = torque
    speeds = []
    for k in range(steps):
        piece.disturb(k)
        mujoco.mj_step(m, d)
        speeds.append(d.qvel[0])
    return speeds[-1], speeds[steps // 2], piece


def test_hinge_friction_grows_with_the_load_it_carries():
    """The breakaway torque is μ r m g: below it the hinge does not accelerate (MuJoCo's soft friction creeps at a
    constant speed proportional to the torque, measured 0.083 rad/s at 0.8 ×: the speeds at 0.25 s and 0.5 s agree
    within 1 %), at 1.2 × it accelerates (measured 9.8 → 19.6 rad/s); the same 1.2 × holds a body twice as heavy.
    The force read is the body's weight (1e-6)."""
    mu_r, mass = 0.05, 2.0
    breakaway = mu_r * mass * G
    slow, middle, piece = _spin(mass, 0.8 * breakaway, mu_r)
    assert 0.0 < slow < 0.15 and slow == pytest.approx(middle, rel=0.01)
    assert piece.force[0] == pytest.approx(mass * G, rel=1e-6)  # computed here: the model has no force sensor
    assert not fills_interaction_forces(piece.model) and piece.refresh
    fast, middle, _ = _spin(mass, 1.2 * breakaway, mu_r)
    assert fast > 1.0 and fast > 1.5 * middle
    heavy, middle, _ = _spin(2 * mass, 1.2 * breakaway, mu_r)
    assert heavy < 0.15 and heavy == pytest.approx(middle, rel=0.01)


def test_hinge_friction_in_the_bar_scene_is_mu_r_times_the_hinge_loads(zero):
    """The bar (2 kg) held at rest by zero gains: each yaw hinge carries half its weight (hinge 2 also its 0.05 kg
    grip body), so each limit is μ r × 9.81 N and × 10.30 N (within 2 %); cfrc_int comes from the wrist sensors'
    pass (no extra computation); the bar's axial slide keeps no friction; the shared plant is untouched."""
    run, res = _execute(zero, {"load_friction": {"coefficient": 0.2, "radius": 0.01}}, duration=1.0)
    piece = next(p for p in run.pieces if isinstance(p, LoadFrictionPiece))
    assert not piece.refresh and res.stop_reason == "duration"
    np.testing.assert_allclose(piece.force, [1.0 * G, 1.05 * G], rtol=0.02)
    np.testing.assert_allclose(run.model.dof_frictionloss[piece.dofs], 0.002 * piece.force, rtol=1e-12)
    assert run.model.dof_frictionloss[run.plant.axial_dof] == 0.0
    assert load_plant("paper_bar").model.dof_frictionloss.max() == 0.0


def test_hinge_friction_adds_to_the_constant_grip_friction(zero):
    run, _ = _execute(zero, {"friction": {"grip_coulomb": 0.3}, "load_friction": {"coefficient": 0.2,
                                                                                   "radius": 0.01}}, duration=0.1)
    piece = next(p for p in run.pieces if isinstance(p, LoadFrictionPiece))
    np.testing.assert_allclose(run.model.dof_frictionloss[piece.dofs], 0.3 + 0.002 * piece.force, rtol=1e-12)


# --- the safety monitor ----------------------------------------------------------------------------------------------
def _press(scale: float = 20.0, start: float = 0.5):
    """A push of ``scale`` N down on the bar's middle from ``start`` [s] for 2 s."""
    return [{"start": start, "duration": 2.0, "force": [0.0, 0.0, -scale], "point": [0.28, 0.0, 0.0]}]


def test_a_force_above_the_threshold_stops_and_brakes_the_team(zero):
    """A 20 N press on the bar held by zero gains lifts each wrist force from 10 N to about 20 N at once (the bar's
    hinge and connects carry it): a 15 N monitor with 100 ms stops the team 100 ms after the press begins (within
    20 ms), then the motors give no torque, the brakes hold the arms (the grip points sink < 5 mm in the 0.5 s
    braked — measured 3.4 mm, MuJoCo's friction creeping — against > 5 cm with brakes of 0.1 % the rated torques)
    and the run ends 0.5 s later as ``safety_stop`` with the reason; at 30 N it never stops."""
    safety = {"max_wrist_force": 15.0, "over_time": 0.1, "brake_time": 0.5}
    run, res = _execute(zero, {"pushes": _press(), "safety": safety}, duration=3.0, record_every=1)
    piece = run.pieces[-1]
    assert res.stop_reason == "safety_stop" and STOP_REASONS["safety_stop"] and res.failed
    assert "wrist force" in res.stop_message and "> 15 N" in res.stop_message
    assert 0.6 <= piece.stop_time <= 0.62, piece.stop_time
    r = res.record
    assert r.t[-1] == pytest.approx(piece.stop_time + 0.5, abs=0.011)  # the checks run every 10 ms
    braked = r.t > piece.stop_time + 1e-9
    assert np.all(r.tau[braked] == 0.0) and np.abs(r.tau[~braked]).max() > 1.0
    sink = r.xi[braked][0, :, 2] - r.xi[braked][:, :, 2].min(axis=0)
    assert sink.max() < 0.005, sink
    _, loose = _execute(zero, {"pushes": _press(), "safety": {**safety, "brake_torque_ratio": 1e-3}}, duration=3.0)
    assert loose.record.xi[-1, :, 2].min() < r.xi[-1, :, 2].min() - 0.05  # without brakes the arms drop
    _, calm = _execute(zero, {"pushes": _press(), "safety": {**safety, "max_wrist_force": 30.0}}, duration=1.5)
    assert calm.stop_reason == "duration"
    assert np.linalg.norm(calm.record.f_object, axis=-1).max() > 15.0  # the press did exceed 15 N


def test_a_torque_above_its_ratio_stops_at_once_and_none_in_a_normal_run(zero):
    """Holding the arms at home takes tens of N·m on the shoulder joints: a monitor at 5 % of the rated torques
    stops the run within the over time; at 100 % (the LWR's rating) nothing stops it."""
    _, res = _execute(zero, {"safety": {"max_torque_ratio": 0.05, "over_time": 0.0, "brake_time": 0.1}},
                      duration=1.0)
    assert res.stop_reason == "safety_stop" and "rated" in res.stop_message and "at t = 0.000 s" in res.stop_message
    _, ok = _execute(zero, {"safety": {"max_torque_ratio": 1.0}}, duration=1.0)
    assert ok.stop_reason == "duration"


# --- the slipping grasp -----------------------------------------------------------------------------------------------
class Squeeze:
    """After the first step, move the two desired grip points δ [m] closer along the bar (u = 0 keeps them): the
    impedances squeeze the bar with K δ/2 (12 N for δ = 0.2 m, K = 120 N/m)."""

    def __init__(self, delta: float) -> None:
        self.delta = delta

    def after_step(self, k: int, state) -> None:
        if k == 0:
            xi_d = state.layer.xi_d
            e = (xi_d[1] - xi_d[0]) / np.linalg.norm(xi_d[1] - xi_d[0])
            xi_d[0] += 0.5 * self.delta * e
            xi_d[1] -= 0.5 * self.delta * e


def test_a_squeeze_beyond_the_grasps_capacity_slides_the_grips_until_it_is_the_capacity(zero):
    """δ = 0.2 m squeezes with 12 N. A perfect grasp (and one of 20 N capacity) holds it: the bar's axial spring reads
    −12 N at rest (±3 %) and nothing slips. With μ f_grip = 5 N the grips slide towards each other (grip 1 along +x,
    grip 2 along −x) until the squeeze is 5 N (±5 %): the slides add up to δ − 2 · 5 N / K = 0.117 m (±5 %)."""
    runs = {}
    for label, grasp in (("perfect", None), ("strong", 0.4), ("weak", 0.1)):
        values = {} if grasp is None else {"grasp": {"friction_coefficient": grasp, "grip_force": 50.0}}
        runs[label] = _execute(zero, values, duration=8.0, hooks=(Squeeze(0.2),))[1].record
    for label in ("perfect", "strong"):
        assert runs[label].f_axial_true[-1, 0] == pytest.approx(-12.0, rel=0.03)
    assert np.all(runs["perfect"].grip_slip == 0.0) and np.all(runs["strong"].grip_slip == 0.0)
    weak = runs["weak"]
    assert weak.f_axial_true[-1, 0] == pytest.approx(-5.0, rel=0.05)
    s1, s2 = weak.grip_slip[-1]
    assert s1 > 0.02 and s2 < -0.02
    assert s1 - s2 == pytest.approx(0.2 - 2 * 5.0 / 120.0, rel=0.05)
    dist = np.linalg.norm(weak.xi[-1, 1] - weak.xi[-1, 0])  # the grip points came closer by the slip
    assert dist == pytest.approx(np.linalg.norm(runs["perfect"].xi[-1, 1] - runs["perfect"].xi[-1, 0]) - (s1 - s2),
                                 abs=0.003)


def test_a_grasp_slips_only_on_a_bar(design):
    with pytest.raises(ConfigError, match="a grasp slips along a bar; scenario 'paper_free' has no object"):
        run_simulation(design, _scenario({"grasp": {"friction_coefficient": 0.3}}, "paper_free"), duration=0.01)


# --- odometry -----------------------------------------------------------------------------------------------------
def _drive(spec: Odometry, path: np.ndarray, seed: int = 0) -> tuple[np.ndarray, LocalisationPiece]:
    """Feed ``path`` (S, 3) of true poses (x, y, yaw) through the piece (velocities by differences); the readings."""
    piece = LocalisationPiece(spec, np.array([0, 1, 2]), np.random.default_rng(seed))
    out = np.empty_like(path)
    q, v = np.zeros(3), np.zeros(3)
    for i, pose in enumerate(path):
        q[:] = pose
        v[:] = (pose - path[i - 1]) / DT if i else 0.0
        piece.sense_state(q, v)
        out[i] = q
    return out, piece


def _arc(n: int = 2000) -> np.ndarray:
    """2 m along x then a quarter turn while moving 1 m along y (1 mm and ~0.8 mrad per step)."""
    s = np.linspace(0.0, 1.0, n)
    return np.stack([2.0 * np.minimum(2 * s, 1.0), np.maximum(2 * s - 1.0, 0.0), 0.5 * np.pi * np.maximum(2 * s - 1, 0)],
                    axis=1)


def test_odometry_drift_scales_the_travel_and_the_turn_exactly():
    """Scale errors alone: the believed pose is the start plus (1 + d) × the true displacement in x, y whatever the
    path (the heading is right), and the believed yaw (1 + d_θ) × the true turn; 1e-12."""
    path = _arc()
    out, _ = _drive(Odometry(drift_per_metre=0.03), path)
    np.testing.assert_allclose(out[:, :2] - path[0, :2], 1.03 * (path[:, :2] - path[0, :2]), atol=1e-12)
    np.testing.assert_array_equal(out[:, 2], path[:, 2])
    out, _ = _drive(Odometry(drift_per_radian=0.05), path)
    np.testing.assert_allclose(out[:, 2], 1.05 * path[:, 2], atol=1e-12)
    straight = np.stack([np.linspace(0, 1, 1001), np.zeros(1001), np.zeros(1001)], axis=1)
    out, _ = _drive(Odometry(yaw_drift_per_metre=0.01), straight)
    assert out[-1, 2] == pytest.approx(0.01, rel=1e-9)  # 1 m travelled turns the belief by 0.01 rad
    assert out[-1, 1] == pytest.approx(0.01 / 2, rel=2e-3)  # and bends its path: y ≈ d L² / 2


def test_odometry_random_walk_and_noise_have_the_stated_statistics():
    """Over 1 m straight, the random walk's error has variance σ² L per axis (300 seeds: within 20 %); the white
    noise of the reading has σ (within 5 %) and no mean; the same seed gives the same readings."""
    straight = np.stack([np.linspace(0, 1, 1001), np.zeros(1001), np.zeros(1001)], axis=1)
    spec = Odometry(random_walk_per_metre=0.01)
    ends = np.array([_drive(spec, straight, seed)[0][-1, :2] - straight[-1, :2] for seed in range(300)])
    np.testing.assert_allclose(ends.var(axis=0), [1e-4, 1e-4], rtol=0.2)
    out, _ = _drive(Odometry(noise_position=0.002, noise_yaw=0.001), straight, seed=5)
    noise = out - straight
    np.testing.assert_allclose(noise.std(axis=0), [0.002, 0.002, 0.001], rtol=0.05)
    assert np.abs(noise.mean(axis=0)).max() < 4 * 0.002 / math.sqrt(len(noise))
    again, _ = _drive(Odometry(noise_position=0.002, noise_yaw=0.001), straight, seed=5)
    np.testing.assert_array_equal(out, again)


def test_odometry_in_the_loop_puts_the_true_team_where_the_belief_is_wrong(design):
    """The fast relaxed team on the free scene for 4 s with a 5 % scale error and a 5 % turn error: the record's
    believed pose is off the true one by centimetres; the true grip points (xi_true) are MuJoCo's own (the tool
    bodies' poses and the ee sites' offsets, 1e-9) and differ from the believed ones (xi) by the pose error; the
    platform law read the belief; without odometry xi_true is xi exactly."""
    values = {"odometry": {"drift_per_metre": 0.05, "drift_per_radian": 0.05}}
    run, res = _execute(design, values, name="paper_free", duration=4.0)
    r = res.record
    err = np.hypot(*(r.platform_believed - r.platform)[:, :2].T)
    assert err.max() > 0.02 and res.stop_reason == "duration"
    m, plant = run.model, run.plant
    tools = [res.poses.names.index(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.site_bodyid[s])))
             for s in plant.ee_site_ids]
    for i, (tool, site) in enumerate(zip(tools, plant.ee_site_ids, strict=True)):
        rot = np.array([_quat_to_mat(qt) for qt in res.poses.xquat[:, tool]])
        ee = res.poses.xpos[:, tool] + rot @ m.site_pos[site]
        np.testing.assert_allclose(r.xi_true[:, i], ee, atol=1e-9)
    assert np.abs(r.xi_true - r.xi).max() > 0.02
    ideal = run_simulation(design, load_scenario("paper_free"), duration=0.5).record
    np.testing.assert_array_equal(ideal.xi_true, ideal.xi)
    np.testing.assert_array_equal(ideal.platform_believed, ideal.platform)


def _quat_to_mat(quat: np.ndarray) -> np.ndarray:
    out = np.zeros(9)
    mujoco.mju_quat2Mat(out, quat)
    return out.reshape(3, 3)


# --- descriptions: scenario fields, TOML tables, bad values -----------------------------------------------------------
def test_every_new_field_is_a_scenario_field_and_settable():
    fields = set(list_scenario_fields())
    for section, cls in (("load_friction", LoadFriction), ("odometry", Odometry)):
        assert {f"imperfections.{section}.{f.name}" for f in dataclasses.fields(cls)} <= fields
    assert {"imperfections.safety.max_wrist_force", "imperfections.safety.brake_time",
            "imperfections.grasp.friction_coefficient", "imperfections.grasp.slip_damping"} <= fields
    sc = build_scenario({"name": "t", "base": "paper_bar", "imperfections": {
        "safety": {"max_wrist_force": 30.0}, "grasp": {"friction_coefficient": 0.3},
        "odometry": {"noise_yaw": 1e-3}, "load_friction": {"coefficient": 0.1, "radius": 0.01}}})
    imp = sc.imperfections
    assert set(imp.active) == {"load_friction", "safety", "grasp", "odometry"}  # the tables given, and no other
    assert imp.grasp.capacity == pytest.approx(15.0) and imp.safety.over_time == 0.01
    swept = apply_overrides(sc, {"imperfections.odometry.drift_per_metre": 0.02})
    assert swept.imperfections.odometry.drift_per_metre == 0.02 and swept.imperfections.odometry.noise_yaw == 1e-3
    assert load_scenario("paper_bar").imperfections.active == ()


def test_the_tables_load_from_a_scenario_file(tmp_path):
    path = tmp_path / "hw.toml"
    path.write_text('name = "hw"\nbase = "paper_bar"\n[imperfections.load_friction]\ncoefficient = 0.15\n'
                    'radius = 0.01\n[imperfections.safety]\nmax_wrist_force = 30.0\nover_time = 0.1\n'
                    '[imperfections.grasp]\nfriction_coefficient = 0.3\ngrip_force = 50.0\n'
                    '[imperfections.odometry]\ndrift_per_metre = 0.02\nnoise_yaw = 2e-4\n', encoding="utf-8")
    imp = load_scenario(path).imperfections
    assert (imp.load_friction.radius, imp.safety.over_time, imp.grasp.grip_force, imp.odometry.noise_yaw) == \
        (0.01, 0.1, 50.0, 2e-4)


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"load_friction": {"radius": -0.01}}, r"imperfections.load_friction.radius \[m\] must be a finite number >= 0"),
        ({"safety": {"max_wrist_force": 0.0}}, r"safety.max_wrist_force \[N\] must be a finite number > 0"),
        ({"safety": {"over_time": -1.0}}, r"safety.over_time \[s\] must be a finite number >= 0"),
        ({"safety": {"threshold": 1.0}}, r"imperfections.safety: unknown key\(s\) 'threshold'; valid keys: "
                                         r"max_wrist_force"),
        ({"grasp": {"grip_force": 0.0}}, r"grasp.grip_force \[N\] must be a finite number > 0"),
        ({"grasp": {"friction_coefficient": float("inf")}}, r"grasp.friction_coefficient must be a finite number"),
        ({"odometry": {"drift_per_metre": -1.0}}, r"odometry.drift_per_metre must be a finite number > -1"),
        ({"odometry": {"noise_position": -0.1}}, r"odometry.noise_position must be a finite number >= 0"),
    ],
)
def test_bad_values_are_clear_errors(values, message):
    with pytest.raises(ConfigError, match=message):
        build_imperfections(values)
