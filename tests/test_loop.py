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
from threadpoolctl import threadpool_limits

from controller.config import preset
from controller.linear import simulate_linear
from controller.pipeline import run_design
from coopsim.errors import ConfigError
from coopsim.scenario import ImpedanceGains, RunSettings, load_scenario
from sim.loop import load_plant, run_simulation
from sim.plant import build_plant

BAR = load_scenario("bar")
FREE = load_scenario("free")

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
    return {g: run_simulation(design, BAR, gain=g, duration=10.0, stop_when_settled=False) for g in ("relaxed", "lqr")}


@pytest.mark.parametrize("gain", ["relaxed", "lqr"])
def test_free_scene_follows_the_linear_model(design, gain):
    """Grip-point paths in scene_free within 2 cm of the linear closed loop (measured: 1.03 cm relaxed, at ~1.2 s while
    the formation turns, where the robots' tracking errors differ and the model's averaged coupling (1/N) Σ K(ξ_d − ξ)
    is not the physical per-robot K(ξ_d,i − ξ_i); 0.20 cm LQR)."""
    res = run_simulation(design, FREE, gain=gain, duration=8.0, stop_when_settled=False)
    K = design.gains[gain]
    lin = simulate_linear(design.A, design.B, K, design.x_e, design.x0[:1], 8.0, dt=0.01).positions()[0]
    r = res.record
    np.testing.assert_allclose(r.t, 0.01 * np.arange(len(r.t)), atol=1e-12)
    dev = np.linalg.norm(r.xi - lin[: len(r.t)], axis=-1)
    assert dev.max() < 0.02
    assert res.stop_reason == "duration" and not res.failed


def test_two_runs_are_bit_identical(design):
    a, b = (run_simulation(design, BAR, gain="relaxed", duration=0.5) for _ in range(2))
    for field in dataclasses.fields(a.record):
        assert np.array_equal(getattr(a.record, field.name), getattr(b.record, field.name), equal_nan=True), field.name
    assert np.array_equal(a.poses.xpos, b.poses.xpos)


def test_body_poses_are_those_of_the_recorded_state(design):
    """Each row's body poses (the .rrd's 3-D view) are the kinematics of that row's qpos, to 1e-12 m, the last row
    included (it is taken after the loop, not from a physics step)."""
    res = run_simulation(design, BAR, gain="lqr", duration=0.3)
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
    res = run_simulation(design, BAR, gain="relaxed", duration=40.0)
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
    base = run_simulation(design, FREE, duration=0.05)
    shifted = run_simulation(design, FREE, duration=0.05, ic=1)
    offset = design.x0[1].reshape(2, 3, 3)[0, 1] - design.x0[0].reshape(2, 3, 3)[0, 1]
    np.testing.assert_allclose(shifted.record.platform[0, :2] - base.record.platform[0, :2], offset[:2], atol=1e-12)
    np.testing.assert_allclose(shifted.record.xi[0] - base.record.xi[0], np.tile(offset, (2, 1)), atol=1e-9)


@pytest.fixture(scope="module")
def free_transfer(design):
    """The relaxed team in scene_free, 25 s, never stopping early: the reference for the stop criteria."""
    return run_simulation(design, FREE, gain="relaxed", duration=25.0, stop_when_settled=False)


def test_tracking_bound_stops_and_keeps_the_data(design):
    """The bound at half the largest |ξ_i − ξ_d,i| of a 2 s bar run: the run stops at the first recorded row whose
    error exceeds it, keeping every row before (identical to the unbounded run's)."""
    cfg = {"duration": 2.0, "stop_when_settled": False}
    ref = run_simulation(design, BAR, **cfg).record
    err = np.linalg.norm(ref.xi - ref.xi_d, axis=-1).max(axis=1)
    bound = 0.5 * err.max()
    first = int(np.argmax(err > bound))
    res = run_simulation(design, BAR, **cfg, max_tracking_error=bound)
    assert res.stop_reason == "tracking_error" and res.failed and res.summary["failed"]
    assert len(res.record.t) == first > 0
    np.testing.assert_array_equal(res.record.xi, ref.xi[:first])
    assert res.summary["sim_time"] == res.record.t[-1]


def test_joint_limit_stops(design):
    """Arm 1, joint 2's range narrowed to home ± half its largest excursion in a 2 s bar run: the run stops at the
    first recorded row where the joint reaches that range."""
    plant = load_plant("bar")
    cfg = {"duration": 2.0, "stop_when_settled": False}
    ref = run_simulation(design, BAR, **cfg).record
    home = plant.home_qpos[plant.arm_qpos[1]]
    excursion = np.abs(ref.q[:, plant.arm_qpos[1]] - home)
    half = 0.5 * excursion.max()
    first = int(np.argmax(excursion >= half))
    narrow = plant.joint_range.copy()
    narrow[1] = home + np.array([-half, half])
    res = run_simulation(design, BAR, **cfg, plant=dataclasses.replace(plant, joint_range=narrow))
    assert res.stop_reason == "joint_limit" and res.failed
    assert len(res.record.t) == first > 0


@pytest.mark.parametrize(("tol", "speed"), [(0.05, 10.0), (0.1, 0.02)])
def test_settling_stops_at_the_first_row_at_the_goal_and_at_rest(design, free_transfer, tol, speed):
    """With stop_when_settled the run ends at the first recorded row (after t = 0) where every robot is within
    ``tol`` [m] of its goal and slower than ``speed`` [m/s], computed here from the run that never stops. The first
    case is decided by the distance alone; in the second the speed bound makes the team wait (checked)."""
    ref = free_transfer.record
    goal = free_transfer.goal
    near = np.linalg.norm(ref.xi - goal, axis=-1).max(axis=1) <= tol
    slow = np.linalg.norm(ref.xi_dot, axis=-1).max(axis=1) <= speed
    near[0] = False
    first = int(np.argmax(near & slow))
    assert (near & slow).any()
    if speed < 1.0:
        assert int(np.argmax(near)) < first  # the speed criterion matters here
    res = run_simulation(design, FREE, gain="relaxed", duration=25.0, settle_tol=tol, settle_speed=speed)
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
        plant.layout.torque_limit[0] = 0.0


def test_diverging_physics_stops_on_the_mujoco_warning(design, tmp_path, monkeypatch):
    """An undamped 1e12 N/m axial spring makes MuJoCo diverge at once; it warns and resets its data silently. The
    loop must stop on that warning (not on what the reset pose looks like), keeping what it recorded."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory
    plant = build_plant("bar")  # a private copy: load_plant's is cached and shared by the other tests
    m = plant.model
    joint = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "bar_axial")
    m.jnt_stiffness[joint] = 1e12
    m.dof_damping[m.jnt_dofadr[joint]] = 0.0
    res = run_simulation(design, BAR, duration=2.0, max_tracking_error=100.0, plant=plant)
    assert res.stop_reason == "mujoco_warning" and res.failed and res.summary["failed"]
    assert len(res.record.t) >= 1 and res.summary["sim_time"] < 0.1


def test_ramp_softens_the_start(design):
    cfg = {"gain": "relaxed", "duration": 0.6, "stop_when_settled": False}
    hard = run_simulation(design, BAR, **cfg)
    soft = run_simulation(design, BAR, **cfg, ramp_time=0.5)
    assert soft.summary["peak_axial_force"] < hard.summary["peak_axial_force"]
    np.testing.assert_allclose(soft.record.u[0], 0.0, atol=1e-12)


def test_bad_config_and_design(design):
    with pytest.raises(ConfigError, match="unknown scenario 'plate'; built-in scenarios: paper_bar, paper_free"):
        load_scenario("plate")
    with pytest.raises(ConfigError, match="run_simulation: expected a coopsim.scenario.Scenario"):
        run_simulation(design, "bar")
    with pytest.raises(ConfigError, match="unknown gain 'optimal': this design holds relaxed, lqr"):
        run_simulation(design, BAR, gain="optimal")
    with pytest.raises(ConfigError, match="run.seed must be an integer >= 0; received -1"):
        RunSettings(seed=-1)
    with pytest.raises(ConfigError, match=r"run.record_every \[steps\] must be an integer >= 1; received 0"):
        RunSettings(record_every=0)
    with pytest.raises(ConfigError, match=r"run.duration must be a finite number > 0; received -1.0"):
        RunSettings(duration=-1.0)
    with pytest.raises(ConfigError, match=r"run.duration must be a finite number > 0; received True"):
        RunSettings(duration=True)
    with pytest.raises(ConfigError, match=r"run.ramp_time must be a finite number >= 0; received 'slow'"):
        RunSettings(ramp_time="slow")
    with pytest.raises(ConfigError, match=r"run.ramp_time must be a finite number >= 0; received -0.5"):
        RunSettings(ramp_time=-0.5)
    with pytest.raises(ConfigError, match=r"run.contacts must be true or false; received 'yes'"):
        RunSettings(contacts="yes")
    with pytest.raises(ConfigError, match="run.record must be true or false; received 1"):
        RunSettings(record=1)
    # a setting replaced for one run is validated like the scenario's own
    with pytest.raises(ConfigError, match=r"run.duration must be a finite number > 0; received -1"):
        run_simulation(design, BAR, duration=-1)
    with pytest.raises(ConfigError, match=r"impedance: expected an ImpedanceGains; received int"):
        dataclasses.replace(BAR, impedance=3)
    with pytest.raises(ConfigError, match=r"impedance.rot_stiffness must be a finite number >= 0; received -1"):
        ImpedanceGains(rot_stiffness=-1)
    assert RunSettings(ramp_time=0).ramp_time == 0  # 0: the ramp is off
    with pytest.raises(ConfigError, match="out of range; the design has 5"):
        run_simulation(design, BAR, ic=5)
    three = types.SimpleNamespace(**{f.name: getattr(design, f.name) for f in dataclasses.fields(design)})
    three.n_robots = 3
    with pytest.raises(ConfigError, match="for 3 robots; the scene has 2 arms"):
        run_simulation(three, BAR)


def test_unknown_run_settings_are_refused_with_the_valid_ones(design):
    """A misspelt keyword setting is not swallowed: ConfigError names it and lists every RunSettings field."""
    with pytest.raises(ConfigError, match=r"unknown run setting\(s\) \['durration'\]") as info:
        run_simulation(design, BAR, durration=1.0)
    for f in dataclasses.fields(RunSettings):
        assert f.name in str(info.value)
    with pytest.raises(ConfigError, match=r"\['scene', 'sim_gain'\]"):  # SimConfig's old fields are not settings
        run_simulation(design, BAR, scene="free", sim_gain="lqr")


def test_keyword_settings_replace_the_scenario_s_for_one_run(design):
    """``run_simulation(..., **settings)`` runs with the scenario's RunSettings and those fields replaced; the
    scenario itself is unchanged, and None keeps the scenario's value."""
    sc = dataclasses.replace(BAR, run=RunSettings(duration=0.05, record_every=5, seed=7))
    res = run_simulation(design, sc, duration=0.1, record_every=None)
    assert res.settings == RunSettings(duration=0.1, record_every=5, seed=7)
    assert res.scenario is sc and sc.run.duration == 0.05
    assert res.controller == "relaxed" and res.ic == 0
    np.testing.assert_allclose(res.record.t, 0.005 * np.arange(21), atol=1e-12)


if __name__ == "__main__":  # print the golden values
    d = run_design(preset("fast")).to_design()
    for g in ("relaxed", "lqr"):
        print(g, run_simulation(d, BAR, gain=g, duration=10.0, stop_when_settled=False).summary["peak_axial_force"])


def test_checks_see_nan_and_mujoco_warnings(design):
    """The checks (sim.stages.Monitor): a NaN anywhere in the state, readings or commands, and a MuJoCo warning
    counter; read on a running run's own data and layer, from a step hook at step 0 (the home pose)."""
    from sim.stages import Monitor

    seen = {}

    class Probe:
        def before_step(self, k, state):
            if k:
                return
            monitor = Monitor(state.data, state.plant, state.layer, BAR.run).bind()
            layer = state.layer
            layer.q[:] = state.plant.home_qpos[state.plant.pin_from_mj_q]
            seen["clean"] = monitor(0)
            saved = layer.out[3]
            layer.out[3] = np.nan
            seen["nan"] = monitor(0)
            layer.out[3] = saved
            state.data.warning[0].number = 1
            seen["warning"] = monitor(0)
            state.data.warning[0].number = 0
            seen["restored"] = monitor(0)

    res = run_simulation(design, BAR, duration=0.02, hooks=(Probe(),))
    assert seen == {"clean": None, "nan": "non_finite", "warning": "mujoco_warning", "restored": None}
    assert res.stop_reason == "duration"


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
    res = run_simulation(design, BAR, duration=5.0)
    assert res.stop_reason == "interrupted" and res.failed
    r = res.record
    assert r.t[-1] == pytest.approx(1.23) and len(r.t) == 124
    assert res.poses.xpos.shape[0] == len(r.t) and np.isfinite(r.f_axial).all()
    assert res.summary["steps"] == 1233


def test_checks_run_every_10_ms_whatever_record_every_is(design):
    """With rows every 100 s, a 5 s run still checks (a tight tracking bound stops it at the same step as with rows
    every 10 ms) and ends on a row at 5 s, so that its summary's times are right."""
    cfg = {"gain": "relaxed", "duration": 5.0, "stop_when_settled": False}
    sparse = run_simulation(design, BAR, **cfg, record_every=100_000)
    # (t = k·dt: one product, within a rounding of the literal on any CPU)
    np.testing.assert_allclose(sparse.record.t, [0.0, 5.0], rtol=0, atol=1e-12)
    assert sparse.summary["sim_time"] == pytest.approx(5.0, abs=1e-12)
    assert sparse.summary["real_time_factor"] > 1.0
    tight = {**cfg, "max_tracking_error": 0.004}
    a = run_simulation(design, BAR, **tight)
    b = run_simulation(design, BAR, **tight, record_every=100_000)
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
        "from coopsim.scenario import load_scenario\n"
        "from sim.loop import run_simulation\n"
        "d = run_design(preset('fast')).to_design()\n"
        "s = load_scenario('free')\n"
        "run_simulation(d, s, gain='relaxed', duration=0.1)  # loads the scene, compiles\n"
        "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
        "r = run_simulation(d, s, gain='relaxed', duration=1e5)\n"
        "after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
        "print(r.stop_reason, r.summary['sim_time'], before, after)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300)
    reason, sim_time, before_kb, after_kb = out.stdout.split()
    assert reason == "settled" and float(sim_time) < 40.0
    assert (int(after_kb) - int(before_kb)) / 1024 < 100.0, out.stdout


def _assert_same_records(a, b):
    for field in dataclasses.fields(a.record):
        assert np.array_equal(getattr(a.record, field.name), getattr(b.record, field.name), equal_nan=True), field.name
    assert a.summary["peak_axial_force"] == b.summary["peak_axial_force"]
    assert a.summary["steps"] == b.summary["steps"]


def test_the_per_step_history_does_not_depend_on_its_chunk_size(design, monkeypatch):
    """The impedance step's compiled tail writes the per-step edge values and the bar's spring force into chunks
    that the record stage renews at its checks (every 10 steps, kept to the rows written): with chunks of 37 or
    11 steps (54 and 182 chunks in 2 s) the record and the full-rate summary are those of the default 16384, bit for
    bit; a chunk too small to hold 10 steps is refused."""
    import sim.stages as stages

    cfg = {"gain": "relaxed", "duration": 2.0, "stop_when_settled": False}
    default = run_simulation(design, BAR, **cfg)
    for chunk in (37, 11):
        monkeypatch.setattr(stages, "HISTORY_CHUNK", chunk)
        _assert_same_records(default, run_simulation(design, BAR, **cfg))
    assert np.isfinite(default.record.f_axial).all() and default.summary["steps"] == 2000
    monkeypatch.setattr(stages, "HISTORY_CHUNK", 10)
    with pytest.raises(ConfigError, match="HISTORY_CHUNK"):
        run_simulation(design, BAR, **cfg)


def test_the_fused_step_equals_the_stage_by_stage_one(design, monkeypatch):
    """The loop's fast path — the platform law in the impedance step's compiled tail, the controller's Euler step
    of ξ_d deferred to the next step — gives the record of the stage-by-stage path (a platform piece that passes
    the command through, a step hook), bit for bit; a hook sees ξ_d already advanced after each physics step."""
    import sim.stages as stages

    cfg = {"gain": "relaxed", "duration": 1.0, "stop_when_settled": False}
    fast = run_simulation(design, BAR, **cfg)
    seen = []

    class Hook:
        def after_step(self, k, state):
            seen.append(state.layer.xi_d.copy())

    hooked = run_simulation(design, BAR, **cfg, hooks=(Hook(),))
    _assert_same_records(fast, hooked)
    # the hook after step k sees ξ_d of step k + 1, which the row at step k + 1 records (rows every 10 steps)
    seen = np.array(seen)
    np.testing.assert_array_equal(seen[9::10][: len(fast.record.t) - 1], fast.record.xi_d[1:])

    real_init = stages.Platform.__init__

    def with_a_pass_through_piece(self, *args, **kwargs):
        real_init(self, *args, **kwargs)
        self.calls = [lambda src, dst: dst.__setitem__(slice(None), src)]
        self.computed = np.zeros(3)
        self.fusable = False  # a platform piece acts: the law is the stage's own call

    monkeypatch.setattr(stages.Platform, "__init__", with_a_pass_through_piece)
    _assert_same_records(fast, run_simulation(design, BAR, **cfg))


@pytest.mark.parametrize("name", ["paper_bar", "paper_free", "panda_bar", "three_arm_plate", "four_arm_plate",
                                  "ur5_bar", "mixed_bar", "four_arm_box", "ur5_panda_bar", "two_base_bar",
                                  "four_base_box", "six_base_ring"])
def test_every_built_in_runs_the_same_bits_stage_by_stage(name):
    """The fast path (sim.fused_step.FusedStep: the state gather, the per-step history, the platform law and the
    deferred Euler step of ξ_d inside the impedance step's compiled calls) against every stage as its own call in
    the documented order: the same record and summary, bit for bit, for every built-in team (the LQR gain of its
    design from the cache; 0.3 s)."""
    from experiments.design import find_cached_design_dir, obtain_design
    from sim.fused_step import FusedStep

    scenario = load_scenario(name)
    config = scenario.design_config("fast")
    with threadpool_limits(1, user_api="blas"):
        design, _ = obtain_design(config, find_cached_design_dir(config))
    cfg = {"gain": "lqr", "ic": 1, "duration": 0.3, "stop_when_settled": False}
    fast = run_simulation(design, scenario, **cfg)
    stages = run_simulation(design, scenario, **cfg, fused_step=False)
    _assert_same_records(fast, stages)
    drop = ("wall_time", "real_time_factor", "controller_us_per_step")
    assert {k: v for k, v in fast.summary.items() if k not in drop} == \
        {k: v for k, v in stages.summary.items() if k not in drop}
    assert FusedStep().parts == () and "history" in FusedStep.choose(state=True, platform=True, after_hooks=()).parts
