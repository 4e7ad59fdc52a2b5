"""The limits a controller is told and the time-scaling governor (controller.limits, controller.governor,
sim.governing): s monotone and reaching 1, the commands within the limits on the linear model and in a run, the
exact time scaling, and the errors naming their field."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from controller.config import preset
from controller.formation import BaseOffsets, compute_base_feed_forward
from controller.governor import (
    GovernedReference,
    TimeScalingGovernor,
    build_limited_outputs,
    build_time_scaled_gains,
    evaluate_outputs,
)
from controller.limits import Limits
from controller.model import build_team_model
from controller.pipeline import run_design
from coopsim.errors import ConfigError
from coopsim.scenario import apply_overrides, load_scenario

DT = 1e-3
PERIOD = 0.02
LIMITS = Limits(base_velocity=(0.3, 0.3, 0.5), base_acceleration=(1.0, 1.0, 2.0), grip_speed=0.5, governor=True)
EDGE_WEIGHTS = np.array([[-1.0, 0.0], [1.0, 0.0]])  # two robots: the heading is the edge's direction


@pytest.fixture(scope="module")
def design():
    return run_design(preset("fast")).to_design()


def _simulate(design, limits: Limits | None, duration: float = 40.0, disturbance: np.ndarray | None = None,
              plant: np.ndarray | None = None, model: np.ndarray | None = None):
    """The paper's linear model (exact zero-order hold at 1 ms) from x0[0], as sim.governing compiles it: the
    designed gain plus the governed reference's input offset w (``limits`` None: the designed gain alone), and
    ``disturbance`` (9N,) a constant added to ẋ (a force the controller does not know); ``plant`` the A the team
    follows and ``model`` the A the governor's reference is computed on (both the paper's by default). Returns the s
    of every update, the largest commanded base velocity and grip speed, the largest formation error [m], the final
    state and the team's departure from its reference x − x_r at each update (the reference: the governed one, or
    without ``limits`` the state of the same run without the disturbance)."""
    B, K = design.B, np.asarray(design.gains["relaxed"])
    A = design.A if plant is None else plant
    A_model = design.A if model is None else model
    x0, x_e = np.asarray(design.x0)[0], np.asarray(design.x_e)
    nx, nu = B.shape
    big = scipy.linalg.expm(np.block([[A, B, np.eye(nx)], [np.zeros((nu + nx, 2 * nx + nu))]]) * DT)
    Ad, Bd, Ed = big[:nx, :nx], big[:nx, nx:nx + nu], big[:nx, nx + nu:]
    f = np.zeros(nx) if disturbance is None else disturbance
    outputs = build_limited_outputs(A_model, B, K, EDGE_WEIGHTS, design.imp_K)
    rows = outputs.stack()
    period = round(PERIOD / DT)
    if limits is not None:
        gov = TimeScalingGovernor(A_model, B, K, x_e, limits, EDGE_WEIGHTS, design.imp_K, PERIOD)
        ref = GovernedReference(A_model, B, K, gov.gains, gov.rescaling_gain, x0, x_e, DT)
    x, scales, w, departures = x0.copy(), [], np.zeros((period, nu)), []
    x_free = x0.copy()
    peak = {"base_velocity": np.zeros(3), "cmd_speed": 0.0, "formation": 0.0}
    for k in range(int(duration / DT)):
        if k % period == 0:
            departures.append(x - (x_e + ref.state if limits is not None else x_free))
        if limits is not None and k % period == 0:
            s = gov.update(x_e + ref.state)
            _, w = ref.advance(s, period)
            scales.append(s)
        u = -K @ (x - x_e) + w[k % period]
        cmd = u.reshape(2, 6)[:, :3]
        y = rows @ (x - x_e)
        y[0:2] += outputs.h_pos @ x_e
        hd = np.array([cmd[1, 0] - cmd[0, 0], cmd[1, 1] - cmd[0, 1]])
        h = y[0:2]
        yaw = (h[0] * hd[1] - h[1] * hd[0]) / (h @ h)
        v = np.array([abs(cmd[:, 0].mean()), abs(cmd[:, 1].mean()), abs(yaw)])
        peak["base_velocity"] = np.maximum(peak["base_velocity"], v)
        peak["cmd_speed"] = max(peak["cmd_speed"], float(np.linalg.norm(cmd, axis=1).max()))
        p = x.reshape(2, 9)[:, 3:6]
        peak["formation"] = max(peak["formation"], abs(float(np.linalg.norm(p[0] - p[1])) - 0.56))
        x = Ad @ x + Bd @ u + Ed @ f
        x_free = Ad @ x_free - Bd @ (K @ (x_free - x_e))
    return np.array(scales), peak, x, np.array(departures)


def test_time_scaled_gain_is_the_slowed_loop(design):
    """A − B K_s = s D_s A_cl D_s⁻¹ for several s (1e-9), and K_0 + K_1 + K_2 = K."""
    A, B, K = design.A, design.B, np.asarray(design.gains["relaxed"])
    gains = build_time_scaled_gains(A, B, K)
    np.testing.assert_allclose(gains.sum(axis=0), K, atol=1e-9 * np.abs(K).max())
    A_cl = A - B @ K
    for s in (0.1, 0.5, 2.0):
        D = np.ones(A.shape[0])
        D[np.arange(A.shape[0]) % 9 >= 6] = s
        target = s * (D[:, None] * A_cl / D[None, :])
        Ks = gains[0] + s * gains[1] + s * s * gains[2]
        np.testing.assert_allclose(A - B @ Ks, target, atol=1e-9 * np.abs(A_cl).max())


def test_scale_is_monotone_reaches_one_and_keeps_the_limits(design):
    """On the linear model: s non-decreasing, 1 at the end, the team at its goal, and the commanded base velocity
    and grip speed within the limits (+1 % for the zero-order hold between updates). The ungoverned design asks
    more than these limits (else the test would prove nothing)."""
    scales, peak, x, _ = _simulate(design, LIMITS)
    assert np.all(np.diff(scales) >= 0.0)
    assert scales[-1] == 1.0
    assert np.abs(x - np.asarray(design.x_e)).max() < 0.01
    assert np.all(peak["base_velocity"] <= 1.01 * np.asarray(LIMITS.base_velocity))
    assert peak["cmd_speed"] <= 1.01 * LIMITS.grip_speed
    u0 = -np.asarray(design.gains["relaxed"]) @ (np.asarray(design.x0)[0] - np.asarray(design.x_e))
    assert np.abs(u0.reshape(2, 6)[:, :2].mean(axis=0)).max() > 2 * LIMITS.base_velocity[0]


def test_governed_formation_stays_the_designs(design):
    """On the linear model the governed team keeps the formation as the ungoverned design does: the reference keeps
    the nominal path's positions exactly and the team tracks it, so its largest departure from the 0.56 m spacing is
    the ungoverned one's to 1 µm (the reference's ramp of s is sampled at the physics steps)."""
    _, governed, _, _ = _simulate(design, LIMITS)
    _, free, _, _ = _simulate(design, None)
    assert governed["formation"] <= free["formation"] + 1e-6


def test_a_free_teams_reference_is_the_free_arms_response(design):
    """Without an object the arms are free, each on its own spring (controller.model, ``coupled=False``), not the
    paper's model. A reference computed on the paper's model holds the arms' unequal spring stretches 1/s times as
    long as the design does, and free arms drift apart on them: its formation error is far above the ungoverned
    one's (2.75 against 2.03 mm, measured). On the free arms' model, as sim.governing computes it for a scene
    without an object, the governed formation is the ungoverned one's to 1 µm."""
    free_A = build_team_model(design.imp_M, design.imp_D, design.imp_K, 2, coupled=False).A
    _, ungoverned, _, _ = _simulate(design, None, plant=free_A)
    _, on_paper, _, _ = _simulate(design, LIMITS, plant=free_A)
    _, on_free, _, _ = _simulate(design, LIMITS, plant=free_A, model=free_A)
    assert on_paper["formation"] > 1.2 * ungoverned["formation"]
    assert on_free["formation"] <= ungoverned["formation"] + 1e-6


def test_free_arms_model_has_each_robots_own_spring(design):
    """A of ``coupled=False``: robot i's ξ̈_i depends on its own ξ_d,i − ξ_i through M⁻¹K, on no other robot's
    positions, and B is the paper's."""
    paper = build_team_model(design.imp_M, design.imp_D, design.imp_K, 3)
    free = build_team_model(design.imp_M, design.imp_D, design.imp_K, 3, coupled=False)
    MK = np.linalg.solve(design.imp_M, design.imp_K)
    np.testing.assert_allclose(free.A[6:9, 0:3], MK, rtol=1e-12)
    np.testing.assert_allclose(free.A[6:9, 3:6], -MK, rtol=1e-12)
    np.testing.assert_allclose(paper.A[6:9, 0:3], MK / 3, rtol=1e-12)
    assert not free.A[6:9, 9:].any() and paper.A[6:9, 9:12].any()
    # B does not depend on the coupling: the same code on the same inputs, so equal bit for bit on any machine
    assert np.array_equal(free.B, paper.B) and free.coupled is False and paper.coupled is True


def test_governed_team_keeps_the_designed_stiffness(design):
    """A constant force the controller does not know (a 0.4 kg payload error: 0.2 kg × g down on each grip point's
    ξ̈, as a bar's weight error loads the arms) displaces the governed team from its reference as the ungoverned
    design is displaced from its own path: e = x − x_r obeys the designed loop at every s (the time-scaled loop as
    state feedback, u = −K_s x̃, would be s² times softer). Compared at every update of the first 3 s, where s < 1:
    the grip points' sag equals the ungoverned one to 2 % of its size (the reference is continuous, the model
    sampled at 1 ms)."""
    n = 2
    f = np.zeros(9 * n)
    for i in range(n):
        f[9 * i + 6 + 2] = -0.2 * 9.81 / float(design.imp_M[2, 2])
    scales, _, _, gov = _simulate(design, LIMITS, duration=3.0, disturbance=f)
    _, _, _, free = _simulate(design, None, duration=3.0, disturbance=f)
    assert scales[-1] < 0.9  # slowed throughout
    sag_gov, sag_free = gov.reshape(len(gov), n, 9)[:, :, 5], free.reshape(len(free), n, 9)[:, :, 5]
    assert np.abs(sag_free[-1]).min() > 1e-3  # the force does displace the team (else the test proves nothing)
    np.testing.assert_allclose(sag_gov, sag_free, atol=0.02 * float(np.abs(sag_free).max()))


def test_limited_base_velocity_is_the_platform_laws_feed_forward(design):
    """With the base off the formation's centroid (k_b = 0.3 − 0.4i m), the base velocity and acceleration the
    governor limits (evaluate_outputs) are the time derivatives of the platform law's target p*(t) = c_d −
    R_z(ψ_d − ψ_0) r_c (sim.platform), differentiated numerically along the design's nominal path (central
    differences at 1 ms: to 1e-6 m/s and 1e-3 m/s² relative to their peaks); the yaw rate is ψ̇_d's. The benchmarks'
    reading of a record, compute_base_feed_forward, gives the same velocity (1e-9)."""
    A, B, K = design.A, design.B, np.asarray(design.gains["relaxed"])
    x0, x_e = np.asarray(design.x0)[0], np.asarray(design.x_e)
    k = np.array([[0.3, -0.4]])
    outputs = build_limited_outputs(A, B, K, EDGE_WEIGHTS, design.imp_K, BaseOffsets(np.zeros(2, np.int64), k))
    rows = outputs.stack()
    dt = 1e-3
    ts = np.arange(0.5, 3.0, dt)
    lam, V = np.linalg.eig(A - B @ K)
    coef = np.linalg.solve(V, (x0 - x_e).astype(complex))
    xs = ((np.exp(np.outer(ts, lam)) * coef) @ V.T).real  # x̃(t)
    y = xs @ rows.T
    y[:, 0:2] += outputs.h_pos @ x_e
    got = evaluate_outputs(y, 2, outputs.offsets)
    xd = (xs + x_e).reshape(len(ts), 2, 9)[:, :, 0:3]
    h = xd[:, 1, :2] - xd[:, 0, :2]
    unit = (h[:, 0] + 1j * h[:, 1]) / np.abs(h[:, 0] + 1j * h[:, 1])
    target = xd[:, :, :2].mean(axis=1) - np.stack([(unit * complex(*k[0])).real, (unit * complex(*k[0])).imag], 1)
    velocity = (target[2:] - target[:-2]) / (2 * dt)
    acceleration = (target[2:] - 2 * target[1:-1] + target[:-2]) / dt ** 2
    np.testing.assert_allclose(got["base_velocity"][1:-1, :2], velocity, atol=1e-6 * np.abs(velocity).max())
    np.testing.assert_allclose(got["base_acceleration"][1:-1, :2], acceleration,
                               atol=1e-3 * np.abs(acceleration).max())
    heading = np.unwrap(np.angle(unit))
    np.testing.assert_allclose(got["base_velocity"][1:-1, 2], (heading[2:] - heading[:-2]) / (2 * dt),
                               atol=1e-6 * np.abs(got["base_velocity"][:, 2]).max())
    # the benchmarks' reading of a record (controller.formation.compute_base_feed_forward, o = c_d − p): the same
    u_rate = (-(xs @ K.T)).reshape(len(ts), 2, 6)[:, :, :3]
    law = compute_base_feed_forward(xd, u_rate, target, EDGE_WEIGHTS)
    np.testing.assert_allclose(law, got["base_velocity"][:, :2], rtol=0, atol=1e-9)
    # the offset matters here (else the test would prove nothing): the centroid alone differs
    assert np.abs(velocity - (xd[2:, :, :2].mean(axis=1) - xd[:-2, :, :2].mean(axis=1)) / (2 * dt)).max() > \
        0.05 * np.abs(velocity).max()


def test_each_base_is_limited_on_its_own_arms(design):
    """Two bases, one arm each (offsets zero: each base under its arm's grip point): the limited base velocity of
    base b is its arm's commanded ξ̇_d (x, y) and the formation's heading rate (to 1e-12), on the design's nominal
    path; and the governor, told 0.3 m/s, keeps every base within it on the linear model (to 1 %)."""
    A, B, K = design.A, design.B, np.asarray(design.gains["relaxed"])
    x0, x_e = np.asarray(design.x0)[0], np.asarray(design.x_e)
    bases = BaseOffsets(np.array([0, 1]), np.zeros((2, 2)))
    outputs = build_limited_outputs(A, B, K, EDGE_WEIGHTS, design.imp_K, bases)
    xs = np.stack([scipy.linalg.expm((A - B @ K) * t) @ (x0 - x_e) for t in (0.0, 0.5, 2.0)])
    y = xs @ outputs.stack().T
    y[:, 0:2] += outputs.h_pos @ x_e
    got = evaluate_outputs(y, 2, outputs.offsets)["base_velocity"].reshape(3, 2, 3)
    u = (-(xs @ K.T)).reshape(3, 2, 6)
    np.testing.assert_allclose(got[:, :, :2], u[:, :, :2], rtol=0, atol=1e-12 * np.abs(u).max())
    assert np.array_equal(got[:, 0, 2], got[:, 1, 2])  # one heading for every base (the same array, broadcast)
    gov = TimeScalingGovernor(A, B, K, x_e, LIMITS, EDGE_WEIGHTS, design.imp_K, PERIOD, bases)
    ref = GovernedReference(A, B, K, gov.gains, gov.rescaling_gain, x0, x_e, DT)
    period = round(PERIOD / DT)
    peak = 0.0
    for _ in range(int(20.0 / PERIOD)):
        s = gov.update(x_e + ref.state)
        xr, w = ref.advance(s, period)
        u = (-(xr @ K.T) + w).reshape(period, 2, 6)
        peak = max(peak, float(np.abs(u[:, :, :2]).max()))
    assert gov.s == 1.0 and 0.9 * 0.3 < peak <= 0.3 * 1.01  # s is min(1.0, …): the literal once reached


def test_limits_errors_name_the_field():
    for change, field in (({"limits.grip_speed": 0}, "limits.grip_speed"),
                          ({"limits.base_velocity": [0.3, -1, 0.3]}, "limits.base_velocity"),
                          ({"limits.governor_margin": 1.0}, "limits.governor_margin"),
                          ({"limits.governor": True}, "limits.governor")):
        with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
            apply_overrides(load_scenario("paper_bar"), change)
    with pytest.raises(ConfigError, match="unknown key"):
        apply_overrides(load_scenario("paper_bar"), {"limits.speed": 1.0})


def test_governed_run_keeps_the_base_within_its_limit(design):
    """paper_bar in MuJoCo with a base limited to 0.3 m/s (lag 50 ms): ungoverned, the relaxed gain's first command
    outruns the base (a joint limit within 2 s, measured); governed, the run ends normally and the base velocity it
    asks — the platform law's feed-forward ṗ* = ċ_d − ψ̇_d e_z × o (sim.platform; ċ_d the centroid of ξ̇_d, o the
    desired centroid's offset from the base), recorded every 10 ms — never exceeds the stated limit (+2 %: the state
    the governor reads is one step old), and reaches 90 % of it. (Bounding the centroid alone let the formation's
    turn about the base ask 0.338 m/s of the 0.3 told, measured before the governor bounded ṗ*.)"""
    from sim.loop import run_simulation

    base = {"imperfections.platform.max_velocity": [0.3, 0.3, 1.0], "imperfections.platform.lag": 0.05}
    scenario = apply_overrides(load_scenario("paper_bar"), {
        **base, "limits.base_velocity": [0.3, 0.3, 1.0], "limits.base_acceleration": [1.0, 1.0, 2.0],
        "limits.governor": True})
    result = run_simulation(design, scenario, gain="relaxed", duration=40.0)
    assert not result.failed, result.stop_message
    assert result.summary["governor"]["final_scale"] == 1.0
    rec = result.record  # ṗ* read off the record as the benchmarks read it (checked against p*'s derivative above)
    asked = compute_base_feed_forward(np.asarray(rec.xi_d), np.asarray(rec.u)[:, :, :3],
                                      np.asarray(rec.platform)[:, :2], EDGE_WEIGHTS)
    assert np.abs(asked).max() <= 0.3 * 1.02
    assert np.abs(asked).max() > 0.9 * 0.3  # the limit is what paces it (else the test would prove nothing)
    free_scenario = apply_overrides(load_scenario("paper_free"), {
        "limits.base_velocity": [0.8, 0.8, 1.0], "limits.base_acceleration": [1.0, 1.0, 2.0]})
    ungoverned = run_simulation(design, free_scenario, gain="relaxed", duration=30.0)
    governed = run_simulation(design, apply_overrides(free_scenario, {"limits.governor": True}), gain="relaxed",
                              duration=30.0)
    assert not governed.failed and governed.summary["time_to_goal"] is not None
    # the physical formation (no bar): the reference is the free arms' response, which the free team follows;
    # measured 2.003 against 2.005 mm at ρ = 0.5 (2.007 at 0.25: the physics' own departure from the free arms'
    # linear model, held longer by a slower start; on that model they are equal to 1 µm, test above); bounded at
    # 0.1 % above the ungoverned one (on the paper's model the reference gave 2.76 mm, +38 %)
    assert governed.summary["max_formation_error"] <= 1.001 * ungoverned.summary["max_formation_error"]
    with pytest.raises(ConfigError, match="cannot be reached"):  # 3.8 m at 1 cm/s: 380 s, not within 40 s
        run_simulation(design, apply_overrides(scenario, {"limits.base_velocity": [0.01, 0.01, 1.0]}),
                       gain="relaxed", duration=40.0)
    with pytest.raises(ConfigError, match="ramp_time"):
        run_simulation(design, apply_overrides(scenario, {"run.ramp_time": 1.0}), gain="relaxed", duration=0.1)
