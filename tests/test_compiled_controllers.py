"""The compiled baselines (:mod:`controller.compiled`, :mod:`controller.baselines.kernels`) against their Python
reference twins: the same run's record, every array and every summary value but the timings, bit for bit (two runs
on this machine: an exact comparison), on paper_bar, three_arm_plate and four_arm_box (six edges over four robots:
``rigidity_force``'s singular R̂ R̂ᵀ), ideal and under the robustness imperfections; the compiled stage's checks;
and a Python controller still runs unchanged beside them."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from controller.compiled import CompiledTeamController, ControlKernel, PythonTwin
from controller.registry import ControllerSpec, load_controller
from coopsim.errors import ConfigError
from coopsim.scenario import apply_overrides, load_scenario
from experiments.design import find_cached_design_dir, obtain_design
from sim.loop import load_plant, map_design_gains, run_simulation

COMPILED = ("lqr_force", "rigidity_force", "rigid", "leader_follower")
TIMINGS = ("wall_time", "real_time_factor", "controller_us_per_step")


@pytest.fixture(scope="module")
def teams():
    """scenario name → (scenario, design, the design's gains in the scene's frame, as the loop maps them)."""
    out = {}
    for name in ("paper_bar", "three_arm_plate", "four_arm_box"):
        scenario = load_scenario(name)
        cfg = scenario.design_config("fast")
        design = obtain_design(cfg, find_cached_design_dir(cfg))[0]
        out[name] = (scenario, design, map_design_gains(design, load_plant(scenario)))
    return out


def _both(teams, scene: str, name: str, duration: float, scenario=None, **params):
    base, design, gains = teams[scene]
    scenario = scenario or base
    entry = load_controller(name)
    runs = []
    for twin in (False, True):
        controller = entry.build(params, gains=gains)
        assert isinstance(controller, CompiledTeamController)
        runs.append(run_simulation(design, scenario, controller=PythonTwin(controller) if twin else controller,
                                   duration=duration, ic=1, stop_when_settled=False))
    return runs


def assert_same_run(a, b) -> None:
    assert a.stop_reason == b.stop_reason, (a.stop_message, b.stop_message)
    for f in dataclasses.fields(a.record):
        x, y = getattr(a.record, f.name), getattr(b.record, f.name)
        if isinstance(x, np.ndarray):
            assert x.shape == y.shape and np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), f.name
    for key, value in a.summary.items():
        if key not in TIMINGS:
            other = b.summary[key]
            same = value == other or (isinstance(value, float) and math.isnan(value) and math.isnan(other))
            assert same, (key, value, other)


@pytest.mark.parametrize("name", COMPILED)
@pytest.mark.parametrize("scene", ["paper_bar", "three_arm_plate"])
def test_each_compiled_baseline_runs_its_python_twins_record_bit_for_bit(teams, scene, name):
    compiled, twin = _both(teams, scene, name, 1.5)
    assert compiled.stop_reason == "duration"
    assert_same_run(compiled, twin)
    # the record moves: a comparison of two idle runs would prove nothing
    assert np.abs(compiled.record.u).max() > 1e-3


@pytest.mark.parametrize("name", ["lqr_force", "rigidity_force"])
def test_the_force_feedback_on_six_edges_of_four_robots_is_its_twins_too(teams, name):
    assert_same_run(*_both(teams, "four_arm_box", name, 0.6))


def test_the_world_frame_integral_and_a_slower_rate_are_their_twins_too(teams):
    assert_same_run(*_both(teams, "paper_bar", "lqr_force", 0.8, integral_frame="world", rate_hz=500.0))
    assert_same_run(*_both(teams, "three_arm_plate", "rigid", 0.8, rate_hz=0.0, compensate_weight=True))
    assert_same_run(*_both(teams, "three_arm_plate", "leader_follower", 0.8, leader=2, rate_hz=250.0))


def test_under_the_robustness_imperfections_the_compiled_baselines_are_their_twins(teams):
    """Sensor noise behind a low-pass, a payload error, a push, a lagging base (sweeps/robustness.toml's scenario):
    what the kernels read is the measured, filtered observation."""
    robust = load_scenario(str(__import__("pathlib").Path(__file__).parents[1] / "scenarios" / "robustness.toml"))
    robust = apply_overrides(robust, {"run.seed": 5})
    for name in ("lqr_force", "rigidity_force"):
        compiled, twin = _both(teams, "paper_bar", name, 1.0, scenario=robust)
        assert_same_run(compiled, twin)


class _NaNKernelController(CompiledTeamController):
    """A compiled controller whose kernel writes NaN after 0.1 s (the stage must stop the run)."""

    name, rate_hz = "nan_kernel", None

    def reset(self, team) -> None:
        self.n = team.n_robots

    def compute_input(self, obs):
        return np.zeros((self.n, 6))

    def compile_kernel(self) -> ControlKernel:
        import numba

        @numba.njit
        def kernel(t, obs, after):
            obs.u[:] = 0.0
            if t > after:
                obs.u[0, 0] = np.nan

        return ControlKernel(kernel, (0.1,), "nan")


class _BaseFollower(CompiledTeamController):
    """Every robot moves along x at 0.1 × the first base's x offset from its start [m/s]: a controller that reads
    the base pose (the built-in baselines do not)."""

    name, rate_hz = "base_follower", None

    def reset(self, team) -> None:
        self.n, self.start = team.n_robots, None

    def compute_input(self, obs):
        if self.start is None:
            self.start = float(obs.platform_pose[0])
        u = np.zeros((self.n, 6))
        u[:, 0] = 0.1 * (obs.platform_pose[0] - self.start)
        return u

    def compile_kernel(self) -> ControlKernel:
        import numba

        @numba.njit
        def kernel(t, obs, state):
            if state[0] == 0.0:
                state[0], state[1] = 1.0, obs.platform_pose[0]
            obs.u[:] = 0.0
            for i in range(obs.u.shape[0]):
                obs.u[i, 0] = 0.1 * (obs.platform_pose[0] - state[1])

        return ControlKernel(kernel, (np.zeros(2),), "base_follower")


def test_under_a_localisation_error_a_compiled_controller_reads_the_believed_bases_as_its_twin(teams):
    """With odometry noise the believed base pose is not the true one: the kernel and the Python twin both read the
    believed (the layer's q, v; sim.observation.select_base_state) — the same record, bit for bit; and the compiled
    baselines under it are their twins too."""
    scenario, design, _ = teams["paper_bar"]
    lost = apply_overrides(scenario, {"imperfections.localisation.noise_position": 0.002,
                                      "imperfections.localisation.calibration_offset": [0.01, -0.005, 0.01]})
    runs = [run_simulation(design, lost, controller=c, duration=0.5, stop_when_settled=False)
            for c in (_BaseFollower(), PythonTwin(_BaseFollower()))]
    assert_same_run(*runs)
    believed, true = runs[0].record.platform_believed, runs[0].record.platform
    assert np.abs(believed - true).max() > 1e-3  # the noise: the two readings differ
    assert np.abs(runs[0].record.u[:, 0, 0]).max() > 1e-5  # and the controller acted on the belief's noise
    for name in ("rigid", "lqr_force"):
        assert_same_run(*_both(teams, "paper_bar", name, 0.5, scenario=lost))


def test_a_kernel_that_writes_nan_stops_the_run_as_a_controller_error(teams):
    scenario, design, _ = teams["paper_bar"]
    result = run_simulation(design, scenario, controller=_NaNKernelController(), duration=0.3)
    assert result.stop_reason == "controller_error"
    assert "nan_kernel" in result.stop_message and "non-finite" in result.stop_message
    assert 0.1 <= result.summary["sim_time"] <= 0.11


class _NotNumba(_NaNKernelController):
    def compile_kernel(self) -> ControlKernel:
        return ControlKernel(lambda *a: None, (), "plain python")


def test_a_kernel_that_is_not_a_numba_function_is_refused_before_the_run(teams):
    scenario, design, _ = teams["paper_bar"]
    with pytest.raises(ConfigError, match="numba @njit"):
        run_simulation(design, scenario, controller=_NotNumba(), duration=0.1)


class _BadArgs(_NaNKernelController):
    def compile_kernel(self) -> ControlKernel:
        return ControlKernel(super().compile_kernel().function, ({"a dict": 1},), "bad args")


def test_a_kernel_whose_args_numba_cannot_take_is_refused_before_the_run(teams):
    scenario, design, _ = teams["paper_bar"]
    with pytest.raises(ConfigError, match=r"does not compile for \(t, obs, \*args\)"):
        run_simulation(design, scenario, controller=_BadArgs(), duration=0.1)
    with pytest.raises(ConfigError, match="args must be a tuple"):
        ControlKernel(print, [np.zeros(2)])
    with pytest.raises(ConfigError, match="PythonTwin: expected a CompiledTeamController"):
        PythonTwin(object())


def test_a_python_controller_still_plugs_in_unchanged(teams):
    """The seam for users: the example's Python controller (not compiled) runs through sim.stages.Control and is
    timed there, as before."""
    scenario, design, _ = teams["paper_bar"]
    result = run_simulation(design, scenario, controller=ControllerSpec("examples/my_controller.py:CentroidPD"),
                            duration=0.5)
    assert result.stop_reason == "duration"
    assert result.summary["controller_us_per_step"] > 0.0
    assert np.abs(result.record.u).max() > 0.0
