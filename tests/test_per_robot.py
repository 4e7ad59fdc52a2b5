"""Per-robot control over the network (controller.per_robot, sim.networked_control): the compiled per-robot gain
against its readable reference, hold vs extrapolate, which path a run takes, and runs in MuJoCo — a perfect
network gives the compiled team gain's record within a stated tolerance, a lossy one is deterministic and acts.

The end-to-end tests run through ``run_simulation`` with the scenario's ``[network]`` table once the loop is wired
(``Scenario.network``); before that, through the loop with its Control stage replaced by NetworkedControl (the
same stage, built from the same arguments)."""

import dataclasses
import math

import numpy as np
import pytest

import sim.loop
import sim.networked_control
from controller.per_robot import (
    PerRobotGain,
    ReceivedMessages,
    RobotController,
    RobotObservation,
    TeamCopy,
    find_gain_uses,
)
from controller.pipeline import run_design
from controller.registry import BUILT_IN
from controller.team import LinearGainController, TeamController, TeamDescription, TeamObservation
from coopsim.errors import ConfigError
from coopsim.scenario import apply_overrides, load_scenario
from coopsim.scenario.network import NetworkSpec
from sim.network import resolve_network
from sim.networked_control import select_network
from sim.robot_gain import compute_robot_inputs, new_gain_arrays

SC = load_scenario("bar")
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
    return sim.loop.map_design_gains(design, sim.loop.load_plant(SC))["relaxed"]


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


def run_networked(design, network: dict, controller=None, scenario=SC, **settings):
    """A 5 s paper_bar run (never stopping early) of ``controller`` (None: the relaxed gain) through the network
    of ``network`` (a [network] table; {} with a per-robot controller: no table, a perfect network)."""
    settings = {"duration": 5.0, "stop_when_settled": False, **settings}
    sc = apply_overrides(scenario, {f"network.{k}": v for k, v in network.items()}) if network else scenario
    kind = {"gain": "relaxed"} if controller is None else {"controller": controller}
    return sim.loop.run_simulation(design, sc, **kind, **settings)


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
        received = ReceivedMessages(
            model.link_int[lk, 0], got, np.zeros((len(lk), 6)), data.belief_stamp[lk] * DT, age
        )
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
        obs,
        ReceivedMessages(model.link_int[lk, 0], got, np.zeros((len(lk), 6)), data.belief_stamp[lk] * DT, age),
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
    rigid = BUILT_IN[
        "rigid"
    ].build()  # a team controller: today's Control path unless the network is imperfect
    assert (
        select_network(rigid, None, 2, edges, DT) is None and select_network(rigid, on, 2, edges, DT) is None
    )
    assert select_network(rigid, dataclasses.replace(on, loss=0.1), 2, edges, DT).random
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


def test_a_perfect_network_gives_the_compiled_gains_record(design, compiled):
    """The per-robot gain over a perfect network (compile_perfect = false): the compiled team gain's u, ξ, ξ_d
    within PERFECT_TOL, and its internal force to 1e-9 relative."""
    run = run_networked(design, {"compile_perfect": False})
    assert run.stop_reason == "duration"
    assert _max_difference(run, compiled) <= PERFECT_TOL
    assert run.summary["rms_axial_force"] == pytest.approx(compiled.summary["rms_axial_force"], rel=1e-9)


def test_a_users_per_robot_controller_over_a_perfect_network(design, world_gain, compiled):
    """A RobotController (one copy per robot, the Python path: observation and messages per robot) computing the
    gain's u_i: the compiled team gain's record within PERFECT_TOL."""
    run = run_networked(design, {}, controller=ReferenceGain(world_gain))
    assert run.stop_reason == "duration"
    assert _max_difference(run, compiled) <= PERFECT_TOL


def test_a_per_robot_controller_that_raises_stops_the_run_naming_the_robot(design):
    run = run_networked(design, {}, controller=Failing())
    assert run.stop_reason == "controller_error"
    assert "'failing' (robot 1) raised RuntimeError" in run.stop_message


def test_a_lossy_delayed_network_is_deterministic_and_acts(design, compiled):
    """Delay 20 ms, jitter 5 ms, 20 % loss: the same seed gives the same bits; the run departs from the compiled
    gain's (by more than 1 mm somewhere) and ends normally; extrapolation keeps it closer than hold (measured on
    paper_bar: ξ within 0.55 mm vs 2.7 mm of the perfect run, delay 20 ms and 20 % loss, no jitter)."""
    table = {"delay": 0.02, "jitter": 0.005, "loss": 0.2}
    a = run_networked(design, table, seed=3)
    b = run_networked(design, table, seed=3)
    for f in ("u", "xi", "xi_d", "f_wrist"):
        np.testing.assert_array_equal(getattr(a.record, f), getattr(b.record, f))
    assert a.stop_reason == "duration"
    held = float(np.abs(a.record.xi - compiled.record.xi).max())
    assert held > 1e-3
    moved = run_networked(design, {**table, "belief": "extrapolate"}, seed=3)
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
    run_networked(design, {}, controller=Recording(), scenario=scenario, duration=0.01)
    seen = {robot: rest for robot, *rest in Recording.seen}
    assert sorted(seen) == [0, 1]
    for i in (0, 1):
        base = int(plant.arm_base[i])
        np.testing.assert_allclose(
            seen[i][0], plant.home_qpos[plant.platform_qpos[3 * base : 3 * base + 3]], atol=1e-12
        )
        assert seen[i][1].tolist() == [1 - i]
    assert not np.allclose(seen[0][0], seen[1][0])  # two bases, two poses


def test_a_gain_slower_than_the_physics_holds_its_input_between_updates(design, world_gain):
    """A linear gain at 100 Hz over a 1 ms network: its u changes only at the updates (every 10 steps), as a team
    controller's does, and the run ends normally."""
    gain = LinearGainController(world_gain, name="relaxed_100hz")
    gain.rate_hz = 100.0
    run = run_networked(design, {"delay": 0.001}, controller=gain, duration=0.5, record_every=1)
    assert run.stop_reason == "duration"
    u = run.record.u.reshape(len(run.record.u), -1)
    changes = np.flatnonzero(np.abs(np.diff(u, axis=0)).max(axis=1) > 0) + 1
    assert len(changes) > 10 and np.all(changes % 10 == 0)


def test_a_team_controller_over_a_network_runs_as_one_copy_per_robot(design):
    """``rigid`` (reads x and t only) as a TeamCopy per robot over a perfect network (compile_perfect = false): the
    record of rigid run as one team controller, bit for bit (each copy computes the team's u from the same x and
    integrates the same reference). ``leader_follower`` over a 20 ms network (the followers track the leader's
    received grip point) ends normally and departs from its team run by more than 0.1 mm (rigid would not: it
    reads x only at its first update, when every belief is the known start)."""
    team = sim.loop.run_simulation(design, SC, controller="rigid", duration=5.0, stop_when_settled=False)
    copies = run_networked(design, {"compile_perfect": False}, controller=BUILT_IN["rigid"].build())
    for f in ("u", "xi", "xi_d"):
        np.testing.assert_array_equal(getattr(copies.record, f), getattr(team.record, f))
    follow = sim.loop.run_simulation(
        design, SC, controller="leader_follower", duration=5.0, stop_when_settled=False
    )
    late = run_networked(design, {"delay": 0.02}, controller=BUILT_IN["leader_follower"].build())
    assert late.stop_reason == "duration" and _max_difference(late, follow) > 1e-4


def run_watched(monkeypatch, design, network: dict, controller, **settings):
    """:func:`run_networked`, and the run's NetworkedControl stage (its network's figures:
    ``summarize_network()``, what the run's ``summary["network"]`` holds)."""
    stages = []

    class Watched(sim.networked_control.NetworkedControl):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            stages.append(self)

    monkeypatch.setattr(sim.loop, "NetworkedControl", Watched)
    run = run_networked(design, network, controller=controller, **settings)
    (stage,) = stages
    return run, stage


def _assert_same_record(a, b) -> None:
    """Every array of two runs' records equal, bit for bit (NaN where both are NaN)."""
    for f in dataclasses.fields(a.record):
        va, vb = getattr(a.record, f.name), getattr(b.record, f.name)
        if isinstance(va, np.ndarray):
            np.testing.assert_array_equal(va, vb, err_msg=f"record.{f.name}")


@pytest.mark.parametrize("name", ["lqr_force", "rigidity_force"])
def test_a_force_feedback_controller_over_a_perfect_network_is_its_team_run_bit_for_bit(
    monkeypatch, design, name
):
    """The force baselines as one TeamCopy per robot over a perfect network (compile_perfect = false): each copy's
    belief of the team observation is the team's own — x and W_j as sent this step, f_int and f_edge from them
    through the same compiled arithmetic (sim.observation.fill_observation) — so the record is the team run's,
    bit for bit (tolerance 0: the same operations on the same numbers in the same order)."""
    team = sim.loop.run_simulation(design, SC, controller=name, duration=2.0, stop_when_settled=False)
    copies, stage = run_watched(monkeypatch, design, {"compile_perfect": False}, name, duration=2.0)
    assert team.stop_reason == copies.stop_reason == "duration"
    _assert_same_record(copies, team)
    net = stage.summarize_network()
    assert net["age_max"] == 0.0 and net["lost"] == 0 and net["sent"] == net["delivered"] == 2 * 2001
    assert "network" not in team.summary


@pytest.mark.parametrize("name", ["lqr_force", "rigidity_force"])
def test_a_force_feedback_controller_over_a_lossy_network_runs_and_is_deterministic(
    monkeypatch, design, name
):
    """Over 20 ms of delay, 2 ms of jitter and 20 % loss the force baselines' copies run to the end; the same seed
    gives the same bits, and the network acts (u departs from the perfect network's by more than 1e-6)."""
    lossy = {"delay": 0.02, "jitter": 0.002, "loss": 0.2}
    a, stage = run_watched(monkeypatch, design, lossy, name, duration=2.0)
    b = run_networked(design, lossy, controller=name, duration=2.0)
    assert a.stop_reason == "duration", a.stop_message
    _assert_same_record(a, b)
    perfect = run_networked(design, {"compile_perfect": False}, controller=name, duration=2.0)
    assert np.abs(a.record.u - perfect.record.u).max() > 1e-6
    net = stage.summarize_network()  # 2 links × 2001 sends at p = 0.2: 800 ± 4σ (4 √(n p (1 − p)) ≈ 72)
    assert abs(net["lost"] - 0.2 * net["sent"]) < 4 * math.sqrt(net["sent"] * 0.2 * 0.8)
    assert 0.02 <= net["age_mean"] <= net["age_max"] and net["age_max"] >= 0.022


def test_a_copy_that_reads_a_robot_it_does_not_hear_is_stopped_saying_why():
    """TeamCopy.compute_row refuses a non-finite row i: what a NaN in the belief (a robot not heard) gives."""

    class ReadsForces:
        name, rate_hz = "reads_forces", None

        def reset(self, team):
            pass

        def compute_input(self, obs):
            return np.tile(obs.f_int.sum(axis=0), (2, 2))

    copy_ = TeamCopy(ReadsForces())
    copy_.reset(TeamDescription.at_rest(np.zeros((2, 3)), np.zeros((2, 3)), [(0, 1)], np.eye(3), np.eye(3),
                                        np.eye(3), DT), 0)  # fmt: skip
    nan = np.full((2, 3), np.nan)
    obs = TeamObservation(0.0, np.zeros((2, 9)), np.zeros((2, 6)), nan, np.zeros(1), np.zeros(3), np.zeros(3))
    with pytest.raises(ConfigError, match="reads what robot i's belief lacks"):
        copy_.compute_row(obs)
    ok = TeamObservation(0.0, np.zeros((2, 9)), np.zeros((2, 6)), np.ones((2, 3)), np.zeros(1), np.zeros(3),
                         np.zeros(3))  # fmt: skip
    np.testing.assert_array_equal(copy_.compute_row(ok), np.full(6, 2.0))


class Recorder(TeamController):
    """A team controller that holds still (u = 0, so the physics does not depend on what it sees) and keeps every
    observation it is given."""

    name, rate_hz = "recorder", None
    made: list = []

    def reset(self, team):
        self.n, self.seen = team.n_robots, []
        Recorder.made.append(self)

    def compute_input(self, obs):
        self.seen.append([np.array(a) for a in (obs.x, obs.wrench, obs.f_int, obs.f_edge, obs.platform_pose)])
        return np.zeros((self.n, 6))


def test_a_copy_sees_its_own_rows_fresh_and_the_others_as_sent_d_steps_before(monkeypatch, design):
    """Robot i's copy over a 3-step delay (hold): its own x and wrench rows are the team's at step k, every other
    robot's are the team's at k − 3 (bit for bit: the same numbers sent), its f_int sums to zero (eq. 6's mean
    taken off) and its f_edge is ½ (f_int,j − f_int,i)·e over its believed ξ (to 1e-12 N); its base pose is the
    team's. Over a perfect network every field is the team's observation, bit for bit."""
    d = 3
    Recorder.made = []
    sim.loop.run_simulation(design, SC, controller=Recorder(), duration=0.05, stop_when_settled=False)
    team = Recorder.made[-1].seen
    _, stage = run_watched(monkeypatch, design, {"delay": d * DT}, Recorder(), duration=0.05)
    assert len(team) == 51 and not np.array_equal(team[10][1], team[40][1])  # the wrenches change
    for i, robot in enumerate(stage.robots):
        seen = robot.inner.seen
        for k in range(d, len(team)):
            x, wrench, f_int, f_edge, pose = seen[k]
            np.testing.assert_array_equal(x[i], team[k][0][i])
            np.testing.assert_array_equal(wrench[i], team[k][1][i])
            j = 1 - i
            np.testing.assert_array_equal(x[j], team[k - d][0][j])
            np.testing.assert_array_equal(wrench[j], team[k - d][1][j])
            np.testing.assert_allclose(f_int.sum(axis=0), 0.0, atol=1e-12)
            e = x[1, 3:6] - x[0, 3:6]
            assert abs(f_edge[0] - 0.5 * (f_int[1] - f_int[0]) @ e / np.linalg.norm(e)) < 1e-12
            np.testing.assert_array_equal(pose, team[k][4])
    Recorder.made = []
    _, stage = run_watched(monkeypatch, design, {"compile_perfect": False}, Recorder(), duration=0.05)
    for robot in stage.robots:
        for k, fields in enumerate(robot.inner.seen):
            for got, want in zip(fields, team[k], strict=True):
                np.testing.assert_array_equal(got, want)


def test_a_force_baseline_that_does_not_hear_everyone_is_stopped_saying_what_its_belief_lacks():
    """four_base_box over a ring (each robot hears two of three; 1 ms delay): robot 0 does not hear robot 2, so its
    copy's belief has a NaN row (and eq. 6's mean needs every wrench): its first update stops the run, naming it."""
    scenario = load_scenario("four_base_box")
    design4 = run_design(scenario.design_config("fast")).to_design()
    ring = [[0, 1], [1, 2], [2, 3], [3, 0]]
    run = run_networked(
        design4, {"graph": ring, "delay": 0.001}, controller="lqr_force", scenario=scenario, duration=0.1
    )
    assert run.stop_reason == "controller_error"
    assert "(robot 0)" in run.stop_message and "reads what robot i's belief lacks" in run.stop_message
