"""Imperfections: each one's physics or statistics with a stated tolerance, each able to fail; the seed; bad values.

Unit tests drive the pieces (sim.pieces) directly; loop tests run the paper's bar scene for a few seconds with the
fast design.
"""

from __future__ import annotations

import copy
import dataclasses
import types
from pathlib import Path

import mujoco
import numpy as np
import pytest

from controller.config import preset
from controller.pipeline import run_design
from coopsim.errors import ConfigError
from coopsim.scenario import RunSettings, apply_overrides, load_scenario
from coopsim.scenario.imperfections import (
    Friction,
    Imperfections,
    PlatformModel,
    Push,
    RandomPushes,
    SensorModel,
    TorqueDelay,
    build_imperfections,
)
from sim.loop import load_plant, run_simulation
from sim.pieces import (
    PIECES,
    FrictionPiece,
    ModelErrorPiece,
    PlatformServoPiece,
    RunContext,
    SensorPiece,
    TorqueDelayPiece,
    build_pieces,
)

DT = 1e-3


@pytest.fixture(scope="module")
def design():
    return run_design(preset("fast")).to_design()


def _run(design, imperfections: dict, duration=2.0, seed=0, gain="relaxed", scenario="paper_bar", **kw):
    sc = dataclasses.replace(load_scenario(scenario), imperfections=build_imperfections(imperfections))
    return run_simulation(design, sc, gain=gain, duration=duration, seed=seed, stop_when_settled=False, **kw)


# --- sensors ----------------------------------------------------------------------------------------------------
def test_noise_has_the_stated_statistics():
    """20 000 readings of a zero signal: mean within 4 σ/√n of the bias, σ within 3 % (per axis)."""
    spec = SensorModel(noise_force=0.3, noise_torque=0.02, bias_force=(0.5, 0.0, -0.2))
    pipe = SensorPiece(spec, 2, DT, np.random.default_rng(3))
    raw, out = np.zeros((2, 6)), np.zeros((2, 6))
    samples = np.empty((20_000, 2, 6))
    for i in range(len(samples)):
        pipe.sense(raw, out)
        samples[i] = out
    sigma = np.array([0.3] * 3 + [0.02] * 3)
    bias = np.array([0.5, 0.0, -0.2, 0.0, 0.0, 0.0])
    np.testing.assert_array_less(np.abs(samples.mean(axis=0) - bias),
                                 np.broadcast_to(4 * sigma / np.sqrt(len(samples)), (2, 6)))
    np.testing.assert_allclose(samples.std(axis=0), np.broadcast_to(sigma, (2, 6)), rtol=0.03)


def test_the_filter_has_its_time_constant():
    """A unit step through the low-pass reaches 1 − 1/e at t = τ (backward Euler: within one step)."""
    tau = 0.02
    pipe = SensorPiece(SensorModel(filter_time_constant=tau), 1, DT, np.random.default_rng(0))
    out = np.zeros((1, 6))
    pipe.sense(np.zeros((1, 6)), out)  # starts at the first reading
    ys = []
    for _ in range(100):
        pipe.sense(np.ones((1, 6)), out)
        ys.append(out[0, 0])
    k = int(np.argmax(np.asarray(ys) >= 1 - np.exp(-1))) + 1  # steps to 63.2 %
    assert abs(k * DT - tau) <= 1.01 * DT  # measured: 21 steps for τ = 20 ms
    pipe_off = SensorPiece(SensorModel(), 1, DT, np.random.default_rng(0))
    pipe_off.sense(np.ones((1, 6)), out)
    assert out[0, 0] == 1.0  # no filter: no lag


def test_bias_and_sensor_delay_in_the_loop(design):
    """In a run, the controller's reading is MuJoCo's plus the bias, exactly; with a delay of k steps it is the
    reading of k steps before (rows every step)."""
    bias = {"sensor": {"bias_force": [0.4, -0.2, 0.1], "bias_torque": [0.0, 0.01, 0.0]}}
    r = _run(design, bias, duration=0.2).record
    np.testing.assert_allclose(r.sensor_measured - r.sensor_true, np.broadcast_to(
        [0.4, -0.2, 0.1, 0.0, 0.01, 0.0], r.sensor_true.shape), atol=1e-12)
    k = 3
    r = _run(design, {"sensor": {"delay_steps": k}}, duration=0.2, record_every=1).record
    np.testing.assert_array_equal(r.sensor_measured[k:], r.sensor_true[:-k])
    ideal = _run(design, {}, duration=0.2, record_every=1).record
    np.testing.assert_array_equal(ideal.sensor_measured, ideal.sensor_true)


# --- torques ----------------------------------------------------------------------------------------------------
def test_torque_delay_shifts_the_series_by_exactly_k_steps():
    initial = np.array([7.0, 8.0])
    pipe = TorqueDelayPiece(TorqueDelay(3), initial)
    applied = np.zeros(2)
    out = []
    for j in range(10):
        pipe.actuate(np.array([j, -j], float), applied)
        out.append(applied.copy())
    out = np.asarray(out)
    np.testing.assert_array_equal(out[:3], np.tile(initial, (3, 1)))  # the home's holding torques until then
    np.testing.assert_array_equal(out[3:, 0], np.arange(7))


def test_torque_delay_in_the_loop_delays_the_applied_torques(design):
    """The recorded (applied) torques with a 2-step delay are the ideal run's... not exactly (the delay changes the
    motion), but the first two rows hold the home's holding torques and the run stays stable and close."""
    r = _run(design, {"actuation": {"delay_steps": 2}}, duration=1.0, record_every=1)
    home = load_plant("paper_bar").model.key_ctrl[0][load_plant("paper_bar").arm_actuators]
    np.testing.assert_array_equal(r.record.tau[:2].reshape(2, -1), np.tile(home, (2, 1)))
    ideal = _run(design, {}, duration=1.0, record_every=1)
    assert not r.failed
    assert np.abs(r.record.xi - ideal.record.xi).max() < 0.01


# --- friction -----------------------------------------------------------------------------------------------------
def test_friction_holds_a_joint_below_breakaway():
    """MuJoCo's frictionloss, as the loop sets it: a horizontal hinge (no gravity torque) under 0.8 × the breakaway
    torque does not accelerate — MuJoCo's friction is soft, so it creeps at a constant ~0.03 rad/s (measured 0.027)
    — while under 1.05 × it accelerates (0.82 rad/s after 0.5 s)."""
    xml = """<mujoco><option timestep="0.001" integrator="implicitfast"/><worldbody><body>
      <joint name="j" type="hinge" axis="0 0 1"/><geom type="box" size=".3 .05 .05" mass="2"/></body></worldbody>
      <actuator><motor joint="j"/></actuator></mujoco>"""
    for scale, moves in ((0.8, False), (1.05, True)):
        m = mujoco.MjModel.from_xml_string(xml)
        m.dof_frictionloss[0] = 2.0
        d = mujoco.MjData(m)
        d.ctrl[0] = 2.0 * scale
        speeds = []
        for _ in range(500):
            mujoco.mj_step(m, d)
            speeds.append(d.qvel[0])
        accelerating = speeds[-1] > 0.5 and speeds[-1] > 1.5 * speeds[250]
        assert accelerating == moves and (moves or abs(speeds[-1]) < 0.05), (scale, speeds[-1])


def test_friction_is_set_on_the_runs_model_only(design):
    """The friction piece changes the run's own MuJoCo model (read by a step hook): Coulomb friction on the arm
    joints, viscous damping on the object's yaw hinges, none on the bar's axial gauge; the shared plant's model is
    untouched (the next run is ideal again)."""
    sc = dataclasses.replace(load_scenario("paper_bar"),
                             imperfections=Imperfections(friction=Friction(arm_coulomb=1.5, grip_viscous=0.2)))
    plant = load_plant(sc.team)
    seen = {}

    class Probe:
        def before_step(self, k, state):
            if k == 0:
                seen["frictionloss"] = state.model.dof_frictionloss.copy()
                seen["damping"] = state.model.dof_damping.copy()

    run_simulation(design, sc, duration=0.01, hooks=(Probe(),))
    arm = plant.scene.ids.arm_dof_adr.ravel()
    np.testing.assert_allclose(seen["frictionloss"][arm], 1.5)
    axial = plant.axial_dof
    assert seen["frictionloss"][axial] == 0.0  # the bar's force gauge keeps no friction
    assert seen["damping"][axial] == plant.model.dof_damping[axial]
    m = plant.model
    hinges = [int(m.jnt_dofadr[j]) for j in plant.scene.ids.object_joint_ids if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    assert hinges  # the bar's grips turn about their yaw hinges: the test can fail
    np.testing.assert_allclose(seen["damping"][hinges], m.dof_damping[hinges] + 0.2, rtol=0, atol=1e-12)
    assert plant.model.dof_frictionloss.max() == 0.0  # the shared plant's model is untouched
    # the piece alone, on a copy: the same change, and nothing else
    model = copy.copy(plant.model)
    FrictionPiece(sc.imperfections.friction, plant).prepare_model(model)
    np.testing.assert_array_equal(model.dof_frictionloss, seen["frictionloss"])
    np.testing.assert_array_equal(model.dof_damping, seen["damping"])
    assert plant.model.dof_frictionloss.max() == 0.0


# --- the platform ------------------------------------------------------------------------------------------------
def test_the_record_never_exceeds_the_platform_limits(design):
    """The LQR drives the base at up to 0.16 m/s; limited to 0.12 m/s and 0.3 m/s² (yaw 0.05 rad/s, 0.2 rad/s²) the
    command respects the limits exactly and the servo's realised velocity within 1 % + 1 mm/s (measured 0.1 %: the
    arms' reaction pushes the 90 kg base a little past its velocity servo's command)."""
    vmax, amax = np.array([0.12, 0.12, 0.05]), np.array([0.3, 0.3, 0.2])
    r = _run(design, {"platform": {"max_velocity": vmax.tolist(), "max_acceleration": amax.tolist(),
                                   "lag": 0.05}}, duration=5.0, record_every=1, gain="lqr").record
    assert r.t[-1] == pytest.approx(5.0)
    assert np.all(np.abs(r.platform_command) <= vmax + 1e-12)
    assert np.all(np.abs(r.platform_velocity) <= 1.01 * vmax + 1e-3)
    acc = np.diff(r.platform_command, axis=0) / DT
    assert np.all(np.abs(acc) <= amax * (1 + 1e-9))
    assert np.abs(r.platform_command[:, :2]).max() == pytest.approx(0.12)  # the limit is reached: the test can fail
    ideal = _run(design, {}, duration=5.0, record_every=1, gain="lqr").record
    assert np.abs(ideal.platform_velocity[:, :2]).max() > 0.15  # without limits the base goes faster


def test_platform_servo_lags_and_limits():
    p = PlatformServoPiece(PlatformModel(lag=0.1), DT)
    out = np.zeros(3)
    for _ in range(100):  # 0.1 s = one time constant
        p.command(np.array([1.0, 0.0, 0.0]), out)
    assert out[0] == pytest.approx(1 - np.exp(-1), abs=0.005)


# --- pushes -------------------------------------------------------------------------------------------------------
def test_a_push_is_applied_and_felt_by_the_wrist_sensors(design):
    """A 10 N push along y on the bar's middle for 0.5 s: the record's disturbance integrates to the impulse 5 N·s
    (to one step), it acts only in its window, and the arms' measured forces on the bar answer it: their sum moves
    by about −10 N along y during the push (quasi-static, within 25 %)."""
    push = {"pushes": [{"start": 1.0, "duration": 0.5, "force": [0.0, 10.0, 0.0], "point": [0.28, 0.0, 0.0]}]}
    r = _run(design, push, duration=2.0, gain="lqr", record_every=1).record
    impulse = r.disturbance[:, :3].sum(axis=0) * DT
    np.testing.assert_allclose(impulse, [0.0, 5.0, 0.0], atol=10 * DT)
    inside = (r.t >= 1.0) & (r.t < 1.5 - 1e-9)
    assert np.all(r.disturbance[~inside] == 0.0) and np.all(r.disturbance[inside, 1] == 10.0)
    ideal = _run(design, {}, duration=2.0, gain="lqr", record_every=1).record
    before = r.t < 1.0  # the runs are the same until the push
    np.testing.assert_array_equal(r.xi[before], ideal.xi[before])
    dy = r.xi[:, :, 1].mean(axis=1) - ideal.xi[:, :, 1].mean(axis=1)
    assert dy[np.searchsorted(r.t, 1.5)] > 0.005  # pushed along +y
    sensed = _total_sensed_force(r) - _total_sensed_force(ideal)
    late_in_push = (r.t > 1.3) & (r.t < 1.5)
    assert sensed[late_in_push, 1].mean() == pytest.approx(-10.0, rel=0.25)


def _total_sensed_force(record) -> np.ndarray:
    """Σ_i of the horizontal force (x, y) the wrist sensors read, in the world frame: the wrist frames point down
    and follow the platform's yaw θ (R = R_z(θ) diag(−1, 1, −1), held by the rotational impedance)."""
    f = record.sensor_measured[:, :, :3]
    c, s = np.cos(record.platform[:, 2])[:, None], np.sin(record.platform[:, 2])[:, None]
    fx = -c * f[:, :, 0] - s * f[:, :, 1]
    fy = -s * f[:, :, 0] + c * f[:, :, 1]
    return np.stack([fx.sum(axis=1), fy.sum(axis=1)], axis=1)


def test_random_pushes_come_from_the_runs_generator():
    rp = RandomPushes(count=3, window=(1.0, 5.0), force_max=8.0, duration=0.1)
    a, b = rp.draw(np.random.default_rng(1)), rp.draw(np.random.default_rng(1))
    assert a == b and a != rp.draw(np.random.default_rng(2))
    for p in a:
        assert 1.0 <= p.start <= 5.0 and np.hypot(*p.force[:2]) <= 8.0 and p.force[2] == 0.0


# --- wrong knowledge -------------------------------------------------------------------------------------------
def test_a_payload_error_lifts_the_grips_by_its_weight_over_the_stiffness(design):
    """With u = 0 (a zero gain) the impedances hold the bar: a payload error Δm fed forward lifts each grip by
    Δm g / (N K) at rest — 0.5 kg: 20.4 mm (measured within 3 %)."""
    zero = types.SimpleNamespace(**{f.name: getattr(design, f.name) for f in dataclasses.fields(design)})
    zero.gains = {"relaxed": np.zeros_like(design.gains["relaxed"])}
    runs = {}
    for dm in (0.0, 0.5):
        sc = apply_overrides(load_scenario("paper_bar"), {"imperfections.model.payload_mass_error": dm})
        runs[dm] = run_simulation(zero, sc, gain="relaxed", duration=4.0, stop_when_settled=False).record
    lift = runs[0.5].xi[-1, :, 2] - runs[0.0].xi[-1, :, 2]
    np.testing.assert_allclose(lift, 0.5 * 9.81 / (2 * 120.0), rtol=0.03)


def test_link_mass_errors_are_drawn_and_change_the_run(design):
    a = _run(design, {"model": {"link_mass_error": 0.1}}, duration=0.5, seed=4)
    b = _run(design, {}, duration=0.5, seed=4)
    assert np.abs(a.record.tau - b.record.tau).max() > 0.1
    # the factors are drawn from the run's generator (seeded with run.seed), first of the pieces' draws
    plant = load_plant("paper_bar")
    imp = build_imperfections({"model": {"link_mass_error": 0.1}})
    assert next(iter(PIECES)) == "model"

    def factors(seed):
        model = copy.copy(plant.model)
        ctx = RunContext(plant, model, mujoco.MjData(model), np.random.default_rng(seed), 1e-3, "paper_bar")
        (piece,) = build_pieces(imp, ctx)
        assert isinstance(piece, ModelErrorPiece)
        return piece.link_mass_factors

    f1, f2 = factors(4), factors(5)
    assert len(f1) == 14 and not np.array_equal(f1, f2) and 0.5 < f1.min() and f1.max() < 1.5
    np.testing.assert_array_equal(f1, 1.0 + 0.1 * np.random.default_rng(4).standard_normal(14))


# --- the seed, the ideal path, bad values ---------------------------------------------------------------------
def test_the_same_seed_gives_bit_identical_records_another_seed_others(design):
    noisy = {"sensor": {"noise_force": 0.3}, "random_pushes": {"count": 1, "window": [0.2, 0.4], "force_max": 5}}
    a, b, c = (_run(design, noisy, duration=0.8, seed=s).record for s in (1, 1, 2))
    np.testing.assert_array_equal(a.xi, b.xi)
    np.testing.assert_array_equal(a.sensor_measured, b.sensor_measured)
    assert not np.array_equal(a.xi, c.xi)
    assert a.sensor_measured.shape == a.sensor_true.shape


def test_the_robustness_scenario_loads_and_records_its_seed():
    import tomllib

    path = Path(__file__).resolve().parents[1] / "scenarios" / "robustness.toml"
    sc = load_scenario(str(path))
    # exactly the imperfection tables the file gives are active
    assert set(sc.imperfections.active) == set(tomllib.loads(path.read_text())["imperfections"])
    assert sc.run.seed == 1
    sweep = apply_overrides(sc, {"imperfections.sensor.noise_force": 1.0, "run.seed": 3})
    assert sweep.imperfections.sensor.noise_force == 1.0 and sweep.imperfections.platform.lag == 0.05
    assert sweep.run.seed == 3 and isinstance(sweep.run, RunSettings)


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"sensor": {"noise_force": -0.1}}, r"imperfections.sensor.noise_force must be a finite number >= 0"),
        ({"sensor": {"delay_steps": 1.5}}, r"sensor.delay_steps must be a whole number of 1 ms steps"),
        ({"actuation": {"delay_steps": -1}}, r"actuation.delay_steps must be a whole number"),
        ({"platform": {"max_velocity": [0.5, 0.0, 0.5]}}, r"platform.max_velocity must be 3 finite numbers each > 0"),
        ({"platform": {"max_acceleration": -1.0}}, r"platform.max_acceleration must be 3 finite numbers each > 0"),
        ({"pushes": [{"start": 1.0, "duration": 0.0, "force": [1, 0, 0]}]}, r"pushes.duration must be a finite"),
        ({"sensor": {"noise": 1.0}}, r"imperfections.sensor: unknown key\(s\) 'noise'; valid keys: noise_force"),
        ({"wind": {}}, r"imperfections: unknown key\(s\) 'wind'; valid keys: sensor, actuation"),
        ({"random_pushes": {"window": [5.0, 1.0]}}, r"window must be \(t0, t1\) with t0 <= t1"),
    ],
)
def test_bad_values_are_clear_errors(values, message):
    with pytest.raises(ConfigError, match=message):
        build_imperfections(values)


def test_the_platform_table_is_every_bases_or_one_per_base():
    """``[imperfections.platform]`` one table (every base), ``[[imperfections.platform]]`` a list (one per base, base
    0 first); list_base_platforms gives each base's, refusing a list of another length than the bases; an empty list
    and a bad value in one base's table are refused naming it."""
    from coopsim.scenario.imperfections import PlatformModel, list_base_platforms

    one = build_imperfections({"platform": {"lag": 0.05}})
    assert list_base_platforms(one, 3) == (PlatformModel(lag=0.05),) * 3 and one.active == ("platform",)
    per = build_imperfections({"platform": [{}, {"max_velocity": [0.1, 0.1, 0.1]}]})
    assert list_base_platforms(per, 2) == (PlatformModel(), PlatformModel(max_velocity=(0.1, 0.1, 0.1)))
    assert per.active == ("platform",) and build_imperfections({"platform": [{}, {}]}).active == ()
    assert list_base_platforms(build_imperfections({"platform": [{}, {}]}), 2) is None
    assert list_base_platforms(build_imperfections({}), 2) is None
    with pytest.raises(ConfigError, match=r"imperfections.platform: 2 tables .* for a team of 3 bases; expected 3"):
        list_base_platforms(per, 3)
    with pytest.raises(ConfigError, match=r"imperfections.platform: expected one table per base .* empty list"):
        build_imperfections({"platform": []})
    with pytest.raises(ConfigError, match=r"platform.lag must be a finite number >= 0"):
        build_imperfections({"platform": [{}, {"lag": -1.0}]})


def test_a_push_without_an_object_and_a_negative_payload_are_refused(design):
    with pytest.raises(ConfigError, match="has no object to push"):
        _run(design, {"pushes": [{"start": 0.0, "duration": 0.1, "force": [1, 0, 0]}]}, scenario="paper_free",
             duration=0.01)
    with pytest.raises(ConfigError, match="makes the assumed payload negative"):
        _run(design, {"model": {"payload_mass_error": -3.0}}, duration=0.01)
    assert Push(0.0, 0.1, (1, 0, 0)).point == (0.0, 0.0, 0.0)


def test_arms_that_do_not_know_the_bases_acceleration_are_thrown_off_by_it(design):
    """The fast design accelerates the base at up to ~20 m/s² in its first second; arms whose inverse dynamics take
    the base's acceleration as zero leave the ideal run's path by about a centimetre (measured 10 mm), while knowing it
    (the default) the ideal path is kept exactly."""
    unknown = _run(design, {"model": {"platform_acceleration_known": False}}, duration=2.0, scenario="paper_free")
    ideal = _run(design, {}, duration=2.0, scenario="paper_free")
    dev = np.abs(unknown.record.xi - ideal.record.xi).max()
    assert 0.003 < dev < 0.2, dev
    with pytest.raises(ConfigError, match="platform_acceleration_known must be true or false"):
        build_imperfections({"model": {"platform_acceleration_known": 1}})
