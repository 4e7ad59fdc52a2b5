"""Teams of different joint counts (a UR5's 6 with a Panda's 7) and the near-singularity stop of 6-joint arms.

The fused step's agreement with the plain reference and the posture term's absence for the UR5 are in
tests/test_impedance.py; the scene's Pinocchio agreement in tests/test_pinocchio_agreement.py.
"""

from __future__ import annotations

import re
import types

import numpy as np
import pytest

from coopsim.scenario import apply_overrides, load_scenario
from coopsim.scenario.scenario import _PAPER_MOVE, Scenario
from experiments.design import find_cached_design_dir, obtain_design
from models.layout import UR5_HEIGHT, UR5_REACH, make_pair_layout
from sim.impedance.layer import ImpedanceLayer, SingularArmError, kernels
from sim.loop import STOP_REASONS, run_simulation
from sim.plant import build_plant

MIXED = load_scenario("ur5_panda_bar")


def test_the_mixed_team_has_arms_of_six_and_seven_joints() -> None:
    plant = build_plant("ur5_panda_bar")
    assert plant.layout.joint_counts == (6, 7)
    assert plant.arm_actuators.size == plant.arm_qpos.size == plant.layout.torque_limit.size == 13
    assert plant.scene.model.joint(int(plant.scene.ids.joint_ids[6])).name == "arm2_j1"


@pytest.fixture(scope="module")
def mixed_relaxed():
    cfg = MIXED.design_config("fast")
    design = obtain_design(cfg, find_cached_design_dir(cfg))[0]
    return run_simulation(design, MIXED, gain="relaxed", ic=1, duration=60.0)


def test_a_relaxed_run_of_the_mixed_team_reaches_the_goal_with_little_internal_force(mixed_relaxed) -> None:
    """The UR5 + Panda carry the bar the paper's way (2.6 m, 2.75 m, 90°) and settle within 1 cm of the goal; the
    force along the bar stays small: RMS 0.29 N over the run and < 0.5 N after 5 s (the peak, ~13 N, is the start's
    transient of the next test)."""
    res = mixed_relaxed
    s = res.summary
    assert res.stop_reason == "settled", res.stop_message
    assert s["time_to_goal"] is not None and s["time_to_goal"] < 40.0
    assert s["rms_axial_force"] < 0.5 and s["rms_axial_force_true"] < 0.5
    assert s["peak_axial_force_after_5s"] < 1.0
    # the record's per-joint rows: the UR5's padded with NaN after its 6 joints, the Panda's all finite
    tau = res.record.tau
    assert tau.shape[1:] == (2, 7)
    assert np.isnan(tau[:, 0, 6]).all() and np.isfinite(tau[:, 0, :6]).all() and np.isfinite(tau[:, 1]).all()
    assert len(s["peak_torque_ratio"]) == 13 and 0.0 < max(s["peak_torque_ratio"]) < 1.0
    assert np.isfinite(s["effort"])


@pytest.mark.parametrize(("ramp_time", "low", "high"), [(0.0, 5.0, 20.0), (0.5, 0.0, 0.5)])
def test_the_mixed_teams_start_transient_and_the_ramp_that_removes_it(ramp_time, low, high) -> None:
    """u steps at t = 0 (ξ̇_d from 0 to the gain's value) while the wrist readings are one step old: each arm's grip
    acceleration is off by Λ_i⁻¹ ΔW for its operational-space inertia Λ_i, which for a UR5 and a Panda differ, so the
    bar is squeezed by ~13 N within 10 ms (two equal arms: 2.5 N). Blending u in over 0.5 s (``run.ramp_time``)
    keeps the peak below 0.5 N."""
    cfg = MIXED.design_config("fast")
    design = obtain_design(cfg, find_cached_design_dir(cfg))[0]
    res = run_simulation(design, MIXED, gain="relaxed", ic=1, duration=0.3, ramp_time=ramp_time)
    assert low < res.summary["peak_axial_force_true"] < high


def _lift_run(speed: float, duration: float):
    """Two UR5s without an object, each grip point's ξ_d driven straight up at ``speed`` [m/s] (an external team
    input u = [ξ̇_d ; 0]): the arms stretch towards their elbow singularity."""
    layout = make_pair_layout("scene_ur5_pair_free", None, ("ur5", "ur5"), (UR5_REACH,) * 2, UR5_HEIGHT)
    scenario = Scenario("ur5_pair_free", layout, _PAPER_MOVE, edges=((0, 1),))
    grips = np.asarray(layout.grips)
    row = np.concatenate([np.concatenate([g, g, np.zeros(3)]) for g in grips])
    design = types.SimpleNamespace(gains={}, x0=row[None], x_e=row, edges=np.array([[0, 1]]),
                                   imp_M=10.0 * np.eye(3), imp_D=80.0 * np.eye(3), imp_K=120.0 * np.eye(3),
                                   n_robots=2)

    class Lift:
        name, rate_hz = "lift", None

        def reset(self, team) -> None:
            self.u = np.zeros((team.n_robots, 6))
            self.u[:, 2] = speed

        def compute_input(self, obs) -> np.ndarray:
            return self.u

    return run_simulation(design, scenario, controller=Lift(), duration=duration, stop_when_settled=False)


def test_a_ur5_stretched_to_its_singularity_stops_naming_the_arm_the_value_and_the_threshold() -> None:
    """Lifted at 0.2 m/s the UR5s straighten (σ_min(J) falls from ~0.15): the run stops as ``singular_arm`` before
    anything else (no joint limit, no tracking error), with σ_min below the stated threshold in its message."""
    res = _lift_run(0.2, 6.0)
    assert res.stop_reason == "singular_arm" and STOP_REASONS["singular_arm"] and res.failed
    msg = res.stop_message
    assert msg.startswith("arm 1's grip-point Jacobian (6 joints) is near a singularity")
    value = float(msg.split("σ_min(J) = ")[1].split(" <")[0])
    assert 0.0 < value < kernels.MIN_SINGULAR_VALUE and f"< {kernels.MIN_SINGULAR_VALUE:g}" in msg
    assert 0.5 < res.record.t[-1] < 6.0


def test_the_same_lift_stopped_short_of_the_singularity_runs_to_its_end() -> None:
    """The check can pass: lifted for 0.5 s only, the arms stay far from straight and the run ends normally."""
    res = _lift_run(0.2, 0.5)
    assert res.stop_reason == "duration", res.stop_message


def test_the_layer_raises_at_a_wrist_singularity() -> None:
    """UR5 joint 5 at 0 (joints 4 and 6 aligned: a wrist singularity): the step raises SingularArmError for that arm,
    with σ_min(J) as numpy's SVD of the grip Jacobian gives it (the stop's exact value, not its bound)."""
    plant = build_plant("ur5_bar")
    layer = ImpedanceLayer(plant.pin_model, plant.layout, np.zeros((12, 18)), np.zeros(18), 10.0 * np.eye(3),
                           80.0 * np.eye(3), 120.0 * np.eye(3), dt=1e-3)
    q = plant.home_qpos[plant.pin_from_mj_q].copy()
    arm2_j5 = int(plant.layout.q_index[plant.layout.arm_slices[1]][4])
    q[arm2_j5] = 1e-4
    layer.q[:] = q
    with pytest.raises(SingularArmError, match=r"arm 2's grip-point Jacobian \(6 joints\)") as info:
        layer.step(np.zeros((2, 6)), np.zeros(12))
    err = info.value
    assert err.arm == 1 and err.threshold == kernels.MIN_SINGULAR_VALUE and err.value < 1e-3
    q[arm2_j5] = 0.3  # 17°: not singular
    layer.q[:] = q
    layer.step(np.zeros((2, 6)), np.zeros(12))


def test_the_imperfection_pieces_take_the_mixed_teams_flat_joints() -> None:
    """Friction, link-mass errors, a torque delay and a safety monitor on the UR5 + Panda: the monitor's message
    names an arm's joint with that arm's own rated torque (the flat index 7 is the Panda's joint 2, 87 N·m, not
    the UR5's joint 8 of a 7-wide table)."""
    from coopsim.scenario import apply_overrides

    cfg = MIXED.design_config("fast")
    design = obtain_design(cfg, find_cached_design_dir(cfg))[0]
    scenario = apply_overrides(MIXED, {
        "imperfections.safety.max_torque_ratio": 0.2, "imperfections.friction.arm_coulomb": 0.5,
        "imperfections.model.link_mass_error": 0.05, "imperfections.actuation.delay_steps": 2})
    res = run_simulation(design, scenario, gain="relaxed", ic=1, duration=1.0)
    assert res.stop_reason == "safety_stop", res.stop_message
    plant = build_plant("ur5_panda_bar")
    found = re.search(r"arm (\d)'s joint (\d) torque .* its rated ([\d.]+) N·m", res.stop_message)
    assert found, res.stop_message
    arm, joint, rated = int(found[1]), int(found[2]), float(found[3])
    assert rated == plant.layout.torque_limit[plant.layout.arm_slices[arm - 1]][joint - 1]


def test_a_redundant_arm_is_not_stopped_by_the_singularity_check() -> None:
    """Sample 50 of sweeps/robustness.toml (relaxed, IC 0): a slow lagging base lets the 7-joint LWR-like arms run
    into a joint limit at 0.96 s. With the σ_min check applied to every arm it ended at 0.76 s as singular_arm
    (measured 2026-12-17: 5 of the sweep's 200 runs changed so); redundant arms are outside the check, so the run
    ends as it always did (the sweep's rows equal those of the commit before the check)."""
    scenario = apply_overrides(load_scenario("paper_bar"), {
        "imperfections.random_pushes.count": 1, "imperfections.random_pushes.window": [3.0, 15.0],
        "imperfections.random_pushes.duration": 0.2, "imperfections.sensor.filter_time_constant": 0.002,
        "imperfections.sensor.noise_force": 0.6215032596259377,
        "imperfections.model.payload_mass_error": 0.06512796949589221,
        "imperfections.random_pushes.force_max": 12.441394819056775,
        "imperfections.platform.max_velocity": 0.21136901675370773,
        "imperfections.platform.lag": 0.06617989699953537})
    cfg = scenario.design_config("fast")
    design = obtain_design(cfg, find_cached_design_dir(cfg))[0]
    res = run_simulation(design, scenario, gain="relaxed", ic=0, seed=0, duration=1.5)
    assert res.stop_reason == "joint_limit", res.stop_message
    assert res.summary["sim_time"] == pytest.approx(0.96, abs=0.015)
