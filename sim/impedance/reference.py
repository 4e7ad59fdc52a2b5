"""A plain, arm-by-arm implementation of the impedance law of :mod:`sim.impedance`, for the tests (slow).

It follows the docstring of :mod:`sim.impedance` line by line with general numpy (explicit mass matrix, pseudo-inverse
per arm, np.linalg.solve), so that the fused implementation can be compared with it to round-off.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from sim.impedance.layer import ArmLayout, ImpedanceGains


def reference_wrench(layout: ArmLayout, sensor: np.ndarray, grip_rotation: np.ndarray) -> np.ndarray:
    """W_i (N, 6) at the grip points, world frame, from the sensors' site-frame [f ; m] (N, 6) (np.cross, per arm)."""
    out = []
    for i in range(len(sensor)):
        r = grip_rotation[i] @ layout.sensor_rotation[i]  # sensor frame → world
        f, m = sensor[i, :3], sensor[i, 3:]
        out.append(np.concatenate([r @ f, r @ (m + np.cross(layout.sensor_offset[i], f))]))
    return np.array(out)


def reference_torques(model: pin.Model, layout: ArmLayout, q: np.ndarray, v: np.ndarray, platform_acc: np.ndarray,
                      xi_d: np.ndarray, xi_dot_d: np.ndarray, f_d: np.ndarray, wrench: np.ndarray, acc: np.ndarray,
                      yaw: float | np.ndarray, yaw_rate: float | np.ndarray, M: np.ndarray, D: np.ndarray, Kimp: np.ndarray,
                      payload_mass: float, gains: ImpedanceGains) -> np.ndarray:
    """The same law as :class:`ImpedanceLayer`, arm by arm with plain numpy (slow; for the tests). Unclipped τ
    (ΣJ_k,), robot-major; arm k's joints are ``layout.arm_slices[k]`` (6 or 7 of them: with 6, J is square and
    J⁺ J = I, so the posture term drops out).

    ``wrench`` (N, 6): W_i at the grip point, world frame (force, moment), everything beyond the sensor;
    ``acc`` (N, 3): the grip points' acceleration during the step of the readings [m/s²]; ``platform_acc`` (3B,)
    the bases' accelerations; ``yaw`` [rad], ``yaw_rate`` [rad/s]: each base's (B,) (a float: one base), arm i
    holding its orientation relative to the yaw of its base ``layout.arm_base[i]``.
    """
    data = model.createData()
    g = np.array(model.gravity.linear)  # [m/s²] the model's gravity
    a0 = np.zeros(model.nv)
    a0[layout.platform_v_index] = platform_acc
    tau_id = pin.rnea(model, data, q, v, a0).copy()
    Mfull = pin.crba(model, data, q).copy()
    Mfull = np.triu(Mfull) + np.triu(Mfull, 1).T
    pin.forwardKinematics(model, data, q, v, a0)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    yaws = np.broadcast_to(np.asarray(yaw, float), (layout.n_bases,))
    rates = np.broadcast_to(np.asarray(yaw_rate, float), (layout.n_bases,))
    out = []
    for i, fid in enumerate(layout.ee_frames):
        arm = layout.arm_slices[i]
        base = int(layout.arm_base[i])
        c, s = np.cos(yaws[base]), np.sin(yaws[base])
        rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        idx = np.asarray(layout.v_index[arm])
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        twist = J @ v
        drift = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED).vector
        pose = data.oMf[fid]
        carried = float(layout.tool_mass[i] + layout.grip_mass[i])
        f_obj = wrench[i, :3] + carried * (g - acc[i])  # the force on the object
        f = f_obj + payload_mass / len(layout.ee_frames) * g
        a_lin = np.linalg.solve(M, f_d[i] - f - D @ (twist[:3] - xi_dot_d[i]) - Kimp @ (pose.translation - xi_d[i]))
        E = pose.rotation @ (rz @ layout.home_rotation[i]).T
        phi = 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
        alpha = -gains.rot_stiffness * phi - gains.rot_damping * (twist[3:] - np.array([0.0, 0.0, rates[base]]))
        Ja = J[:, idx]
        qa = q[np.asarray(layout.q_index[arm])]
        qdd0 = gains.null_stiffness * (np.asarray(layout.q_home[arm]) - qa) - gains.null_damping * v[idx]
        qdd = np.linalg.pinv(Ja) @ (np.concatenate([a_lin, alpha]) - drift - Ja @ qdd0) + qdd0
        friction = np.asarray(model.damping)[idx] * v[idx]
        out.append(Mfull[np.ix_(idx, idx)] @ qdd + tau_id[idx] + friction + Ja.T @ wrench[i])
    return np.concatenate(out)
