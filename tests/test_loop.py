"""The 1 kHz loop on the committed scenes with the ``fast`` design: physics vs the linear model, determinism, the
relaxed gain's lower internal force, sensor vs ground truth, the full transfer, stop reasons, configuration errors.

Golden values (measured with mujoco 4.0.1 / pin 4.1.0 on x86-64; regenerate with
``python tests/test_loop.py``, which prints them):
"""

import dataclasses
import types

import mujoco
import numpy as np
import pytest

from controller.config import preset
from controller.linear import simulate_linear
from controller.pipeline import run_design
from coopsim.errors import ConfigError
from sim.loop import SimConfig, load_plant, run_simulation
from sim.plant import build_plant

#: peak |axial force| [N] over the first 10 s in scene_bar from ic 0, and the LQR/relaxed ratio (tolerance ±15 %)
GOLDEN_PEAK_RELAXED = 1.016
GOLDEN_PEAK_LQR = 10.37
GOLDEN_RATIO = GOLDEN_PEAK_LQR / GOLDEN_PEAK_RELAXED
RATIO_TOL = 0.15


@pytest.fixture(scope="module")
def design():
    return run_design(preset("fast")).to_design()


@pytest.fixture(scope="module")
def bar_runs(design):
    cfg = SimConfig(scene="bar", duration=10.0, stop_when_settled=False)
    return {g: run_simulation(design, dataclasses.replace(cfg, gain=g)) for g in ("relaxed", "lqr")}


@pytest.mark.parametrize("gain", ["relaxed", "lqr"])
def test_free_scene_follows_the_linear_model(design, gain):
    """Grip-point paths in scene_free within 2 cm of the linear closed loop (measured: 1.03 cm relaxed, at ~1.2 s while
    the formation turns, where the robots' tracking errors differ and the model's averaged coupling (1/N) Σ K(ξ_d − ξ)
    is not the physical per-robot K(ξ_d,i − ξ_i); 0.20 cm LQR)."""
    res = run_simulation(design, SimConfig(scene="free", gain=gain, duration=8.0, stop_when_settled=False))
    K = design.gains[gain]
    lin = simulate_linear(design.A, design.B, K, design.x_e, design.x0[:1], 8.0, dt=0.01).positions()[0]
    r = res.record
    np.testing.assert_allclose(r.t, 0.01 * np.arange(len(r.t)), atol=1e-12)
    dev = np.linalg.norm(r.xi - lin[: len(r.t)], axis=-1)
    assert dev.max() < 0.02
    assert res.stop_reason == "duration" and not res.failed


def test_two_runs_are_bit_identical(design):
    cfg = SimConfig(scene="bar", gain="relaxed", duration=0.5)
    a, b = run_simulation(design, cfg), run_simulation(design, cfg)
    for field in dataclasses.fields(a.record):
        assert np.array_equal(getattr(a.record, field.name), getattr(b.record, field.name), equal_nan=True), field.name
    assert np.array_equal(a.poses.xpos, b.poses.xpos)


def test_body_poses_are_those_of_the_recorded_state(design):
    """Each row's body poses (the .rrd's 3-D view) are the kinematics of that row's qpos, to 1e-12 m, the last row
    included (it is taken after the loop, not from a physics step)."""
    res = run_simulation(design, SimConfig(scene="bar", gain="lqr", duration=0.3))
    plant = load_plant("bar")
    m = plant.model
    d = mujoco.MjData(m)
    ids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in res.poses.names]
    assert len(res.poses.t) == len(res.record.t) == 31
    for k in (0, 1, 15, 30):
        d.qpos[:] = res.record.q[k]
        mujoco.mj_kinematics(m, d)
        np.testing.assert_allclose(res.poses.xpos[k], d.xpos[ids], rtol=0, atol=1e-12)
        np.testing.assert_allclose(res.poses.xquat[k], d.xquat[ids], rtol=0, atol=1e-12)


def test_relaxed_gain_squeezes_the_bar_less(bar_runs):
    """Regression: peak internal force along the bar, relaxed vs LQR, first 10 s (ic 0)."""
    peak = {g: r.summary["peak_axial_force"] for g, r in bar_runs.items()}
    rms = {g: r.summary["rms_axial_force"] for g, r in bar_runs.items()}
    assert peak["relaxed"] == pytest.approx(GOLDEN_PEAK_RELAXED, rel=RATIO_TOL)
    assert peak["lqr"] == pytest.approx(GOLDEN_PEAK_LQR, rel=RATIO_TOL)
    assert peak["lqr"] / peak["relaxed"] == pytest.approx(GOLDEN_RATIO, rel=RATIO_TOL)
    assert rms["lqr"] > 10 * rms["relaxed"]
    assert bar_runs["lqr"].record.f_axial[-1, 0] < 0  # the LQR team squeezes the bar


@pytest.mark.parametrize("gain", ["relaxed", "lqr"])
def test_sensor_force_agrees_with_the_bar_spring(bar_runs, gain):
    """Internal force along the bar from the wrist sensors vs the axial spring, every recorded row of a moving run:
    within 5 % or 0.2 N (measured: ≤ 0.11 N, RMS 0.02 N; the sensors and the spring are read at the same instant)."""
    r = bar_runs[gain].record
    err = np.abs(r.f_axial[:, 0] - r.f_axial_true[:, 0])
    assert np.all(err <= np.maximum(0.05 * np.abs(r.f_axial_true[:, 0]), 0.2))
    s = bar_runs[gain].summary
    assert s["peak_axial_force"] == pytest.approx(s["peak_axial_force_true"], abs=0.25)


def test_full_transfer_reaches_the_goal_within_limits(design):
    """The relaxed team carries the bar 3.8 m and turns it 90° to within 1 cm of the goal, within joint and torque
    limits (measured: settled at ~21 s, margins ≥ 25°, torques ≤ 22 % of the limits, no clipping)."""
    res = run_simulation(design, SimConfig(scene="bar", gain="relaxed", duration=40.0))
    s = res.summary
    assert res.stop_reason == "settled" and s["settled"]
    assert max(s["final_goal_error"]) <= 0.01
    assert s["time_to_goal"] < 25.0
    assert s["platform_travel"]["distance"] == pytest.approx(3.8, abs=0.1)
    assert abs(s["platform_travel"]["yaw_deg"]) == pytest.approx(90.0, abs=2.0)
    assert s["min_joint_margin_deg"] > 15.0
    assert max(s["peak_torque_ratio"]) < 0.5
    assert s["clip_count"] == 0
    assert s["max_formation_error"] < 0.001


def test_initial_condition_moves_the_platform(design):
    base = run_simulation(design, SimConfig(scene="free", duration=0.05))
    shifted = run_simulation(design, SimConfig(scene="free", duration=0.05, ic=1))
    offset = design.x0[1].reshape(2, 3, 3)[0, 1] - design.x0[0].reshape(2, 3, 3)[0, 1]
    np.testing.assert_allclose(shifted.record.platform[0, :2] - base.record.platform[0, :2], offset[:2], atol=1e-12)
    np.testing.assert_allclose(shifted.record.xi[0] - base.record.xi[0], np.tile(offset, (2, 1)), atol=1e-9)


@pytest.fixture(scope="module")
def free_transfer(design):
    """The relaxed team in scene_free, 25 s, never stopping early: the reference for the stop criteria."""
    return run_simulation(design, SimConfig(scene="free", gain="relaxed", duration=25.0, stop_when_settled=False))


def test_tracking_bound_stops_and_keeps_the_data(design):
    """The bound at half the largest |ξ_i − ξ_d,i| of a 2 s bar run: the run stops at the first recorded row whose
    error exceeds it, keeping every row before (identical to the unbounded run's)."""
    cfg = SimConfig(scene="bar", duration=2.0, stop_when_settled=False)
    ref = run_simulation(design, cfg).record
    err = np.linalg.norm(ref.xi - ref.xi_d, axis=-1).max(axis=1)
    bound = 0.5 * err.max()
    first = int(np.argmax(err > bound))
    res = run_simulation(design, dataclasses.replace(cfg, max_tracking_error=bound))
    assert res.stop_reason == "tracking_error" and res.failed and res.summary["failed"]
    assert len(res.record.t) == first > 0
    np.testing.assert_array_equal(res.record.xi, ref.xi[:first])
    assert res.summary["sim_time"] == res.record.t[-1]


def test_joint_limit_stops(design):
    """Arm 1, joint 2's range narrowed to home ± half its largest excursion in a 2 s bar run: the run stops at the
    first recorded row where the joint reaches that range."""
    plant = load_plant("bar")
    cfg = SimConfig(scene="bar", duration=2.0, stop_when_settled=False)
    ref = run_simulation(design, cfg).record
    home = plant.home_qpos[plant.arm_qpos[1]]
    excursion = np.abs(ref.q[:, plant.arm_qpos[1]] - home)
    half = 0.5 * excursion.max()
    first = int(np.argmax(excursion >= half))
    narrow = plant.joint_range.copy()
    narrow[1] = home + np.array([-half, half])
    res = run_simulation(design, cfg, plant=dataclasses.replace(plant, joint_range=narrow))
    assert res.stop_reason == "joint_limit" and res.failed
    assert len(res.record.t) == first > 0


@pytest.mark.parametrize(("tol", "speed"), [(0.05, 10.0), (0.1, 0.02)])
def test_settling_stops_at_the_first_row_at_the_goal_and_at_rest(design, free_transfer, tol, speed):
    """With stop_when_settled the run ends at the first recorded row (after t = 0) where every robot is within
    ``tol`` [m] of its goal and slower than ``speed`` [m/s], computed here from the run that never stops. The first
    case is decided by the distance alone; in the second the speed bound makes the team wait (checked)."""
    from sim.loop import _Run

    ref = free_transfer.record
    goal = _Run(design, SimConfig(scene="free"), load_plant("free")).goal
    near = np.linalg.norm(ref.xi - goal, axis=-1).max(axis=1) <= tol
    slow = np.linalg.norm(ref.xi_dot, axis=-1).max(axis=1) <= speed
    near[0] = False
    first = int(np.argmax(near & slow))
    assert (near & slow).any()
    if speed < 1.0:
        assert int(np.argmax(near)) < first  # the speed criterion matters here
    res = run_simulation(design, SimConfig(scene="free", gain="relaxed", duration=25.0, settle_tol=tol,
                                           settle_speed=speed))
    assert res.stop_reason == "settled" and not res.failed
    assert len(res.record.t) == first + 1  # the settled row is recorded, then the loop ends
    assert res.summary["sim_time"] == pytest.approx(ref.t[first], abs=1e-12)


def test_the_shared_plant_is_read_only():
    """load_plant's Plant is cached and shared by every run: writing into its arrays raises instead of silently
    changing the runs that follow."""
    plant = load_plant("bar")
    with pytest.raises(ValueError, match="read-only"):
        plant.joint_range[0, 0] = 0.0
    with pytest.raises(ValueError, match="read-only"):
        plant.layout.torque_limit[0, 0] = 0.0


def test_diverging_physics_stops_on_the_mujoco_warning(design, tmp_path, monkeypatch):
    """An undamped 1e12 N/m axial spring makes MuJoCo diverge at once; it warns and resets its data silently. The
    loop must stop on that warning (not on what the reset pose looks like), keeping what it recorded."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory
    plant = build_plant("bar")  # a private copy: load_plant's is cached and shared by the other tests
    m = plant.model
    joint = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "bar_axial")
    m.jnt_stiffness[joint] = 1e12
    m.dof_damping[m.jnt_dofadr[joint]] = 0.0
    res = run_simulation(design, SimConfig(scene="bar", duration=2.0, max_tracking_error=100.0), plant=plant)
    assert res.stop_reason == "mujoco_warning" and res.failed and res.summary["failed"]
    assert len(res.record.t) >= 1 and res.summary["sim_time"] < 0.1


def test_ramp_softens_the_start(design):
    cfg = SimConfig(scene="bar", gain="relaxed", duration=0.6, stop_when_settled=False)
    hard = run_simulation(design, cfg)
    soft = run_simulation(design, dataclasses.replace(cfg, ramp_time=0.5))
    assert soft.summary["peak_axial_force"] < hard.summary["peak_axial_force"]
    np.testing.assert_allclose(soft.record.u[0], 0.0, atol=1e-12)


def test_bad_config_and_design(design):
    with pytest.raises(ConfigError, match="unknown scenario 'plate'; built-in scenarios: paper_bar, paper_free"):
        run_simulation(design, SimConfig(scene="plate"))
    with pytest.raises(ConfigError, match="unknown gain 'optimal': this design holds relaxed, lqr"):
        run_simulation(design, SimConfig(gain="optimal"))
    with pytest.raises(ConfigError, match="SimConfig.seed must be an integer >= 0; received -1"):
        SimConfig(seed=-1)
    with pytest.raises(ConfigError, match="record_every"):
        SimConfig(record_every=0)
    with pytest.raises(ConfigError, match=r"SimConfig.duration must be a finite number > 0; received -1.0"):
        SimConfig(duration=-1.0)
    with pytest.raises(ConfigError, match=r"SimConfig.duration must be a finite number > 0; received True"):
        SimConfig(duration=True)
    with pytest.raises(ConfigError, match=r"SimConfig.ramp_time must be a finite number >= 0; received 'slow'"):
        SimConfig(ramp_time="slow")
    with pytest.raises(ConfigError, match=r"SimConfig.ramp_time must be a finite number >= 0; received -0.5"):
        SimConfig(ramp_time=-0.5)
    with pytest.raises(ConfigError, match=r"SimConfig.contacts must be True or False; received 'yes'"):
        SimConfig(contacts="yes")
    with pytest.raises(ConfigError, match="SimConfig.impedance must be an ImpedanceGains; received int"):
        SimConfig(impedance=3)
    assert SimConfig(ramp_time=0).ramp_time == 0  # 0: the ramp is off
    with pytest.raises(ConfigError, match="out of range; the design has 5"):
        run_simulation(design, SimConfig(ic=5))
    three = types.SimpleNamespace(**{f.name: getattr(design, f.name) for f in dataclasses.fields(design)})
    three.n_robots = 3
    with pytest.raises(ConfigError, match="for 3 robots; the scene has 2 arms"):
        run_simulation(three, SimConfig())


if __name__ == "__main__":  # print the golden values
    d = run_design(preset("fast")).to_design()
    cfg = SimConfig(scene="bar", duration=10.0, stop_when_settled=False)
    for g in ("relaxed", "lqr"):
        print(g, run_simulation(d, dataclasses.replace(cfg, gain=g)).summary["peak_axial_force"])


def test_checks_see_nan_and_mujoco_warnings(design):
    """The per-row checks: a NaN anywhere in the state, readings or commands, and a MuJoCo warning counter."""
    from sim.loop import _Run

    plant = load_plant("bar")
    run = _Run(design, SimConfig(scene="bar"), plant)
    layer = run.layer
    mid = plant.joint_range.mean(axis=1)
    inv_half = 2.0 / (plant.joint_range[:, 1] - plant.joint_range[:, 0])
    tmp = np.zeros(mid.size)
    layer.q[:] = plant.home_qpos[plant.pin_from_mj_q]
    assert run._check(layer, layer.q_arm, mid, inv_half, tmp, 1.0) == "duration"
    layer.out[3] = np.nan
    assert run._check(layer, layer.q_arm, mid, inv_half, tmp, 1.0) == "non_finite"
    layer.out[3] = 0.0
    run.data.warning[0].number = 1
    assert run._check(layer, layer.q_arm, mid, inv_half, tmp, 1.0) == "mujoco_warning"


def test_ctrl_c_ends_the_run_as_interrupted_with_its_data(design, monkeypatch):
    """A KeyboardInterrupt in the middle of the loop (here raised by mj_step at step 1234) ends the run as
    ``interrupted`` (abnormal), with every row up to it and consistent lengths."""
    import sim.loop as loop

    real_step, calls = mujoco.mj_step, {"n": 0}

    def step_then_interrupt(m, d):
        calls["n"] += 1
        if calls["n"] == 1234:
            raise KeyboardInterrupt
        real_step(m, d)

    monkeypatch.setattr(loop.mujoco, "mj_step", step_then_interrupt)
    res = run_simulation(design, SimConfig(scene="bar", duration=5.0))
    assert res.stop_reason == "interrupted" and res.failed
    r = res.record
    assert r.t[-1] == pytest.approx(1.23) and len(r.t) == 124
    assert res.poses.xpos.shape[0] == len(r.t) and np.isfinite(r.f_axial).all()
    assert res.summary["steps"] == 1233


def test_checks_run_every_10_ms_whatever_record_every_is(design):
    """With rows every 100 s, a 5 s run still checks (a tight tracking bound stops it at the same step as with rows
    every 10 ms) and ends on a row at 5 s, so that its summary's times are right."""
    cfg = SimConfig(scene="bar", gain="relaxed", duration=5.0, stop_when_settled=False)
    sparse = run_simulation(design, dataclasses.replace(cfg, record_every=100_000))
    assert sparse.record.t.tolist() == [0.0, 5.0] and sparse.summary["sim_time"] == 5.0
    assert sparse.summary["real_time_factor"] > 1.0
    tight = dataclasses.replace(cfg, max_tracking_error=0.004)
    a = run_simulation(design, tight)
    b = run_simulation(design, dataclasses.replace(tight, record_every=100_000))
    assert a.stop_reason == b.stop_reason == "tracking_error"
    assert a.summary["steps"] == b.summary["steps"]


def test_memory_follows_the_run_not_its_bound(tmp_path):
    """A run bounded at 1e5 s that settles after ~21 s holds 21 s of data: the process's peak RSS grows by less than
    100 MB during the run (measured 16 MB; the whole process, with Python, MuJoCo, Pinocchio, numba and the
    design, peaks at ≈ 340 MB with numba's kernels cached and ≈ 600 MB when it compiles them first). Before the
    chunked buffers the loop allocated for the bound: 19 GB within 40 s."""
    import subprocess
    import sys

    code = (
        "import resource\n"
        "from controller.config import preset\n"
        "from controller.pipeline import run_design\n"
        "from sim.loop import SimConfig, run_simulation\n"
        "d = run_design(preset('fast')).to_design()\n"
        "run_simulation(d, SimConfig(scene='free', gain='relaxed', duration=0.1))  # loads the scene, compiles\n"
        "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
        "r = run_simulation(d, SimConfig(scene='free', gain='relaxed', duration=1e5))\n"
        "after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
        "print(r.stop_reason, r.summary['sim_time'], before, after)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300)
    reason, sim_time, before_kb, after_kb = out.stdout.split()
    assert reason == "settled" and float(sim_time) < 40.0
    assert (int(after_kb) - int(before_kb)) / 1024 < 100.0, out.stdout
