"""controller.mpc: its plan on the paper's linear model keeps the constraints, and with none and a fine step its first
input approaches the relaxed design's; the squeeze relief: the offset it removes is one the paper's model cannot see
(an equilibrium that the plan alone leaves), and with it the MPC squeezes an elastic bar no more than the relaxed
gain does; bad parameters are refused naming the field."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controller.config import preset
from controller.limits import Limits
from controller.linear_team import simulate_team_controller
from controller.model import build_team_model
from controller.mpc import WRONG_WAY, MpcController, MpcParams, compute_squeeze_offset, velocity_columns
from controller.pipeline import run_design
from controller.team import LinearGainController, TeamDescription, TeamObservation
from coopsim.errors import ConfigError

LIMITS = Limits(base_velocity=(0.3, 0.3, 0.5), base_acceleration=(1.0, 1.0, 2.0), grip_speed=0.5)
BAR_KG = 2.0  # paper_bar's bar: a team carrying it gets the squeeze relief


@pytest.fixture(scope="module")
def design():
    return run_design(preset("fast")).to_design()


def _team(design, limits=None, duration=None, object_mass: float = 0.0) -> TeamDescription:
    """The design's team; ``object_mass`` [kg] > 0: carrying an object (the squeeze relief acts)."""
    n = design.n_robots
    x0, x_e = np.asarray(design.x0)[0], np.asarray(design.x_e)
    team = TeamDescription.at_rest(x0.reshape(n, 3, 3)[:, 1], x_e.reshape(n, 3, 3)[:, 1], design.edges,
                                   design.imp_M, design.imp_D, design.imp_K, dt=1e-3, object_mass=object_mass)
    return dataclasses.replace(team, limits=limits, duration=duration)


def _base_command(traj, offset: np.ndarray) -> np.ndarray:
    """(T, 3) the base velocity the platform law commands for the run's ξ_d and ξ̇_d (sim.platform's feed-forward,
    an independent evaluation of what controller.mpc constrains): yaw rate ψ̇ = (h × ḣ)_z / |h|², h = ξ_d,2 − ξ_d,1;
    x, y = ċ_d − ψ̇ e_z × o, o = ``offset`` (the centroid of ξ_d from the base at the start) turned with ψ."""
    h = traj.xi_d[:, 1, :2] - traj.xi_d[:, 0, :2]
    hd = traj.u[:, 1, :2] - traj.u[:, 0, :2]
    psi_dot = (h[:, 0] * hd[:, 1] - h[:, 1] * hd[:, 0]) / np.sum(h * h, axis=1)
    turn = np.arctan2(h[:, 1], h[:, 0]) - np.arctan2(h[0, 1], h[0, 0])
    o = np.stack([np.cos(turn) * offset[0] - np.sin(turn) * offset[1],
                  np.sin(turn) * offset[0] + np.cos(turn) * offset[1]], axis=1)
    centroid = traj.u[:, :, :2].mean(axis=1)
    return np.stack([centroid[:, 0] + psi_dot * o[:, 1], centroid[:, 1] - psi_dot * o[:, 0], psi_dot], axis=1)


@pytest.mark.parametrize(("object_mass", "solver"), [(0.0, "proxsuite"), (BAR_KG, "proxsuite"), (BAR_KG, "osqp")])
def test_plan_keeps_the_constraints_on_the_linear_model(design, object_mass, solver):
    """10 s of the paper's model under the MPC (10 Hz, 3 s), without and with the squeeze relief (a team told it
    carries the bar), with either QP solver (OSQP: its update of the constraint matrix's values, which the base's
    rows change every update, is what this exercises): the base velocity the platform law commands (x, y: the centroid of ξ̇_d plus the turn of the
    formation's offset from the base, here at the origin; yaw: the formation's heading rate) stays within 0.3 m/s,
    0.3 m/s, 0.5 rad/s, each commanded grip-point velocity axis within 0.5/√3 m/s (the box), the base velocity's
    rate within 1 m/s², 1 m/s², 2 rad/s² between updates, the heading's rate the wrong way (the turn is +90°)
    within WRONG_WAY of its limit (all at the updates, to 3e-3 of the limit: the QP's
    tolerance, and the plan's rows take the heading's rate on the relieved state, measured 1.3e-3 over; within 2 %
    in between), every solve converged."""
    ctrl = MpcController(MpcParams(solver=solver), dict(design.gains))
    x0 = np.asarray(design.x0)[0]
    traj = simulate_team_controller(ctrl, _team(design, LIMITS, object_mass=object_mass), x0, 10.0)
    base = _base_command(traj, x0.reshape(2, 9)[:, :2].mean(axis=0))  # linear_team's base: at the origin
    held = base[::100]  # at each update (u is held 100 steps; the formation's turn within a step moves the law's
    # command by up to 1.2 % of the limit, measured: the plan bounds it at the step's start)
    assert np.all(np.abs(held).max(axis=0) <= np.array([0.3, 0.3, 0.5]) * (1 + 3e-3))
    assert np.all(np.abs(base).max(axis=0) <= np.array([0.3, 0.3, 0.5]) * 1.02)
    assert np.abs(traj.u[:, :, :3]).max() <= 0.5 / np.sqrt(3) * (1 + 1e-4)
    assert np.all(np.abs(np.diff(held, axis=0)).max(axis=0) <= np.array([1.0, 1.0, 2.0]) * 0.1 * (1 + 3e-3) + 1e-6)
    assert held[:, 2].min() >= -WRONG_WAY * 0.5 * (1 + 3e-3)  # the turn (+90°) goes the short way
    assert ctrl.describe_run()["failed_solves"] == 0
    # the limits are active (else the test would prove nothing): the grip box, the base's speed, the start's rate
    assert np.abs(traj.u[:, :, :3]).max() > 0.99 * 0.5 / np.sqrt(3)
    assert np.abs(base[:, :2]).max() > 0.99 * 0.3
    assert np.abs(held[1] - held[0])[:2].max() > 0.99 * 0.1
    # the centroid alone is not what is bounded: the offset's turn adds to it (the old constraint's gap)
    assert np.abs(base[:, :2] - traj.u[:, :, :2].mean(axis=1)).max() > 0.01


def _first_input(design, rate_hz: float) -> np.ndarray:
    ctrl = MpcController(MpcParams(rate_hz=rate_hz, horizon=3.0, sqp_iterations=3, model="paper"),
                         dict(design.gains))
    team = _team(design)
    ctrl.reset(team)
    n = design.n_robots
    x0 = np.asarray(design.x0)[0]
    obs = TeamObservation(t=0.0, x=x0.reshape(n, 9), wrench=np.zeros((n, 6)), f_int=np.zeros((n, 3)),
                          f_edge=np.zeros(len(design.edges)), platform_pose=np.zeros(3),
                          platform_velocity=np.zeros(3))
    return ctrl.compute_input(obs).reshape(-1)


def test_unconstrained_first_input_approaches_the_relaxed_design(design):
    """No limits, on the paper's model (the relaxed gain's): the MPC's first input is the relaxed gain's u = −K x̃(0)
    to within 5 % (relative 2-norm) at
    10 Hz, and closer as the step h = 1/rate shrinks (its held input is the discrete counterpart of the
    continuous design; measured 10.9 %, 6.7 %, 3.6 % at 2, 4, 10 Hz)."""
    K = np.asarray(design.gains["relaxed"])
    u_design = -K @ (np.asarray(design.x0)[0] - np.asarray(design.x_e))
    errors = [np.linalg.norm(_first_input(design, r) - u_design) / np.linalg.norm(u_design) for r in (2.0, 10.0)]
    assert errors[1] <= 0.05
    assert errors[1] < errors[0]


def _observe(x: np.ndarray, n: int, n_edges: int) -> TeamObservation:
    return TeamObservation(t=0.0, x=x.reshape(n, 9), wrench=np.zeros((n, 6)), f_int=np.zeros((n, 3)),
                           f_edge=np.zeros(n_edges), platform_pose=np.zeros(3), platform_velocity=np.zeros(3))


def _squeezed_goal(design, squeeze: float) -> tuple[np.ndarray, np.ndarray]:
    """x_e with the desired points moved ``squeeze`` [m] closer along the bar (half each), and the bar's unit e."""
    n = design.n_robots
    x = np.array(design.x_e, float).reshape(n, 3, 3)
    e = (x[1, 1] - x[0, 1]) / np.linalg.norm(x[1, 1] - x[0, 1])
    x[0, 0] += 0.5 * squeeze * e
    x[1, 0] -= 0.5 * squeeze * e
    return x.reshape(-1), e


def test_the_squeeze_is_an_equilibrium_of_the_model_that_the_plan_alone_leaves(design):
    """The cause the relief answers: at the goal with the desired points 17.4 mm closer along the bar than the grip
    points (paper_bar's MPC at rest without relief, ≈ 1.05 N of squeeze), the paper's model has A x = 0 (to 1e-12:
    every robot feels only the mean spring force) and the plan alone asks for a relative ξ̇_d along the bar below
    1 mm/s (measured 0.17 mm/s: in the model ξ̇_d cannot undo it from rest, and Q weighs it at 1 per m²), where the
    relaxed gain's −K x̃ asks 4.5 mm/s (measured) and the relief (0.3 s) s / τ = 58 mm/s (to 2 %, the plan's own
    share on top). A team without an object gets no relief (the plan alone's input, 1e-9; all three plan on the
    paper's model, ``model = "paper"``)."""
    n = design.n_robots
    x, e = _squeezed_goal(design, 0.0174)
    model = build_team_model(design.imp_M, design.imp_D, design.imp_K, n)
    assert np.abs(model.A @ (x - np.asarray(design.x_e))).max() < 1e-12
    relative = {}
    for label, relieve, mass in (("plan alone", False, BAR_KG), ("relieved", True, BAR_KG), ("no object", True, 0.0)):
        ctrl = MpcController(MpcParams(relieve_squeeze=relieve, model="paper"), dict(design.gains))
        ctrl.reset(_team(design, object_mass=mass))
        for _ in range(3):  # a few updates at the same state: the real-time iteration's plan settles
            u = ctrl.compute_input(_observe(x, n, len(design.edges)))
        relative[label] = float((u[1, :3] - u[0, :3]) @ e)
    u_relaxed = (-np.asarray(design.gains["relaxed"]) @ (x - np.asarray(design.x_e))).reshape(n, 6)
    assert abs(relative["plan alone"]) < 1e-3
    assert (u_relaxed[1, :3] - u_relaxed[0, :3]) @ e > 3e-3
    assert relative["relieved"] == pytest.approx(0.0174 / 0.3, rel=0.02)
    assert relative["no object"] == pytest.approx(relative["plan alone"], abs=1e-9)  # nothing holds the edges


def test_squeeze_offset_carries_the_edge_offsets_and_ignores_a_common_shift(design):
    """r of compute_squeeze_offset: E r = s on every edge (1e-12), Σ r = 0; a common shift of the desired points
    (no edge offset) gives r = 0 (1e-12); for two robots r = ∓ s/2 ê."""
    n = design.n_robots
    x, e = _squeezed_goal(design, 0.01)
    r = compute_squeeze_offset(x.reshape(n, 9), np.asarray(design.edges))
    assert np.allclose(r, [0.005 * e, -0.005 * e], rtol=0.0, atol=1e-12)
    shifted = np.array(design.x_e, float).reshape(n, 3, 3)
    shifted[:, 0] += [0.02, -0.01, 0.03]
    assert np.abs(compute_squeeze_offset(shifted.reshape(n, 9), np.asarray(design.edges))).max() < 1e-12


def test_squeeze_offset_on_a_three_robot_plate():
    """Three robots, three edges (a rigid triangle): E r = s on every edge (1e-12) and Σ_i r_i = 0 (1e-12)."""
    home = np.array([[0.0, 0.0, 1.0], [0.6, 0.0, 1.0], [0.3, 0.5, 1.0]])
    edges = np.array([[0, 1], [1, 2], [0, 2]])
    rng = np.random.default_rng(3)
    x = np.concatenate([home + 0.01 * rng.standard_normal((3, 3)), home, np.zeros((3, 3))], axis=1)
    r = compute_squeeze_offset(x, edges)
    offset = x[:, 0:3] - x[:, 3:6]
    for i, j in edges:
        unit = (home[j] - home[i]) / np.linalg.norm(home[j] - home[i])
        assert (r[j] - r[i]) @ unit == pytest.approx((offset[j] - offset[i]) @ unit, abs=1e-12)
    assert np.abs(r.sum(axis=0)).max() < 1e-12


def test_relief_keeps_an_elastic_bar_as_unsqueezed_as_the_relaxed_gain(design):
    """paper_bar's motion (12 s from x0) with the grip points holding an elastic bar (controller.linear_team: 2e5
    N/m, 200 N·s/m, the simulator's bar without its mass; it reproduces the MuJoCo figures: without relief 1.02 N
    RMS over 30 s against MuJoCo's 1.05 N): the relieved MPC's RMS edge force is at most the relaxed gain's
    (measured 0.089 N against 0.108 N; 0.056 and 0.069 N over 30 s), the plan alone's more than 8 × the relaxed
    gain's (measured 1.02 N); no solve fails."""
    n = design.n_robots
    team, x0 = _team(design, object_mass=BAR_KG), np.asarray(design.x0)[0]
    rms = {}
    for name, ctrl in (("relaxed", LinearGainController(np.asarray(design.gains["relaxed"]), name="relaxed")),
                       ("relieved", MpcController(MpcParams(), dict(design.gains))),
                       ("plan alone", MpcController(MpcParams(relieve_squeeze=False), dict(design.gains)))):
        traj = simulate_team_controller(ctrl, team, x0, 12.0, object_stiffness=2e5, object_damping=200.0)
        rms[name] = float(np.sqrt(np.mean(traj.f_edge ** 2)))
        if name != "relaxed":
            assert ctrl.describe_run()["failed_solves"] == 0
    assert n == 2 and rms["relieved"] <= rms["relaxed"]
    assert rms["plan alone"] > 8.0 * rms["relaxed"]


def test_relief_stays_within_the_grip_box(design):
    """A squeeze of 200 mm asks a relief of 0.33 m/s per robot along the bar (0.1 m each over 0.3 s), beyond the
    0.5/√3 = 0.289 m/s box: the commanded ξ̇_d stays within the box (to the QP's 1e-4), reaches it (the bound is
    active), and the base's centroid velocity is the plan's own (the relief has none: 1e-9)."""
    n = design.n_robots
    x, _ = _squeezed_goal(design, 0.2)
    x = x.reshape(n, 3, 3)
    x[:, 1] += [0.3, 0.0, 0.0]  # away from the goal, so that the plan moves too
    x[:, 0] += [0.3, 0.0, 0.0]
    x = x.reshape(-1)
    ctrl = MpcController(MpcParams(), dict(design.gains))
    ctrl.reset(_team(design, LIMITS, object_mass=BAR_KG))
    u = ctrl.compute_input(_observe(x, n, len(design.edges)))
    assert 0.99 * 0.5 / np.sqrt(3) < np.abs(u[:, :3]).max() <= 0.5 / np.sqrt(3) * (1 + 1e-4)
    plan = ctrl.U[:ctrl.nu]
    assert np.allclose(u.reshape(-1)[velocity_columns(n)].reshape(n, 3).mean(axis=0),
                       plan[velocity_columns(n)].reshape(n, 3).mean(axis=0), rtol=0.0, atol=1e-9)


def test_bad_parameters_name_the_field(design):
    with pytest.raises(ConfigError, match=r"mpc\.horizon"):
        MpcParams(horizon=0.05, rate_hz=10.0)  # shorter than one update
    with pytest.raises(ConfigError, match=r"mpc\.solver"):
        MpcParams(solver="gurobi")
    with pytest.raises(ConfigError, match=r"mpc\.relief_time"):
        MpcParams(relief_time=0.05, rate_hz=10.0)  # shorter than one update: it would overshoot
    with pytest.raises(ConfigError, match=r"mpc\.relieve_squeeze"):
        MpcParams(relieve_squeeze=1)
    with pytest.raises(ConfigError, match=r"mpc\.model: expected one of auto, paper, free; received 'rigid'"):
        MpcParams(model="rigid")
    ctrl = MpcController(MpcParams(horizon=3.0), dict(design.gains))
    with pytest.raises(ConfigError, match=r"mpc\.horizon"):
        ctrl.reset(_team(design, duration=2.0))  # longer than the run
    slow = Limits(base_velocity=(0.01, 0.01, 1.0))  # the goal ≈ 3.8 m away at 1 cm/s: ≈ 380 s
    with pytest.raises(ConfigError, match=r"cannot be reached under these limits within run\.duration 40 s"):
        ctrl.reset(_team(design, slow, duration=40.0))


def test_a_copy_builds_its_own_solver_and_plans_the_same_input(design):
    """Over a network a team controller runs as one copy per robot (copy.deepcopy): the MPC's copy rebuilds its QP
    (the solver's object cannot be copied) and, on the same observation, plans the same first input (1e-9)."""
    import copy

    ctrl = MpcController(MpcParams(rate_hz=10.0, horizon=3.0, sqp_iterations=3), dict(design.gains))
    ctrl.reset(_team(design))
    twin = copy.deepcopy(ctrl)
    assert twin is not ctrl and twin.backend is not ctrl.backend
    n = design.n_robots
    x0 = np.asarray(design.x0)[0]
    obs = TeamObservation(t=0.0, x=x0.reshape(n, 9), wrench=np.zeros((n, 6)), f_int=np.zeros((n, 3)),
                          f_edge=np.zeros(len(design.edges)), platform_pose=np.zeros(3),
                          platform_velocity=np.zeros(3))
    a, b = ctrl.compute_input(obs), twin.compute_input(obs)
    assert np.abs(a).max() > 1e-3 and np.allclose(a, b, rtol=0.0, atol=1e-9)


def test_a_free_team_plans_on_the_free_arms_model(design):
    """paper_free in MuJoCo (no object, told 0.8 m/s): by default (``model = "auto"``) a team without an object
    plans on the free arms' model (controller.model, ``coupled=False``), the motion its arms follow, and keeps its
    formation within the relaxed gain's (measured 1.32 against 2.00 mm); planned on the paper's model, whose arms
    feel the team's mean spring, its formation error is more than 5 × that (measured 12.9 mm)."""
    from controller.registry import ControllerSpec
    from coopsim.scenario import apply_overrides, load_scenario
    from sim.loop import run_simulation

    scenario = apply_overrides(load_scenario("paper_free"), {"limits.base_velocity": [0.8, 0.8, 1.0],
                                                             "limits.base_acceleration": [1.0, 1.0, 2.0]})
    error = {}
    for name, controller in (("relaxed", None), ("auto", "mpc"), ("paper", ControllerSpec("mpc", (("model", "paper"),)))):
        kwargs = {"gain": "relaxed"} if controller is None else {"controller": controller}
        result = run_simulation(design, scenario, duration=30.0, **kwargs)
        assert not result.failed, result.stop_message
        error[name] = result.summary["max_formation_error"]
    assert error["auto"] <= error["relaxed"]
    assert error["paper"] > 5.0 * error["auto"]
