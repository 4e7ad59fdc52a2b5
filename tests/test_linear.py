"""controller.linear: exact propagation against the matrix exponential, the formation and goal read-outs, bad input."""

import numpy as np
import pytest
import scipy.linalg

from controller.linear import LinearTrajectory, formation_error, simulate_linear, time_to_goal
from controller.lqr import design_lqr
from controller.model import build_team_model
from coopsim.errors import ConfigError, ShapeError


@pytest.fixture(scope="module")
def team():
    model = build_team_model(10 * np.eye(3), 80 * np.eye(3), 120 * np.eye(3), 2)
    K = design_lqr(model.A, model.B, 1.0, 20.0, margin=0.01).K
    x_e = np.array([0, 0, 1, 0, 0, 1, 0, 0, 0, 0.56, 0, 1, 0.56, 0, 1, 0, 0, 0], dtype=float)
    x0 = np.stack([x_e + np.tile([0.3, 0.2, 0, 0.3, 0.2, 0, 0, 0, 0], 2), x_e])
    return model, K, x_e, x0


def test_states_equal_the_matrix_exponential_at_every_time(team):
    # 1003 steps: not a multiple of the 16-step propagation block, so the last partial block is checked too
    model, K, x_e, x0 = team
    traj = simulate_linear(model.A, model.B, K, x_e, x0, duration=10.03, dt=0.01)
    assert traj.times.shape == (1004,) and traj.x.shape == (2, 1004, 18)
    A_cl = model.A - model.B @ K
    for k in (0, 1, 15, 16, 17, 500, 1003):
        expected = scipy.linalg.expm(A_cl * traj.times[k]) @ (x0 - x_e).T + x_e[:, None]
        np.testing.assert_allclose(traj.x[:, k], expected.T, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(traj.x[1], np.tile(x_e, (1004, 1)))  # the goal is an equilibrium
    np.testing.assert_array_equal(traj.positions()[0, :, 1], traj.x[0, :, 12:15])
    np.testing.assert_array_equal(traj.desired_positions()[0, :, 1], traj.x[0, :, 9:12])


def test_formation_error_and_time_to_goal_on_a_known_trajectory():
    # robot 2 moves away from robot 1 by 0.1 m and back; both sit within 1 cm of the goal from t = 3 s on
    times = np.arange(6.0)
    gap = np.array([0.0, 0.05, 0.1, 0.005, 0.0, 0.0])
    x_e = np.zeros(18)
    x_e[12] = x_e[9] = 0.56
    x = np.tile(x_e, (1, 6, 1))
    x[0, :, 12] += gap
    traj = LinearTrajectory(times, x)
    assert formation_error(traj, [(0, 1)], x_e) == pytest.approx(0.1, abs=1e-15)
    assert formation_error(traj, [(0, 1)], x_e, desired=True) == 0.0
    assert time_to_goal(traj, x_e, tol=0.01) == 3.0
    assert time_to_goal(traj, x_e, tol=0.2) == 0.0
    x[0, -1, 12] += 0.5  # leaves the goal at the last sample: never settles on the grid
    assert time_to_goal(LinearTrajectory(times, x), x_e, tol=0.01) == float("inf")


def test_bad_input(team):
    model, K, x_e, x0 = team
    with pytest.raises(ShapeError, match=r"gain K: expected shape \(12, 18\) but received \(18, 12\)"):
        simulate_linear(model.A, model.B, K.T, x_e, x0, duration=1.0)
    with pytest.raises(ShapeError, match=r"B: expected shape \(18, m\) but received \(18,\)"):
        simulate_linear(model.A, model.B[:, 0], K, x_e, x0, duration=1.0)
    with pytest.raises(
        ShapeError, match=r"initial conditions x0: expected shape \(S, 18\) but received \(2, 9\)"
    ):
        simulate_linear(model.A, model.B, K, x_e, x0[:, :9], duration=1.0)
    for bad in (0.0, -1.0):
        with pytest.raises(ConfigError, match=r"duration \[s\] must be > 0"):
            simulate_linear(model.A, model.B, K, x_e, x0, duration=bad)
    traj = simulate_linear(model.A, model.B, K, x_e, x0, duration=0.1)
    with pytest.raises(ConfigError, match="refers to robot 2, which does not exist"):
        formation_error(traj, [(0, 2)], x_e)
