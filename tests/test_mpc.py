"""controller.mpc: its plan on the paper's linear model keeps the constraints, and with none and a fine step its first
input approaches the relaxed design's; bad parameters are refused naming the field."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from controller.config import preset
from controller.limits import Limits
from controller.linear_team import simulate_team_controller
from controller.mpc import MpcController, MpcParams
from controller.pipeline import run_design
from controller.team import TeamDescription, TeamObservation
from coopsim.errors import ConfigError

LIMITS = Limits(base_velocity=(0.3, 0.3, 0.5), base_acceleration=(1.0, 1.0, 2.0), grip_speed=0.5)


@pytest.fixture(scope="module")
def design():
    return run_design(preset("fast")).to_design()


def _team(design, limits=None, duration=None) -> TeamDescription:
    n = design.n_robots
    x0, x_e = np.asarray(design.x0)[0], np.asarray(design.x_e)
    team = TeamDescription.at_rest(x0.reshape(n, 3, 3)[:, 1], x_e.reshape(n, 3, 3)[:, 1], design.edges,
                                   design.imp_M, design.imp_D, design.imp_K, dt=1e-3)
    return dataclasses.replace(team, limits=limits, duration=duration)


def test_plan_keeps_the_constraints_on_the_linear_model(design):
    """10 s of the paper's model under the MPC (10 Hz, 3 s): the commanded centroid velocity stays within 0.3 m/s,
    each commanded grip-point velocity axis within 0.5/√3 m/s (the box), the centroid's rate within 1 m/s² between
    updates (all to 1e-4 of the limit: the QP's tolerance), every solve converged."""
    ctrl = MpcController(MpcParams(), dict(design.gains))
    traj = simulate_team_controller(ctrl, _team(design, LIMITS), np.asarray(design.x0)[0], 10.0)
    centroid = traj.u[:, :, :2].mean(axis=1)
    assert np.abs(centroid).max() <= 0.3 * (1 + 1e-4)
    assert np.abs(traj.u[:, :, :3]).max() <= 0.5 / np.sqrt(3) * (1 + 1e-4)
    held = centroid[::100]  # one value per update (u is held 100 steps)
    assert np.abs(np.diff(held, axis=0)).max() <= 1.0 * 0.1 * (1 + 1e-4) + 1e-6
    assert ctrl.describe_run()["failed_solves"] == 0
    # the limits are active (else the test would prove nothing): the grip box and the start's rate bind
    assert np.abs(traj.u[:, :, :3]).max() > 0.99 * 0.5 / np.sqrt(3)
    assert np.abs(held[1] - held[0]).max() > 0.99 * 0.1


def _first_input(design, rate_hz: float) -> np.ndarray:
    ctrl = MpcController(MpcParams(rate_hz=rate_hz, horizon=3.0, sqp_iterations=3), dict(design.gains))
    team = _team(design)
    ctrl.reset(team)
    n = design.n_robots
    x0 = np.asarray(design.x0)[0]
    obs = TeamObservation(t=0.0, x=x0.reshape(n, 9), wrench=np.zeros((n, 6)), f_int=np.zeros((n, 3)),
                          f_edge=np.zeros(len(design.edges)), platform_pose=np.zeros(3),
                          platform_velocity=np.zeros(3))
    return ctrl.compute_input(obs).reshape(-1)


def test_unconstrained_first_input_approaches_the_relaxed_design(design):
    """No limits: the MPC's first input is the relaxed gain's u = −K x̃(0) to within 5 % (relative 2-norm) at
    10 Hz, and closer as the step h = 1/rate shrinks (its held input is the discrete counterpart of the
    continuous design; measured 10.9 %, 6.7 %, 3.6 % at 2, 4, 10 Hz)."""
    K = np.asarray(design.gains["relaxed"])
    u_design = -K @ (np.asarray(design.x0)[0] - np.asarray(design.x_e))
    errors = [np.linalg.norm(_first_input(design, r) - u_design) / np.linalg.norm(u_design) for r in (2.0, 10.0)]
    assert errors[1] <= 0.05
    assert errors[1] < errors[0]


def test_bad_parameters_name_the_field(design):
    with pytest.raises(ConfigError, match=r"mpc\.horizon"):
        MpcParams(horizon=0.05, rate_hz=10.0)  # shorter than one update
    with pytest.raises(ConfigError, match=r"mpc\.solver"):
        MpcParams(solver="gurobi")
    ctrl = MpcController(MpcParams(horizon=3.0), dict(design.gains))
    with pytest.raises(ConfigError, match=r"mpc\.horizon"):
        ctrl.reset(_team(design, duration=2.0))  # longer than the run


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
