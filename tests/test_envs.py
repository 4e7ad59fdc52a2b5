"""coopsim.envs: the peers' own test suites (Gymnasium's check_env, PettingZoo's parallel_api_test and seed test) on
two scenarios, and ours: the same seed gives the same episode bit for bit, the termination reasons, clipping, the
errors at make, a policy as a team controller, and the designed gain stepped through the env at the physics rate
giving the testbed's own trajectory."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import coopsim.envs
from coopsim.envs import PolicyController, parallel_env
from coopsim.envs.gym_env import CoopsimEnv
from coopsim.errors import ConfigError, ShapeError
from coopsim.scenario import SCENARIOS, apply_overrides, load_scenario
from sim.loop import run_simulation

ROOT = Path(__file__).resolve().parents[1]
PEER_SCENARIOS = ("paper_bar", "three_arm_plate")


def _relaxed_policy(env: CoopsimEnv):
    """The designed relaxed gain as an env policy: a = −K (x − x_e) / scale (K in the scene's frame)."""
    K, x_e, scale = env.episode.gains["relaxed"], env.episode.team.x_e, env.episode.scale
    return lambda obs: (K @ (x_e - obs["x"].reshape(-1))).reshape(-1, 6) / scale


@pytest.mark.parametrize("name", PEER_SCENARIOS)
def test_gymnasiums_check_env_passes(name):
    env = gymnasium.make(coopsim.envs.ENV_IDS[name])
    check_env(env.unwrapped, skip_render_check=True)  # the frames: test_render_gives_frames_of_the_team
    flat = gymnasium.make(coopsim.envs.ENV_IDS[name], observation="flat")
    check_env(flat.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("name", PEER_SCENARIOS)
def test_pettingzoos_parallel_api_and_seed_tests_pass(name):
    parallel_api_test(parallel_env(name), num_cycles=100)
    parallel_seed_test(lambda: parallel_env(name), num_cycles=50)


def test_every_built_in_is_registered_in_camel_case():
    assert coopsim.envs.ENV_IDS["paper_bar"] == "coopsim/PaperBar-v0"
    assert coopsim.envs.ENV_IDS["ur5_panda_bar"] == "coopsim/Ur5PandaBar-v0"
    for name, id_ in coopsim.envs.ENV_IDS.items():
        assert gymnasium.spec(id_).kwargs == {"scenario": name}
    assert set(coopsim.envs.ENV_IDS) == set(SCENARIOS)
    assert gymnasium.spec("coopsim/Scenario-v0").entry_point == "coopsim.envs:make_scenario_env"


def test_the_module_id_form_needs_no_import_in_a_fresh_interpreter():
    """Gymnasium ≥ 1.0 imports the module named before ':' (it has no plugin entry points)."""
    code = ("import gymnasium, sys; env = gymnasium.make('coopsim.envs:coopsim/PaperBar-v0'); "
            "obs, _ = env.reset(seed=0); print(sorted(obs), 'coopsim.envs' in sys.modules)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split("]")[-1].strip() == "True" and "'x'" in done.stdout


def test_a_scenario_file_is_an_env_and_bad_input_fails_at_make(tmp_path):
    path = tmp_path / "short.toml"
    path.write_text('base = "paper_bar"\n[run]\nduration = 0.5\n')
    env = gymnasium.make("coopsim/Scenario-v0", scenario=str(path))
    env.reset(seed=0)
    assert env.unwrapped.scenario.run.duration == 0.5
    with pytest.raises(ConfigError, match="needs scenario="):
        gymnasium.make("coopsim/Scenario-v0")
    with pytest.raises(ConfigError, match="no_such"):
        gymnasium.make("coopsim/Scenario-v0", scenario="no_such.toml")
    with pytest.raises(ConfigError, match="unknown option.*control_rate.*valid options: control_hz"):
        gymnasium.make("coopsim/PaperBar-v0", control_rate=100.0)
    with pytest.raises(ConfigError, match="rate_hz 300 is not the physics rate 1000 Hz divided by a whole number"):
        gymnasium.make("coopsim/PaperBar-v0", control_hz=300.0)
    with pytest.raises(ConfigError, match="unknown run setting.*durations"):
        gymnasium.make("coopsim/PaperBar-v0", run={"durations": 3.0})


def _rollout(env, seed: int, steps: int, rng_seed: int = 7):
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(rng_seed)
    out = [(obs, 0.0, info["seed"])]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-0.3, 0.3, env.action_space.shape))
        out.append((obs, reward, info["f_edge"]))
    return out


def test_the_same_seed_gives_the_same_episode_bit_for_bit_and_the_seed_draws_the_imperfections():
    noisy = apply_overrides(load_scenario("paper_bar"), {"imperfections.sensor.noise_force": 0.5})
    env = CoopsimEnv(noisy, ic=0, observation="flat")
    a, b = _rollout(env, 11, 30), _rollout(env, 11, 30)
    for (obs_a, r_a, extra_a), (obs_b, r_b, extra_b) in zip(a, b, strict=True):
        np.testing.assert_array_equal(obs_a, obs_b)
        assert r_a == r_b
        np.testing.assert_array_equal(extra_a, extra_b)
    c = _rollout(env, 12, 30)  # the same initial condition (ic=0), another run seed: other sensor noise
    assert c[0][2] != a[0][2]
    assert not np.array_equal(c[-1][0], a[-1][0])


def test_truncated_at_the_duration_with_the_runs_summary_and_the_running_force_figures():
    env = CoopsimEnv("paper_bar", run={"duration": 0.1, "stop_when_settled": False})
    obs, info = env.reset(seed=0)
    forces, rest = [info["f_edge"]], np.linalg.norm(obs["x"][1, 3:6] - obs["x"][0, 3:6])
    rng = np.random.default_rng(5)
    for step in range(1, 11):
        obs, _, terminated, truncated, info = env.step(rng.uniform(-0.5, 0.5, (2, 6)))
        assert (terminated, truncated) == (False, step == 10)
        forces.append(info["f_edge"])
        np.testing.assert_array_equal(info["f_edge"], obs["f_edge"])
        assert info["f_edge_rms"] == pytest.approx(np.sqrt(np.mean(np.square(forces))), rel=1e-12)
        assert info["f_edge_peak"] == pytest.approx(np.abs(forces).max(), rel=1e-12)
        length = np.linalg.norm(obs["x"][1, 3:6] - obs["x"][0, 3:6])
        assert info["formation_error"] == pytest.approx(abs(length - rest), rel=1e-9, abs=1e-15)
    assert info["stop_reason"] == "duration" and info["t"] == pytest.approx(0.1, abs=1e-12)
    assert info["summary"]["stop_reason"] == "duration" and np.isfinite(info["summary"]["rms_axial_force"])
    with pytest.raises(ConfigError, match=r"step\(\) after the episode ended \(duration\): call reset\(\)"):
        env.step(np.zeros((2, 6)))


def test_a_nan_action_ends_the_episode_with_its_reason():
    env = CoopsimEnv("paper_bar")
    env.reset(seed=0)
    env.step(np.zeros((2, 6)))
    action = np.zeros((2, 6))
    action[1, 4] = np.nan
    _, reward, terminated, truncated, info = env.step(action)
    assert (terminated, truncated, reward) == (True, False, 0.0)
    assert info["stop_reason"] == "non_finite_action"
    assert "robot 1, entry 4: nan" in info["stop_message"] and "t = 0.010 s" in info["stop_message"]
    with pytest.raises(ShapeError, match=r"expected shape \(2, 6\)"):
        CoopsimEnv("paper_bar").step(np.zeros(5))


def test_an_abnormal_stop_terminates_with_the_loops_reason():
    env = CoopsimEnv("paper_bar", run={"max_tracking_error": 0.01})
    env.reset(seed=0)
    push = np.zeros((2, 6))
    push[:, 0] = 1.0  # ξ_d runs away at max_speed = 0.5 m/s: the grips lag > 1 cm within some 50 ms
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(push)
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["stop_reason"] == "tracking_error" and info["summary"]["failed"]


def test_clipped_actions_are_counted_and_applied_at_the_bound():
    env = CoopsimEnv("paper_bar", max_speed=0.2, max_force=5.0)
    env.reset(seed=0)
    action = np.zeros((2, 6))
    action[0, 0], action[1, 5], action[1, 1] = 3.0, -2.0, 0.5
    _, _, _, _, info = env.step(action)
    assert (info["clipped"], info["clipped_total"]) == (2, 2)
    u = env.episode.run.layer.u_in
    np.testing.assert_array_equal(u[0], [0.2, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(u[1], [0, 0.1, 0, 0, 0, -5.0])
    _, _, _, _, info = env.step(action)
    assert (info["clipped"], info["clipped_total"]) == (2, 4)


def test_the_relaxed_gain_stepped_at_the_physics_rate_gives_the_testbeds_own_trajectory():
    """The env's path (the controller seam, u written at each step's pause) against the compiled gain: the same
    grip-point trajectory to 1e-9 m and the same internal force to 1e-9 N (measured: 7e-14 m)."""
    for name in PEER_SCENARIOS:
        env = CoopsimEnv(name, control_hz=1000.0, max_speed=100.0, max_force=1e4, ic=1, randomise=False,
                         run={"record": True, "duration": 3.0})
        obs, _ = env.reset(seed=0)
        policy = _relaxed_policy(env)
        terminated = truncated = False
        while not (terminated or truncated):
            obs, _, terminated, truncated, info = env.step(policy(obs))
        assert info["stop_reason"] == "duration" and info["clipped_total"] == 0
        ours = env.episode.result
        theirs = run_simulation(env.design, env.scenario, gain="relaxed", ic=1, duration=3.0)
        assert ours.record.xi.shape == theirs.record.xi.shape
        np.testing.assert_allclose(ours.record.xi, theirs.record.xi, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours.record.xi_d, theirs.record.xi_d, rtol=0, atol=1e-9)
        np.testing.assert_allclose(ours.record.f_axial, theirs.record.f_axial, rtol=0, atol=1e-9)


def test_a_policy_is_a_team_controller_on_the_loop_and_reaches_the_goal():
    """PolicyController: the relaxed gain as a callable policy at 100 Hz, run by the testbed's own loop, reaches the
    goal (settled) and squeezes the bar as little as the compiled gain (within 20 %); an object with predict is
    called the SB3 way; a file's subclass is built by the registry."""
    env = CoopsimEnv("paper_bar", max_speed=5.0, max_force=100.0, ic=0, randomise=False)
    env.reset(seed=0)
    policy = _relaxed_policy(env)
    held = run_simulation(env.design, env.scenario, ic=0, duration=40.0,
                          controller=PolicyController(policy, max_speed=5.0, max_force=100.0))
    compiled = run_simulation(env.design, env.scenario, gain="relaxed", ic=0, duration=40.0)
    assert held.stop_reason == "settled" and held.controller == "policy"
    assert held.summary["rms_axial_force"] == pytest.approx(compiled.summary["rms_axial_force"], rel=0.2)

    class Model:
        def predict(self, obs, deterministic=True):
            assert deterministic
            return np.zeros(12), None

    run = run_simulation(env.design, env.scenario, duration=0.2, controller=PolicyController(Model()))
    assert run.stop_reason == "duration"
    run = run_simulation(env.design, env.scenario, duration=10.0, controller="examples/goal_policy.py:GoalPolicy")
    assert run.controller == "goal_policy" and max(run.summary["final_goal_error"]) < 0.5 * 3.7


def test_the_env_reaches_the_goal_and_is_rewarded_for_it():
    env = CoopsimEnv("paper_bar", max_speed=5.0, max_force=100.0)
    obs, info = env.reset(seed=3)
    policy = _relaxed_policy(env)
    start, total = info["goal_distance"], 0.0
    terminated = truncated = False
    while not (terminated or truncated):
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += reward
    assert terminated and info["stop_reason"] == "settled" and info["goal_distance"] < 0.01
    w = env.options.reward
    assert total > w.progress * (start - 0.01) * 0.8 + w.goal


def test_a_parallel_agent_hears_its_graph():
    full, local = parallel_env("three_arm_plate"), parallel_env("three_arm_plate", hearing="local")
    own, heard = 9 + 6 + 3 + 3, 9 + 3
    shared = 3 + 3 + 1
    edges = len(full.team_env.episode.team.edges)
    assert full.observation_space("robot_0").shape == (own + 2 * heard + edges + shared,)
    assert local.observation_space("robot_0").shape == (own + shared,)
    obs, _ = local.reset(seed=0)
    np.testing.assert_array_equal(obs["robot_2"][:9], local.team_env.episode.obs["x"][2])


def test_render_gives_frames_of_the_team():
    """In a fresh interpreter (MuJoCo chooses its OpenGL backend when imported; EGL headless)."""
    code = ("import json, numpy as np, gymnasium, coopsim.envs\n"
            "from gymnasium.utils.env_checker import check_env\n"
            "env = gymnasium.make('coopsim/PaperBar-v0', render_mode='rgb_array')\n"
            "check_env(env.unwrapped)\n"
            "env.reset(seed=0); frame = env.render()\n"
            "print(json.dumps([frame.shape, frame.dtype.str, float(frame.std())]))\n")
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=env,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    shape, dtype, spread = json.loads(done.stdout.strip().splitlines()[-1])
    assert shape == [360, 480, 3] and dtype == "|u1" and spread > 5.0


def test_the_learning_example_learns_a_little_and_its_policy_runs_on_the_loop(tmp_path, monkeypatch):
    """examples/learn_ars.py, one ARS iteration of two directions: its files, the return of W = 0 (which moves
    nothing) exactly 0, a W that changed, and that W run by the testbed as a --controller file (the full run's
    figures: docs/envs.md)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("learn_ars", ROOT / "examples" / "learn_ars.py")
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, "learn_ars", module)  # its rollouts are pickled to the pool by name
    spec.loader.exec_module(module)
    curve = module.main(["--iterations", "1", "--directions", "2", "--top", "2", "--workers", "1", "--out",
                         str(tmp_path)])
    assert curve[0][1] == pytest.approx(0.0, abs=1e-9) and len(curve) == 2
    assert {p.name for p in tmp_path.iterdir()} >= {"policy.npz", "curve.csv", "curve.png"}
    monkeypatch.setenv("COOPSIM_ARS_POLICY", str(tmp_path / "policy.npz"))
    env = CoopsimEnv("paper_bar")
    run = run_simulation(env.design, env.scenario, duration=2.0,
                         controller=f"{ROOT / 'examples' / 'learn_ars.py'}:LearnedLinearPolicy")
    assert run.controller == "ars_linear" and run.stop_reason == "duration"
    W = np.load(tmp_path / "policy.npz")["W"]
    assert W.shape == (6, module.N_FEATURES) and np.abs(W).max() > 0
