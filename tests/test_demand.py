"""controller.demand (what a design asks of the hardware, issue 29's Deliver 2) and its report in ``coopsim design``:
the peaks along the nominal linear-model trajectory against independent evaluations of the same quantities, the
warnings per limit exceeded, and the least time the goal needs under the limits."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.linalg

from controller.config import preset
from controller.demand import compute_design_demand, compute_least_time, state_positions
from controller.formation import compute_edge_heading_weights
from controller.limits import Limits
from controller.pipeline import run_design

WEIGHTS = compute_edge_heading_weights(2, (0, 1))  # two robots: h = ξ_2 − ξ_1


@pytest.fixture(scope="module")
def design():
    return run_design(preset("fast")).to_design()


def _nominal(design, name: str, horizon: float, samples: int) -> tuple[np.ndarray, np.ndarray]:
    """x (T, 9N) and u (T, 6N) along e^{A_cl t} x̃_0 on ``samples`` + 1 instants (the exact exponential at each)."""
    A, B, K = design.A, design.B, np.asarray(design.gains[name])
    x0, x_e = np.asarray(design.x0)[0], np.asarray(design.x_e)
    ts = np.linspace(0.0, horizon, samples + 1)
    xt = np.stack([scipy.linalg.expm((A - B @ K) * t) @ (x0 - x_e) for t in ts])
    return xt + x_e, -(xt @ K.T)


def test_peaks_are_those_of_the_nominal_trajectory(design):
    """The relaxed gain from IC 0 over 60 s (2000 steps): the step at t = 0 is u(0)'s centroid of ξ̇_d and heading
    rate, the peak base velocity and grip speed are the largest along the path, the wrist force the largest
    |K (ξ_d − ξ)|, each evaluated here independently from x(t), u(t) (to 1e-9 relative; the peaks on a coarser
    grid of the same instants, 200, are at most the fine grid's)."""
    horizon, samples = 60.0, 2000
    demand = compute_design_demand(design.A, design.B, np.asarray(design.gains["relaxed"]), np.asarray(design.x0)[0],
                                   design.x_e, WEIGHTS, design.imp_K, horizon, samples)
    x, u = _nominal(design, "relaxed", horizon, samples)
    xr, ur = x.reshape(len(x), 2, 9), u.reshape(len(u), 2, 6)
    centroid = ur[:, :, :2].mean(axis=1)
    h, h_dot = xr[:, 1, :2] - xr[:, 0, :2], ur[:, 1, :2] - ur[:, 0, :2]
    yaw_rate = (h[:, 0] * h_dot[:, 1] - h[:, 1] * h_dot[:, 0]) / np.sum(h * h, axis=1)
    velocity = np.abs(np.column_stack([centroid, yaw_rate]))
    np.testing.assert_allclose(demand.start_velocity, velocity[0], rtol=1e-9)
    np.testing.assert_allclose(demand.peak_base_velocity, velocity.max(axis=0), rtol=1e-9)
    grip = max(np.linalg.norm(ur[:, :, :3], axis=2).max(), np.linalg.norm(xr[:, :, 6:9], axis=2).max())
    assert demand.peak_grip_speed == pytest.approx(grip, rel=1e-9)
    force = np.linalg.norm((xr[:, :, 0:3] - xr[:, :, 3:6]) @ np.asarray(design.imp_K).T, axis=2).max()
    assert demand.peak_wrist_force == pytest.approx(force, rel=1e-9)
    coarse = compute_design_demand(design.A, design.B, np.asarray(design.gains["relaxed"]),
                                   np.asarray(design.x0)[0], design.x_e, WEIGHTS, design.imp_K, horizon, 200)
    assert np.all(np.asarray(coarse.peak_base_velocity) <= np.asarray(demand.peak_base_velocity) * (1 + 1e-12))
    # the relaxed design's start is a step (the cause): its first command is its largest
    assert demand.start_velocity[0] == pytest.approx(demand.peak_base_velocity[0], rel=1e-9)


def test_exceeded_limits_are_named_with_the_design_and_the_limit(design):
    """A limit below what the design asks gives one line naming the field, the axis, the design's figure and the
    limit; limits above every peak give none."""
    demand = compute_design_demand(design.A, design.B, np.asarray(design.gains["relaxed"]), np.asarray(design.x0)[0],
                                   design.x_e, WEIGHTS, design.imp_K, 60.0)
    lines = demand.find_exceeded(Limits(base_velocity=(0.3, 10.0, 10.0), grip_speed=0.5))
    assert len(lines) == 2
    assert lines[0].startswith("limits.base_velocity (x): the design asks ") and lines[0].endswith("the limit is 0.3")
    assert lines[1].startswith("limits.grip_speed: the design asks ")
    big = 10.0 * max(max(demand.peak_base_velocity), max(demand.peak_base_acceleration), demand.peak_grip_speed)
    assert demand.find_exceeded(Limits(base_velocity=(big,) * 3, base_acceleration=(big,) * 3, grip_speed=big,
                                       wrist_force=10.0 * demand.peak_wrist_force)) == []


def test_least_time_is_the_slowest_axis(design):
    """The least time is the largest of the centroid's travel per axis over its velocity limit, the heading's turn
    over the yaw limit and each grip point's distance over the grip speed (computed here from the positions)."""
    n = design.n_robots
    start, goal = state_positions(np.asarray(design.x0)[0], n), state_positions(design.x_e, n)
    limits = Limits(base_velocity=(0.3, 0.4, 0.5), grip_speed=0.2)
    travel = np.abs(goal.mean(axis=0) - start.mean(axis=0))[:2]
    h0, h1 = start[1] - start[0], goal[1] - goal[0]
    turn = abs(math.remainder(math.atan2(h1[1], h1[0]) - math.atan2(h0[1], h0[0]), 2 * math.pi))
    want = max(travel[0] / 0.3, travel[1] / 0.4, turn / 0.5, float(np.linalg.norm(goal - start, axis=1).max()) / 0.2)
    assert compute_least_time(start, goal, WEIGHTS, limits) == pytest.approx(want, rel=1e-12)
    assert compute_least_time(start, goal, WEIGHTS, Limits(wrist_force=5.0)) == 0.0  # no velocity limit: the literal


def test_coopsim_design_reports_the_demand_and_warns(tmp_path, capsys):
    """``coopsim design`` on a scenario with [limits] prints each gain's demand and a warning per limit exceeded,
    states the least time, and keeps the figures in design.json (``demand``)."""
    from experiments.cli import main

    scenario = tmp_path / "lim.toml"
    scenario.write_text('base = "paper_bar"\n\n[limits]\nbase_velocity = [0.3, 0.3, 1.0]\ngrip_speed = 0.5\n')
    out = tmp_path / "out"
    assert main(["design", "--scenario", str(scenario), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "warning: relaxed exceeds limits.base_velocity (x): the design asks" in err
    assert "under these limits the goal needs at least" in err
    saved = json.loads(next(out.rglob("design.json")).read_text())
    assert saved["demand"]["relaxed"]["peak_grip_speed"] > 0.5
    assert saved["demand"]["least_time"] > 0.0
