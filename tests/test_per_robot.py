"""Per-robot control over the network (controller.per_robot, sim.networked_control): the compiled per-robot gain
against its readable reference, hold vs extrapolate, which path a run takes, and runs in MuJoCo — a perfect
network gives the compiled team gain's record within a stated tolerance, a lossy one is deterministic and acts.

The end-to-end tests run through ``run_simulation`` with the scenario's ``[network]`` table once the loop is wired
(``Scenario.network``); before that, through the loop with its Control stage replaced by NetworkedControl (the
same stage, built from the same arguments)."""

import dataclasses

import mujoco
import numpy as np
import pytest

import sim.loop
from controller.per_robot import (
    PerRobotGain,
    ReceivedMessages,
    RobotController,
    RobotObservation,
    find_gain_uses,
)
from controller.pipeline import run_design
from controller.registry import BUILT_IN
from controller.team import LinearGainController, TeamDescription
from coopsim.errors import ConfigError
from coopsim.scenario import Scenario, apply_overrides, load_scenario
from coopsim.scenario.network import NetworkSpec
from sim.frame_map import fit_frame_map
from sim.network import resolve_network
from sim.networked_control import select_network
from sim.robot_gain import compute_robot_inputs, new_gain_arrays

SC = load_scenario("bar")
WIRED = "network" in {f.name for f in dataclasses.fields(Scenario)}
DT = 1e-3
#: |per-robot − compiled| over a 5 s run with a perfect network: the same u up to the summation order (measured
#: 6.7e-14 in u, 1.0e-13 m in ξ_d on paper_bar); 1e-9 leaves room for the growth of rounding differences
PERFECT_TOL = 1e-9


@pytest.fixture(scope="module")
def design():
    return run_design(SC.design_config("fast")).to_design()


@pytest.fixture(scope="module")
def world_gain(design):
    """K_relaxed in the scene's frame, as the loop maps it (sim.loop._Run)."""
    plant = sim.loop.load_plant(SC)
    m = plant.model
    d = mujoco.MjData(m)
    d.qpos[:] = plant.home_qpos
    mujoco.mj_forward(m, d)
    fmap = fit_frame_map(np.asarray(design.x0)[0], d.site_xpos[plant.ee_site_ids].copy())
    return fmap.gain_to_sim(np.asarray(design.gains["relaxed"], float))


class ReferenceGain(RobotController):
    """A user's per-robot controller: the readable PerRobotGain (so it takes the Python per-robot path)."""

    name = "reference_gain"

    def __init__(self, K) -> None:
        self.inner = PerRobotGain(K)

    def reset(self, team, robot):
        self.inner.reset(team, robot)

    def compute_input(self, obs, received):
        return self.inner.compute_input(obs, received)


class Failing(RobotController):
    name = "failing"

    def reset(self, team, robot):
        self.robot = robot

    def compute_input(self, obs, received):
        if obs.robot == 1 and obs.t > 0.05:
            raise RuntimeError("robot 1 gave up")
        return np.zeros(6)


_BUILD_CONTROLLER = sim.loop._Run._build_controller  # the loop's own, before any test patches it


class _Carrier:
    """A team controller standing for what the stage runs (only before the loop's wiring)."""

    def __init__(self, inner) -> None:
        self.inner, self.name, self.rate_hz = inner, inner.name, inner.rate_hz

    def reset(self, team):
        self.team = team

    def compute_input(self, obs):
        raise AssertionError("never called: NetworkedControl runs the robots")


def run_networked(design, network: dict, monkeypatch, controller=None, scenario=SC, **settings):
    """A 5 s paper_bar run (never stopping early) of ``controller`` (None: the relaxed gain) through the network
    of ``network`` (a [network] table; {} with a per-robot controller: no table, a perfect network)."""
    settings = {"duration": 5.0, "stop_when_settled": False, **settings}
    sc = (
        apply_overrides(scenario, {f"network.{k}": v for k, v in network.items()})
        if WIRED and network
        else scenario
    )
    if WIRED:
        kind = {"gain": "relaxed"} if controller is None else {"controller": controller}
        return sim.loop.run_simulation(design, sc, **kind, **settings)
    from sim.networked_control import NetworkedControl

    spec = NetworkSpec.from_table(network) if network else None

    def control(carrier, data, plant, layer, measured, edges, period, dt):
        inner = carrier.inner
        if isinstance(inner, LinearGainController):
            inner.reset(carrier.team)
        model = select_network(inner, spec, plant.n_robots, edges, dt)
        rng = np.random.default_rng(settings.get("seed", 0))
        return NetworkedControl(
            inner, data, plant, layer, measured, edges, period, dt, model, rng, carrier.team
        )

    build = _BUILD_CONTROLLER
    monkeypatch.setattr(sim.loop, "Control", control)
    monkeypatch.setattr(
        sim.loop._Run,
        "_build_controller",
        staticmethod(
            lambda d, choice, fmap: _Carrier(build(d, "relaxed", fmap) if controller is None else controller)
        ),
    )
    return sim.loop.run_simulation(design, sc, controller=BUILT_IN["rigid"].build(), **settings)


# --- the compiled gain against its reference ------------------------------------------------------------------
def _random_case(seed: int, n: int = 4, extrapolate: bool = False):
    """A sparse K (30 % of the off-diagonal blocks zero), random beliefs with random send steps, a random own state;
    the compiled inputs at step 60."""
    rng = np.random.default_rng(seed)
    K = rng.normal(size=(6 * n, 9 * n))
    off = np.kron(rng.random((n, n)) < 0.3, np.ones((6, 9), bool)) & ~np.kron(
        np.eye(n, dtype=bool), np.ones((6, 9), bool)
    )
    K[off] = 0.0
    x_e, x, u = rng.normal(size=9 * n), rng.normal(size=(n, 9)), np.zeros((n, 6))
    spec = NetworkSpec(enabled=True, belief="extrapolate" if extrapolate else "hold")
    model = resolve_network(spec, n, np.zeros((0, 2), int), DT)
    data = model.create_data(rng, (x[:, :3], x[:, 3:6], x[:, 6:]))
    data.belief_x[:], data.belief_stamp[:] = (
        rng.normal(size=(model.n_links, 9)),
        rng.integers(0, 50, model.n_links),
    )
    gain = new_gain_arrays(find_gain_uses(K), model.link_int, K, x_e, u, DT, extrapolate)
    compute_robot_inputs(60, data.arrays, gain)
    return K, x_e, model, data, x, u


@pytest.mark.parametrize("extrapolate", [False, True])
def test_the_compiled_per_robot_gain_matches_its_reference(extrapolate):
    """u_i of compute_robot_inputs = PerRobotGain.compute_input on the same beliefs, to 1e-12 relative (a sparse K:
    the zero blocks' robots are not read)."""
    n, k = 4, 60
    K, x_e, model, data, x, u = _random_case(1, n, extrapolate)
    team = TeamDescription.at_rest(
        np.zeros((n, 3)), x_e.reshape(n, 3, 3)[:, 1], [(0, 1)], np.eye(3), np.eye(3), np.eye(3), DT
    )
    for i in range(n):
        gain = PerRobotGain(K, x_e=x_e)
        gain.reset(team, i)
        lk = np.flatnonzero(model.link_int[:, 1] == i)
        age = (k - data.belief_stamp[lk]) * DT
        got = data.belief_x[lk].copy()
        if extrapolate:
            got[:, :6] += age[:, None] * np.tile(got[:, 6:], 2)
        obs = RobotObservation(k * DT, i, x[i], np.zeros(6), np.zeros(3), np.zeros(3))
        received = ReceivedMessages(model.link_int[lk, 0], got, data.belief_stamp[lk] * DT, age)
        ref = gain.compute_input(obs, received)
        np.testing.assert_allclose(u[i], ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())


def test_the_reference_fails_on_a_wrong_belief():
    """The comparison above can fail: a belief one send step older changes robot 0's extrapolated input."""
    n, k = 4, 60
    K, x_e, model, data, x, u = _random_case(1, n, True)
    team = TeamDescription.at_rest(
        np.zeros((n, 3)), x_e.reshape(n, 3, 3)[:, 1], [(0, 1)], np.eye(3), np.eye(3), np.eye(3), DT
    )
    gain = PerRobotGain(K, x_e=x_e)
    gain.reset(team, 0)
    lk = np.flatnonzero(model.link_int[:, 1] == 0)
    age = (k - data.belief_stamp[lk] + 1) * DT
    got = data.belief_x[lk].copy()
    got[:, :6] += age[:, None] * np.tile(got[:, 6:], 2)
    obs = RobotObservation(k * DT, 0, x[0], np.zeros(6), np.zeros(3), np.zeros(3))
    ref = gain.compute_input(
        obs, ReceivedMessages(model.link_int[lk, 0], got, data.belief_stamp[lk] * DT, age)
    )
    assert np.abs(u[0] - ref).max() > 1e-6


def _moving_sender(belief: str, steps: int = 400):
    """Robot 1 moves at a constant velocity v; robot 0 reads its belief of robot 1's ξ and ξ_d back through a gain
    that copies them into u_0 (K_01 = −I on those entries, x_e = 0); delay 20 ms, 30 % loss."""
    v = np.array([0.3, -0.2, 0.1])
    K = np.zeros((12, 18))
    K[np.arange(3), 9 + 3 + np.arange(3)] = -1.0  # u_0[0:3] = x̂_1's ξ
    K[3 + np.arange(3), 9 + np.arange(3)] = -1.0  # u_0[3:6] = x̂_1's ξ_d
    K[6, 0] = 1.0  # robot 1 uses robot 0 (a robot hearing no one is refused)
    spec = NetworkSpec(enabled=True, delay=0.02, loss=0.3, belief=belief)
    model = resolve_network(spec, 2, np.array([[0, 1]]), DT, find_gain_uses(K))
    x, u, out = np.zeros((2, 9)), np.zeros((2, 6)), []
    data = model.create_data(np.random.default_rng(5), (x[:, :3], x[:, 3:6], x[:, 6:]))
    gain = new_gain_arrays(find_gain_uses(K), model.link_int, K, np.zeros(18), u, DT, model.extrapolate)
    step = data.bind()
    for k in range(steps):
        x[1, 3:6] = np.array([1.0, 2.0, 0.5]) + v * k * DT
        x[1, 0:3] = x[1, 3:6] - 0.01
        x[1, 6:9] = v
        step(k)
        compute_robot_inputs(k, data.arrays, gain)
        out.append((u[0].copy(), x[1].copy(), int(data.belief_stamp[model.link_int[:, 1] == 0][0])))
    return out, v


def test_hold_keeps_the_last_received_state_exactly():
    """Under ``hold`` robot 0 uses exactly the state robot 1 sent at the belief's send step (bit for bit), so its
    error is v × age, growing while packets are lost."""
    out, v = _moving_sender("hold")
    for k, (u, _, stamp) in enumerate(out):
        sent = np.array([1.0, 2.0, 0.5]) + v * stamp * DT
        np.testing.assert_array_equal(u[:3], sent)
        np.testing.assert_array_equal(u[3:], sent - 0.01)
        assert k - stamp >= 20 or k < 20


def test_extrapolation_removes_the_belief_error_of_a_constant_velocity_sender():
    """Under ``extrapolate`` the belief of a sender at constant velocity is its state now (to 1e-12 m; ξ and ξ_d
    advanced by ξ̇ × age), where ``hold`` is v × age off (≥ 20 ms × |v| = 7.5 mm after the start)."""
    held, v = _moving_sender("hold")
    moved, _ = _moving_sender("extrapolate")
    err_hold = max(np.abs(u[:3] - x[3:6]).max() for u, x, _ in held[25:])
    err_extra = max(max(np.abs(u[:3] - x[3:6]).max(), np.abs(u[3:] - x[0:3]).max()) for u, x, _ in moved[25:])
    assert err_hold >= 0.02 * np.abs(v).max() - 1e-12
    assert err_extra <= 1e-12


# --- which path a run takes -----------------------------------------------------------------------------------
def test_which_path_a_run_takes():
    K = np.ones((12, 18))
    gain, edges = LinearGainController(K), np.array([[0, 1]])
    on = NetworkSpec(enabled=True)
    assert select_network(gain, None, 2, edges, DT) is None  # no network: today's compiled path
    assert select_network(gain, on, 2, edges, DT) is None  # a perfect network: the same (the same bits)
    assert select_network(gain, dataclasses.replace(on, compile_perfect=False), 2, edges, DT) is not None
    assert select_network(gain, dataclasses.replace(on, delay=0.001), 2, edges, DT).capacity == 2
    assert select_network(gain, dataclasses.replace(on, rate=500.0), 2, edges, DT).period == 2
    robots = select_network(
        ReferenceGain(K), None, 2, edges, DT
    )  # per robot: always a network (a perfect one)
    assert robots is not None and robots.capacity == 1 and not robots.random
    assert select_network(BUILT_IN["rigid"].build(), None, 2, edges, DT) is None
    with pytest.raises(ConfigError, match="network: controller 'rigid' is a team controller"):
        select_network(BUILT_IN["rigid"].build(), on, 2, edges, DT)
    with pytest.raises(
        ConfigError, match=r"network\.graph = 'local' leaves"
    ):  # checked on the compiled path too
        select_network(gain, dataclasses.replace(on, graph="local"), 2, edges, DT)


# --- in MuJoCo ------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def compiled(design):
    return sim.loop.run_simulation(design, SC, gain="relaxed", duration=5.0, stop_when_settled=False)


def _max_difference(a, b) -> float:
    return max(float(np.abs(getattr(a.record, f) - getattr(b.record, f)).max()) for f in ("u", "xi", "xi_d"))


def test_a_perfect_network_gives_the_compiled_gains_record(design, compiled, monkeypatch):
    """The per-robot gain over a perfect network (compile_perfect = false): the compiled team gain's u, ξ, ξ_d
    within PERFECT_TOL, and its internal force to 1e-9 relative."""
    run = run_networked(design, {"compile_perfect": False}, monkeypatch)
    assert run.stop_reason == "duration"
    assert _max_difference(run, compiled) <= PERFECT_TOL
    assert run.summary["rms_axial_force"] == pytest.approx(compiled.summary["rms_axial_force"], rel=1e-9)


def test_a_users_per_robot_controller_over_a_perfect_network(design, world_gain, compiled, monkeypatch):
    """A RobotController (one copy per robot, the Python path: observation and messages per robot) computing the
    gain's u_i: the compiled team gain's record within PERFECT_TOL."""
    run = run_networked(design, {}, monkeypatch, controller=ReferenceGain(world_gain))
    assert run.stop_reason == "duration"
    assert _max_difference(run, compiled) <= PERFECT_TOL


def test_a_per_robot_controller_that_raises_stops_the_run_naming_the_robot(design, monkeypatch):
    run = run_networked(design, {}, monkeypatch, controller=Failing())
    assert run.stop_reason == "controller_error"
    assert "'failing' (robot 1) raised RuntimeError" in run.stop_message


def test_a_lossy_delayed_network_is_deterministic_and_acts(design, compiled, monkeypatch):
    """Delay 20 ms, jitter 5 ms, 20 % loss: the same seed gives the same bits; the run departs from the compiled
    gain's (by more than 1 mm somewhere) and ends normally; extrapolation keeps it closer than hold (measured on
    paper_bar: ξ within 0.55 mm vs 2.7 mm of the perfect run, delay 20 ms and 20 % loss, no jitter)."""
    table = {"delay": 0.02, "jitter": 0.005, "loss": 0.2}
    a = run_networked(design, table, monkeypatch, seed=3)
    b = run_networked(design, table, monkeypatch, seed=3)
    for f in ("u", "xi", "xi_d", "f_wrist"):
        np.testing.assert_array_equal(getattr(a.record, f), getattr(b.record, f))
    assert a.stop_reason == "duration"
    held = float(np.abs(a.record.xi - compiled.record.xi).max())
    assert held > 1e-3
    moved = run_networked(design, {**table, "belief": "extrapolate"}, monkeypatch, seed=3)
    assert float(np.abs(moved.record.xi - compiled.record.xi).max()) < 0.5 * held


class Recording(RobotController):
    """Holds still (u = 0) and notes what each robot saw at its first update (a class-level list: the loop copies
    the instance once per robot)."""

    name, seen = "recording", []

    def reset(self, team, robot):
        self.robot, self.first = robot, True

    def compute_input(self, obs, received):
        if self.first:
            Recording.seen.append(
                (obs.robot, obs.platform_pose.copy(), received.senders.copy(), received.x.copy())
            )
            self.first = False
        return np.zeros(6)


def test_each_robot_sees_its_own_base_and_the_others_states(monkeypatch):
    """On two_base_bar (one arm per base) robot i's observation holds base i's pose, and it hears the other robot
    with its state at the start (the known configuration)."""
    scenario = load_scenario("two_base_bar")
    design = run_design(scenario.design_config("fast")).to_design()
    plant = sim.loop.load_plant(scenario)
    monkeypatch.setattr(Recording, "seen", [])
    run_networked(design, {}, monkeypatch, controller=Recording(), scenario=scenario, duration=0.01)
    seen = {robot: rest for robot, *rest in Recording.seen}
    assert sorted(seen) == [0, 1]
    for i in (0, 1):
        base = int(plant.arm_base[i])
        np.testing.assert_allclose(
            seen[i][0], plant.home_qpos[plant.platform_qpos[3 * base : 3 * base + 3]], atol=1e-12
        )
        assert seen[i][1].tolist() == [1 - i]
    assert not np.allclose(seen[0][0], seen[1][0])  # two bases, two poses


def test_a_gain_slower_than_the_physics_holds_its_input_between_updates(design, world_gain, monkeypatch):
    """A linear gain at 100 Hz over a 1 ms network: its u changes only at the updates (every 10 steps), as a team
    controller's does, and the run ends normally."""
    gain = LinearGainController(world_gain, name="relaxed_100hz")
    gain.rate_hz = 100.0
    run = run_networked(design, {"delay": 0.001}, monkeypatch, controller=gain, duration=0.5, record_every=1)
    assert run.stop_reason == "duration"
    u = run.record.u.reshape(len(run.record.u), -1)
    changes = np.flatnonzero(np.abs(np.diff(u, axis=0)).max(axis=1) > 0) + 1
    assert len(changes) > 10 and np.all(changes % 10 == 0)
