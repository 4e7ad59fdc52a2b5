"""The impedance layer: the fused step against the plain reference, and the closed loop against M ξ̈ + D ξ̇ + K ξ.

The step-response test drives arm 1 of ``scene_free`` with u = 0 (a zero gain) after a 2 cm step of ξ_d along x. With
M = 10, D = 80, K = 120 the model is overdamped (ζ = 80 / (2 √1200) ≈ 1.15, poles −2 and −6 s⁻¹: no peak, no
overshoot), so it checks the whole curve x(t) = A (1 − 1.5 e^{−2t} + 0.5 e^{−6t}) (within 5 % of A at every 1 ms step),
the 10–90 % rise time (1.196 s) and the value at 2 s, each within 5 % of the model. Measured: curve within 0.075 mm
(0.4 % of A), rise time equal to the millisecond, arm 2 still within 0.1 mm, orientation within 0.2 mrad.
"""

import dataclasses

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from coopsim.errors import ConfigError, ShapeError
from sim.impedance.layer import ArmLayout, ImpedanceGains, ImpedanceLayer, compute_object_force
from sim.impedance.reference import reference_torques, reference_wrench
from sim.plant import build_plant

M, D, K = 10.0 * np.eye(3), 80.0 * np.eye(3), 120.0 * np.eye(3)


@pytest.fixture(scope="module")
def plant_free():
    return build_plant("free")


@pytest.fixture(scope="module")
def plant_mixed():
    """A UR5 (6 joints) and a Panda (7): arms of different joint counts."""
    return build_plant("ur5_panda_bar")


@pytest.fixture(scope="module")
def plant_bar():
    return build_plant("bar")


@pytest.fixture(scope="module")
def plant_bases():
    """Four arms, each on its own base (yaws π, 3π/2, 2π, 5π/2 at home)."""
    return build_plant("four_base_box")


def _layer(plant, gain=None, x_e=None, payload=None):
    n = plant.n_robots
    gain = np.zeros((6 * n, 9 * n)) if gain is None else gain
    x_e = np.zeros(9 * n) if x_e is None else x_e
    return ImpedanceLayer(plant.pin_model, plant.layout, gain, x_e, M, D, K,
                          payload_mass=plant.payload_mass if payload is None else payload, dt=1e-3,
                          edges=np.array([[0, 1]]))


@pytest.mark.parametrize("scene", ["free", "bar", "ur5_panda_bar", "four_base_box"])
def test_fused_step_matches_reference(scene, plant_free, plant_bar, plant_mixed, plant_bases):
    """The compiled step (sim.impedance.kernels, the one implementation) against its plain reference twin (on
    four separate bases too: each arm's columns, its base's yaw and rate, every base's acceleration)."""
    plant = {"free": plant_free, "bar": plant_bar, "ur5_panda_bar": plant_mixed, "four_base_box": plant_bases}[scene]
    rng = np.random.default_rng(3)
    n = plant.n_robots
    gain = rng.normal(scale=0.3, size=(6 * n, 9 * n))
    x_e = rng.normal(size=9 * n)
    layer = _layer(plant, gain, x_e)
    layer.q[:] = plant.home_qpos[plant.pin_from_mj_q] + rng.normal(scale=0.2, size=layer.q.size)
    layer.v[:] = rng.normal(scale=0.5, size=layer.v.size)
    sensor = rng.normal(scale=5.0, size=(n, 6))
    out = np.zeros(plant.layout.n_joints)
    layer.impedance_data.lim[:] = 1e9  # compare unclipped torques
    layer.impedance_data.inv_lim[:] = 1e-9
    layer.step(sensor, out)
    # the grip placements are read from data.oMf, which getFrameJacobian updates (no updateFramePlacement call)
    for i, fid in enumerate(plant.layout.ee_frames):
        np.testing.assert_array_equal(layer.impedance_data.H[i],
                                      pin.updateFramePlacement(plant.pin_model, layer.impedance_data.pin, fid).homogeneous[:3])
    # the reference, from the same state: ξ_d = ξ at the first step, platform acceleration 0, previous acc 0
    xi, xi_dot = layer.xi.copy(), layer.xi_dot.copy()
    x = np.concatenate([np.concatenate([xi[i], xi[i], xi_dot[i]]) for i in range(n)])
    u = (-gain @ (x - x_e)).reshape(n, 6)
    wrench = reference_wrench(plant.layout, sensor, layer.impedance_data.R.copy())
    np.testing.assert_allclose(layer.impedance_data.wrench, wrench, rtol=0, atol=1e-12)
    yaw_q = plant.layout.platform_v_index[2::3]  # each base's
    tau_ref = reference_torques(plant.pin_model, plant.layout, layer.q.copy(), layer.v.copy(),
                                np.zeros(3 * plant.n_bases), xi, u[:, :3], u[:, 3:], wrench, np.zeros((n, 3)),
                                layer.q[yaw_q].copy(), layer.v[yaw_q].copy(), M, D, K, plant.payload_mass, layer.gains)
    np.testing.assert_allclose(out, tau_ref, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(layer.u, u, rtol=1e-12, atol=1e-12)
    # the next ξ_d is one explicit Euler step
    layer.advance()
    np.testing.assert_allclose(layer.xi_d, xi + 1e-3 * u[:, :3], atol=1e-15)


def test_reference_can_fail(plant_free):
    """A deliberately different law (posture gain doubled) must not match: the comparison can fail."""
    rng = np.random.default_rng(4)
    layer = _layer(plant_free)
    layer.q[:] = plant_free.home_qpos[plant_free.pin_from_mj_q] + rng.normal(scale=0.2, size=layer.q.size)
    out = np.zeros(14)
    layer.impedance_data.lim[:] = 1e9
    layer.impedance_data.inv_lim[:] = 1e-9
    layer.step(np.zeros((2, 6)), out)
    wrong = ImpedanceGains(null_stiffness=50.0)
    tau_ref = reference_torques(plant_free.pin_model, plant_free.layout, layer.q.copy(), layer.v.copy(), np.zeros(3),
                                layer.xi.copy(), np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 6)),
                                np.zeros((2, 3)), float(layer.q[2]), 0.0, M, D, K, 0.0, wrong)
    assert np.abs(out - tau_ref).max() > 1e-3


def _step_response(plant, step=0.02, duration=2.0):
    """ξ_x of arm 1 − its start after a step of ξ_d, u = 0, in scene_free (the platform servo holds still)."""
    m = plant.model
    d = mujoco.MjData(m)
    d.qpos[:] = plant.home_qpos
    mujoco.mj_forward(m, d)
    layer = _layer(plant, payload=0.0)
    sens = np.zeros((2, 6))
    sens_idx = np.concatenate([plant.force_adr, plant.torque_adr], axis=1)
    tau = np.zeros(14)
    x, other, angle = [], [], []
    for k in range(int(duration * 1000) + 1):
        d.qpos.take(plant.pin_from_mj_q, out=layer.q)
        d.qvel.take(plant.pin_from_mj_v, out=layer.v)
        d.sensordata.take(sens_idx, out=sens)
        layer.step(sens, tau)
        if k == 0:
            start = layer.xi.copy()
            r0 = layer.impedance_data.R[0].copy()
        x.append(layer.xi[0, 0] - start[0, 0])
        other.append(np.abs(layer.xi - start)[1].max())
        angle.append(np.arccos(np.clip((np.trace(layer.impedance_data.R[0].T @ r0) - 1) / 2, -1, 1)))
        d.ctrl[plant.arm_actuators] = tau
        d.ctrl[plant.platform_actuators] = 0.0
        mujoco.mj_step(m, d)
        layer.advance()
        if k == 0:
            layer.xi_d[0, 0] += step  # the step of ξ_d, after t = 0
    return 1e-3 * np.arange(len(x)), np.array(x), np.array(other), np.array(angle)


def test_step_response_is_the_impedance_model(plant_free):
    step = 0.02
    t, x, other, angle = _step_response(plant_free, step)
    s = np.maximum(t - 1e-3, 0.0)  # the step acts from the second step on
    model = step * (1 - 1.5 * np.exp(-2 * s) + 0.5 * np.exp(-6 * s))  # poles −2, −6: (s + 2)(s + 6) = s² + 8s + 12

    def rise(y):  # 10-90 % rise time
        return t[np.argmax(y >= 0.9 * step)] - t[np.argmax(y >= 0.1 * step)]

    assert np.abs(x - model).max() <= 0.05 * step  # the whole curve (measured 0.4 %)
    assert abs(rise(x) - rise(model)) <= 0.05 * rise(model)
    assert abs(x[-1] - model[-1]) <= 0.05 * step  # steady state (the model is at 97.3 % at 2 s)
    assert other.max() < 1e-3  # arm 2 does not move
    assert angle.max() < 1e-3  # the orientation is held [rad]


G = np.array([0.0, 0.0, -9.81])  # [m/s²]


def test_object_force_takes_off_what_the_sensor_carries():
    f = compute_object_force(np.array([[0.0, 0.0, 3.0]]), np.array([[0.0, 0.0, 0.0]]), np.array([0.3]), G)
    np.testing.assert_allclose(f, [[0.0, 0.0, 3.0 - 0.3 * 9.81]])
    f = compute_object_force(np.array([[1.0, 0.0, 0.0]]), np.array([[2.0, 0.0, 0.0]]), np.array([0.5]), G)
    np.testing.assert_allclose(f, [[0.0, 0.0, -0.5 * 9.81]])


def test_bad_input(plant_free):
    with pytest.raises(ConfigError, match="rot_stiffness"):
        ImpedanceGains(rot_stiffness=-1.0)
    lay = plant_free.layout
    with pytest.raises(ShapeError, match="q_home"):
        ArmLayout(ee_frames=lay.ee_frames, q_index=lay.q_index, v_index=lay.v_index,
                  platform_v_index=lay.platform_v_index, sensor_offset=lay.sensor_offset, tool_mass=lay.tool_mass,
                  home_rotation=lay.home_rotation, q_home=lay.q_home[:3], torque_limit=lay.torque_limit,
                  joint_counts=lay.joint_counts)
    with pytest.raises(ShapeError, match="K must be"):
        ImpedanceLayer(plant_free.pin_model, lay, np.zeros((6, 9)), np.zeros(18), M, D, K)
    with pytest.raises(ShapeError, match="impedance M"):
        ImpedanceLayer(plant_free.pin_model, lay, np.zeros((12, 18)), np.zeros(18), np.eye(2), D, K)
    with pytest.raises(ConfigError, match="refers to robot 2, which does not exist"):
        ImpedanceLayer(plant_free.pin_model, lay, np.zeros((12, 18)), np.zeros(18), M, D, K, edges=np.array([[0, 2]]))


def test_torques_are_clipped_and_counted(plant_free):
    layer = _layer(plant_free)
    layer.q[:] = plant_free.home_qpos[plant_free.pin_from_mj_q]
    out = np.zeros(14)
    layer.impedance_data.lim[:] = 1.0  # [N·m]: the holding torques of joints 2 and 4 exceed it
    layer.impedance_data.inv_lim[:] = 1.0
    clipped = layer.step(np.zeros((2, 6)), out)
    assert clipped > 0 and layer.clip_count == clipped and layer.clip_steps == 1
    assert np.abs(out).max() <= 1.0


def test_tool_inertia_is_taken_out_of_the_control_twin(plant_bar):
    """The control model lacks exactly the tool bodies: their mass, and their gravity torque −J_cᵀ m_t g."""
    import pinocchio as pin

    scene = plant_bar.scene
    full, cut = scene.pin_control.model, plant_bar.pin_model
    tools = scene.ids.tool_body_ids
    m_tools = sum(float(scene.model.body_mass[b]) for b in tools)
    assert sum(i.mass for i in full.inertias) - sum(i.mass for i in cut.inertias) == pytest.approx(m_tools, abs=1e-12)
    q = plant_bar.home_qpos[plant_bar.pin_from_mj_q] + np.random.default_rng(5).normal(scale=0.3, size=full.nq)
    g_full = pin.computeGeneralizedGravity(full, full.createData(), q).copy()
    g_cut = pin.computeGeneralizedGravity(cut, cut.createData(), q).copy()
    data = full.createData()
    pin.computeJointJacobians(full, data, q)
    pin.updateFramePlacements(full, data)
    expected = np.zeros(full.nv)
    for b in tools:
        name = scene.model.body(b).name
        fid = full.getFrameId(name)
        J = pin.getFrameJacobian(full, data, fid, pin.LOCAL_WORLD_ALIGNED)
        r = data.oMf[fid].rotation @ scene.model.body_ipos[b]  # the tool's centre of mass from its frame, world
        skew = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
        J_c = J[:3] - skew @ J[3:]
        expected -= J_c.T @ (float(scene.model.body_mass[b]) * np.array([0.0, 0.0, -9.81]))
    np.testing.assert_allclose(g_full - g_cut, expected, atol=1e-10)


def test_wrench_map_turns_and_moves_the_reading():
    """A sensor turned +90° about z in the grip frame, 0.1 m below the grip point: a reading f = (1, 0, 0) N in the
    sensor frame is (0, 1, 0) N in the grip frame, and about the grip point it adds m' = R (m + s × f) with
    s = (0, 0, −0.1) m: s × f = (0, −0.1, 0) N·m → (0.1, 0, 0) N·m after the turn (exact to 1e-15)."""
    from sim.impedance.control_map import build_wrench_map

    turn = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # sensor frame → grip frame
    T = build_wrench_map(np.array([[0.0, 0.0, -0.1]]), turn[None])
    reading = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.5])
    np.testing.assert_allclose(T[0] @ reading, [0.0, 1.0, 0.0, 0.1, 0.0, 0.5], atol=1e-15)


def test_turned_sensor_matches_reference(plant_free):
    """The layer's world wrench W_i = R_i R_es (f, m + s × f) against the reference, with the sensors turned by
    random rotations in their grip frames (the committed scenes have R_es = I, which would hide a transposed R_es)."""
    rng = np.random.default_rng(7)
    rot = np.array([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(2)])
    rot *= np.linalg.det(rot)[:, None, None]  # proper rotations
    layout = dataclasses.replace(plant_free.layout, sensor_rotation=rot)
    layer = ImpedanceLayer(plant_free.pin_model, layout, np.zeros((12, 18)), np.zeros(18), M, D, K, dt=1e-3)
    layer.q[:] = plant_free.home_qpos[plant_free.pin_from_mj_q] + rng.normal(scale=0.2, size=layer.q.size)
    sensor = rng.normal(scale=5.0, size=(2, 6))
    layer.step(sensor, np.zeros(14))
    np.testing.assert_allclose(layer.impedance_data.wrench, reference_wrench(layout, sensor, layer.impedance_data.R.copy()),
                               rtol=0, atol=1e-12)


def _unclipped_torques(plant):
    """Holding torques at a perturbed home pose with limits so high that nothing clips (N·J,) [N·m]."""
    layout = dataclasses.replace(plant.layout, torque_limit=np.full_like(plant.layout.torque_limit, 1e9))
    layer = ImpedanceLayer(plant.pin_model, layout, np.zeros((12, 18)), np.zeros(18), M, D, K, dt=1e-3)
    layer.q[:] = plant.home_qpos[plant.pin_from_mj_q] + np.random.default_rng(8).normal(scale=0.2, size=layer.q.size)
    tau = np.zeros(14)
    assert layer.step(np.zeros((2, 6)), tau) == 0
    return layer.q.copy(), tau


def test_one_torque_just_over_its_limit_is_clipped_alone(plant_free):
    """Limits 1000× the torques except joint 3 of arm 1 at |τ|/1.05: exactly that entry is clipped, to ±its limit,
    the others are untouched (Σ (τ/τ_max)² ≈ 1.1: the fast 'nothing to clip' test must not skip it). With every
    |τ| at 0.9 of its limit (Σ (τ/τ_max)² = 14 · 0.81 > 1) nothing is clipped and nothing counted."""
    q, tau0 = _unclipped_torques(plant_free)
    for scale, expected in ((1.05, 1), (0.9, 0)):
        lim = np.abs(tau0) / 0.9 if expected == 0 else 1e3 * np.abs(tau0)
        lim[2] = np.abs(tau0[2]) / scale if expected else lim[2]
        layout = dataclasses.replace(plant_free.layout, torque_limit=lim)
        layer = ImpedanceLayer(plant_free.pin_model, layout, np.zeros((12, 18)), np.zeros(18), M, D, K, dt=1e-3)
        layer.q[:] = q
        out = np.zeros(14)
        assert layer.step(np.zeros((2, 6)), out) == expected
        assert (layer.clip_count, layer.clip_steps) == (expected, expected)
        if expected:
            assert out[2] == pytest.approx(np.sign(tau0[2]) * lim[2], rel=1e-12)
        np.testing.assert_allclose(np.delete(out, 2) if expected else out,
                                   np.delete(tau0, 2) if expected else tau0, rtol=1e-12, atol=1e-12)


def test_layer_does_not_write_into_the_layout(plant_free):
    """The layer keeps its own copy of the torque limits: a loop or test changing them must not reach the layout
    (a cached, shared Plant's), whose limits the run summary's peak_torque_ratio divides by."""
    limits = plant_free.layout.torque_limit.copy()
    layer = _layer(plant_free)
    layer.impedance_data.lim[:] = limits.ravel() + 1.0
    np.testing.assert_array_equal(plant_free.layout.torque_limit, limits)


def test_platform_acceleration_is_estimated_and_fed_to_the_dynamics(plant_free):
    """Two steps at the same q whose platform velocities differ by Δv: the second step's torques are the
    reference's with the platform acceleration q̈_p = Δv / Δt (and not those with q̈_p = 0, by far)."""
    rng = np.random.default_rng(9)
    layer = _layer(plant_free)
    layer.impedance_data.lim[:] = 1e9
    layer.impedance_data.inv_lim[:] = 1e-9
    layer.q[:] = plant_free.home_qpos[plant_free.pin_from_mj_q] + rng.normal(scale=0.2, size=layer.q.size)
    layer.v[:] = rng.normal(scale=0.5, size=layer.v.size)
    out = np.zeros(14)
    layer.step(np.zeros((2, 6)), out)
    plat = np.asarray(plant_free.layout.platform_v_index)
    dv = np.array([0.3, -0.2, 0.5]) * 1e-3  # [m/s, m/s, rad/s] in one 1 ms step: q̈_p = (0.3, −0.2, 0.5)
    layer.v[plat] += dv
    layer.step(np.zeros((2, 6)), out)
    xi = layer.xi.copy()
    yaw_q = plant_free.layout.platform_v_index[2]

    def reference(acc_p):
        return reference_torques(plant_free.pin_model, plant_free.layout, layer.q.copy(), layer.v.copy(), acc_p, xi,
                                 np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 6)), np.zeros((2, 3)),
                                 float(layer.q[yaw_q]), float(layer.v[yaw_q]), M, D, K, 0.0, layer.gains)

    np.testing.assert_allclose(out, reference(dv / 1e-3), rtol=1e-9, atol=1e-9)
    assert np.abs(out - reference(np.zeros(3))).max() > 1e-2


@pytest.mark.parametrize("scene", ["free", "bar"])
def test_grip_kinematics_are_pinocchios_frame_calls_bit_for_bit(scene, plant_free, plant_bar):
    """The kernel's grip placements, LOCAL_WORLD_ALIGNED Jacobians and classical drift accelerations, made from
    data.oMi, data.v, data.a, data.J, equal getFrameJacobian / getFrameClassicalAcceleration / oMf exactly (the
    same operations in the same order), at random states with a platform acceleration."""
    plant = plant_free if scene == "free" else plant_bar
    rng = np.random.default_rng(11)
    layer = _layer(plant)
    d = layer.impedance_data
    lwa = pin.LOCAL_WORLD_ALIGNED
    out = np.zeros(plant.layout.n_joints)
    for _ in range(5):
        layer.q[:] = plant.home_qpos[plant.pin_from_mj_q] + rng.normal(scale=0.3, size=layer.q.size)
        layer.v[:] = rng.normal(scale=0.5, size=layer.v.size)
        layer.step(rng.normal(size=(plant.n_robots, 6)), out)
        ref = plant.pin_model.createData()
        pin.forwardKinematics(plant.pin_model, ref, layer.q, layer.v, d.a_fk)
        pin.computeJointJacobians(plant.pin_model, ref)
        drift = d.z[layer.zb.drift].reshape(-1, 6)
        for i, fid in enumerate(plant.layout.ee_frames):
            np.testing.assert_array_equal(d.j_rows[6 * i : 6 * i + 6], pin.getFrameJacobian(plant.pin_model, ref, fid, lwa))
            np.testing.assert_array_equal(drift[i], pin.getFrameClassicalAcceleration(plant.pin_model, ref, fid, lwa).vector)
            np.testing.assert_array_equal(d.H[i], ref.oMf[fid].homogeneous[:3])


def test_grip_kinematics_with_a_turned_grip_frame(plant_free):
    """A grip frame turned in its parent joint (the scenes' are not, or by 180° about z): the placement and the
    drift still agree with Pinocchio's frame calls to round-off."""
    model = plant_free.pin_model.copy()
    rng = np.random.default_rng(12)
    for fid in plant_free.layout.ee_frames:
        f = model.frames[fid]
        f.placement = pin.SE3(pin.rpy.rpyToMatrix(*rng.normal(size=3)),
                              f.placement.translation + rng.normal(scale=0.05, size=3))
        model.frames[fid] = f
    layer = ImpedanceLayer(model, plant_free.layout, np.zeros((12, 18)), np.zeros(18), M, D, K, dt=1e-3)
    layer.q[:] = plant_free.home_qpos[plant_free.pin_from_mj_q] + rng.normal(scale=0.3, size=layer.q.size)
    layer.v[:] = rng.normal(scale=0.5, size=layer.v.size)
    layer.step(np.zeros((2, 6)), np.zeros(14))
    ref = model.createData()
    pin.forwardKinematics(model, ref, layer.q, layer.v, layer.impedance_data.a_fk)
    pin.computeJointJacobians(model, ref)
    drift = layer.z[layer.zb.drift].reshape(-1, 6)
    for i, fid in enumerate(plant_free.layout.ee_frames):
        np.testing.assert_allclose(layer.impedance_data.H[i], pin.updateFramePlacement(model, ref, fid).homogeneous[:3],
                                   rtol=0, atol=1e-15)
        np.testing.assert_allclose(drift[i], pin.getFrameClassicalAcceleration(model, ref, fid, pin.LOCAL_WORLD_ALIGNED)
                                   .vector, rtol=0, atol=1e-14)


def test_external_input_equal_to_the_gain_gives_the_gains_torques(plant_bar):
    """A layer with input="external" fed u = −K (x − x_e) computed in numpy each step, and the layer with K compiled
    into G, side by side for 300 steps of a closed loop in MuJoCo: the same torques, u and ξ_d to 1e-12 (only the
    order of the sums differs), and an external u that is not the gain's gives other torques."""
    rng = np.random.default_rng(13)
    n = plant_bar.n_robots
    gain = rng.normal(scale=0.3, size=(6 * n, 9 * n))
    x_e = rng.normal(scale=0.01, size=9 * n)
    m = plant_bar.model
    d = mujoco.MjData(m)
    d.qpos[:] = plant_bar.home_qpos
    mujoco.mj_forward(m, d)
    x_e = np.tile(np.concatenate([d.site_xpos[plant_bar.ee_site_ids[0]]] * 2 + [np.zeros(3)]), n) + x_e
    fixed = _layer(plant_bar, gain, x_e)
    ext = ImpedanceLayer(plant_bar.pin_model, plant_bar.layout, None, x_e, M, D, K, payload_mass=plant_bar.payload_mass,
                         dt=1e-3, edges=np.array([[0, 1]]), input="external")
    assert ext.u_in.shape == (n, 6) and fixed.u_in is None
    sens_idx = np.concatenate([plant_bar.force_adr, plant_bar.torque_adr], axis=1)
    tau_f, tau_x = np.zeros(7 * n), np.zeros(7 * n)
    worst = 0.0
    for _ in range(300):
        for layer in (fixed, ext):
            d.qpos.take(plant_bar.pin_from_mj_q, out=layer.q)
            d.qvel.take(plant_bar.pin_from_mj_v, out=layer.v)
        sens = d.sensordata[sens_idx.ravel()].reshape(n, 6)
        fixed.step(sens, tau_f)
        ext.compute_kinematics()  # x_i = [ξ_d ; ξ ; ξ̇] of this step (ξ_d = ξ at k = 0), then u, then the step
        x = np.concatenate([np.concatenate([ext.xi_d[i], ext.xi[i], ext.xi_dot[i]]) for i in range(n)])
        ext.u_in[:] = (-gain @ (x - x_e)).reshape(n, 6)
        ext.step(sens, tau_x)
        worst = max(worst, float(np.abs(tau_x - tau_f).max() / max(1.0, np.abs(tau_f).max())))
        np.testing.assert_allclose(ext.u, fixed.u, rtol=1e-12, atol=1e-12)
        d.ctrl[plant_bar.arm_actuators] = tau_f
        mujoco.mj_step(m, d)
        fixed.advance()
        ext.advance()
    assert worst <= 1e-12, worst
    np.testing.assert_allclose(ext.xi_d, fixed.xi_d, rtol=0, atol=1e-12)
    for layer in (fixed, ext):
        d.qpos.take(plant_bar.pin_from_mj_q, out=layer.q)
        d.qvel.take(plant_bar.pin_from_mj_v, out=layer.v)
    fixed.step(sens, tau_f)
    ext.compute_kinematics()
    x = np.concatenate([np.concatenate([ext.xi_d[i], ext.xi[i], ext.xi_dot[i]]) for i in range(n)])
    ext.u_in[:] = (-gain @ (x - x_e)).reshape(n, 6) + 0.1
    ext.step(sens, tau_x)
    assert np.abs(tau_x - tau_f).max() > 1e-3


def test_bound_state_gathers_what_the_caller_would_write(plant_bar):
    """bind_state: the step gathers q, v from MuJoCo's qpos, qvel itself; the torques are those of a layer whose
    q, v were written by the caller (bit for bit)."""
    m = plant_bar.model
    d = mujoco.MjData(m)
    d.qpos[:] = plant_bar.home_qpos
    d.qvel[:] = np.random.default_rng(14).normal(scale=0.1, size=m.nv)
    mujoco.mj_forward(m, d)
    a, b = _layer(plant_bar), _layer(plant_bar)
    b.bind_state(d.qpos, d.qvel, plant_bar.pin_from_mj_q, plant_bar.pin_from_mj_v)
    d.qpos.take(plant_bar.pin_from_mj_q, out=a.q)
    d.qvel.take(plant_bar.pin_from_mj_v, out=a.v)
    ta, tb = np.zeros(14), np.zeros(14)
    a.step(np.zeros((2, 6)), ta)
    b.step(np.zeros((2, 6)), tb)
    np.testing.assert_array_equal(ta, tb)
    np.testing.assert_array_equal(a.q, b.q)


def _torques_with_posture_gains(plant, null_stiffness, null_damping, q, v):
    """Unclipped torques (ΣJ_k,) of one step at (q, v) with the given posture gains (u = 0, no sensor reading)."""
    layer = ImpedanceLayer(plant.pin_model, plant.layout, np.zeros((12, 18)), np.zeros(18), M, D, K, dt=1e-3,
                           gains=ImpedanceGains(null_stiffness=null_stiffness, null_damping=null_damping))
    layer.impedance_data.lim[:] = 1e9
    layer.impedance_data.inv_lim[:] = 1e-9
    layer.q[:], layer.v[:] = q, v
    out = np.zeros(plant.layout.n_joints)
    layer.step(np.zeros((2, 6)), out)
    return out


def test_the_six_joint_arm_has_no_posture_term_and_the_seven_joint_arm_keeps_it(plant_mixed):
    """UR5 + Panda, away from home and moving: changing the posture gains (k_n 25 → 400 /s², d_n 10 → 60 /s) leaves
    the UR5's torques as they were (J square: J⁺ J = I, the posture acceleration cancels; to round-off) and changes
    the Panda's by newton-metres (its null space takes it). A layer that mixed the arms' blocks, or a 6-joint arm
    whose null-space projector were not exactly zero, would fail the first assertion."""
    plant = plant_mixed
    assert plant.layout.joint_counts == (6, 7)
    rng = np.random.default_rng(11)
    q = plant.home_qpos[plant.pin_from_mj_q] + rng.normal(scale=0.15, size=plant.pin_model.nq)
    v = rng.normal(scale=0.3, size=plant.pin_model.nv)
    a = _torques_with_posture_gains(plant, 25.0, 10.0, q, v)
    b = _torques_with_posture_gains(plant, 400.0, 60.0, q, v)
    ur5, panda = plant.layout.arm_slices
    assert np.abs(b[ur5] - a[ur5]).max() < 1e-9 * max(1.0, np.abs(a[ur5]).max())
    assert np.abs(b[panda] - a[panda]).max() > 0.5


def test_gravity_is_the_scenes(plant_bar):
    """g comes from the scene's MJCF (MuJoCo's option), set into Pinocchio's model and read by the layer from it:
    no constant of ours (a scene with another g would be obeyed by both engines and the law)."""
    # (exact: each is a copy of the last, no arithmetic between them, so on any CPU)
    np.testing.assert_array_equal(plant_bar.gravity, plant_bar.model.opt.gravity)
    np.testing.assert_array_equal(np.array(plant_bar.pin_model.gravity.linear), plant_bar.gravity)
    moon = plant_bar.pin_model.copy()
    moon.gravity = pin.Motion(np.array([0.0, 0.0, -1.62]), np.zeros(3))
    layer = ImpedanceLayer(moon, plant_bar.layout, np.zeros((12, 18)), np.zeros(18), M, D, K, dt=1e-3)
    np.testing.assert_array_equal(layer.impedance_model.gravity, [0.0, 0.0, -1.62])
