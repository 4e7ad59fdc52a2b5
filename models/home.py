"""The ``home`` keyframe: the arms' posture by numerical IK, and the joint torques that hold it statically.

Both work on a compiled MuJoCo model, so that the keyframe is solved on exactly the model written to the file.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import mujoco
import numpy as np

from coopsim.errors import ConfigError

IK_TOLERANCE = 1e-12
"""Stop when the pose error (position [m] and rotation [rad]) is below this."""
IK_MAX_ITERATIONS = 500
POSTURE_GAIN = 0.3
"""Fraction of the posture error corrected per IK step, in the task's null space."""
MAX_STEP = 0.2
"""Largest joint change per IK step [rad]: keeps the Newton steps in the region where they converge."""


@dataclass(frozen=True)
class Closure:
    """One connect equality tying the object (``site1``) to arm ``arm``'s grip body (``site2``)."""

    eq_id: int
    arm: int
    """0-based arm index."""
    site1: int
    site2: int


def _rotation_error(R_target: np.ndarray, R: np.ndarray) -> np.ndarray:
    """ω [rad] in the world frame with exp(ω) R = R_target."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, (R_target @ R.T).reshape(-1))
    omega = np.zeros(3)
    mujoco.mju_quat2Vel(omega, quat, 1.0)
    return omega


def solve_arm_ik(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    qpos_adr: np.ndarray,
    dof_adr: np.ndarray,
    site_id: int,
    p_target: np.ndarray,
    R_target: np.ndarray,
    q_preferred: np.ndarray,
) -> np.ndarray:
    """Arm joint angles [rad] putting ``site_id`` at (p_target, R_target), nearest to ``q_preferred``.

    Newton steps on the 6-D pose error, dq = J⁺ e + (I − J⁺ J) γ (q_pref − q), from q_pref; every other joint stays
    at ``data.qpos``. Raises ConfigError if it does not converge (a grip point out of reach).
    """
    q = q_preferred.astype(float).copy()
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for _ in range(IK_MAX_ITERATIONS):
        data.qpos[qpos_adr] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        error = np.concatenate(
            [
                p_target - data.site_xpos[site_id],
                _rotation_error(R_target, data.site_xmat[site_id].reshape(3, 3)),
            ]
        )
        if np.linalg.norm(error) < IK_TOLERANCE:
            return q
        mujoco.mj_jacSite(model, data, jacp, jacr, site_id)
        J = np.vstack([jacp[:, dof_adr], jacr[:, dof_adr]])
        J_pinv = np.linalg.pinv(J)
        dq = J_pinv @ error + (np.eye(len(q)) - J_pinv @ J) @ (POSTURE_GAIN * (q_preferred - q))
        q = q + dq * min(1.0, MAX_STEP / np.abs(dq).max())
    raise ConfigError(
        f"IK for site {model.site(site_id).name!r} did not converge: pose error "
        f"{np.linalg.norm(error):.3g} after {IK_MAX_ITERATIONS} iterations: is the grip point "
        f"{p_target} within the arm's reach?"
    )


def compute_grip_shares(grips: np.ndarray, com: np.ndarray, weight: float) -> np.ndarray:
    """Vertical force [N] each grip point carries so that the object hangs in equilibrium without internal force.

    Least-norm solution of Σ w_k = W and Σ w_k (x_k, y_k) = W (x_c, y_c) (forces and moments about the vertical
    through the origin): W/2 each for a bar held at its ends, W/3 each for a triangle held at its corners.
    """
    A = np.vstack([np.ones(len(grips)), grips[:, 0], grips[:, 1]])
    b = weight * np.array([1.0, com[0], com[1]])
    return np.linalg.lstsq(A, b, rcond=None)[0]


def compute_holding_qfrc(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    object_body: int | None,
    ee_site_ids: np.ndarray,
    closures: list[Closure],
) -> np.ndarray:
    """Generalised force τ [N·m or N] (nv) holding the current configuration at rest, object weight shared.

    At rest M q̈ = τ − c + Jᵀλ = 0, so τ = c − Σ J_eqᵀ λ_eq, with c = ``qfrc_bias`` and λ_eq = w_k/2 upward
    (``compute_grip_shares``) on each of the two connects at arm k ≥ 2; arm 1 carries the rest through the tree.
    On the passive joints (the object's hinges and axial slide) τ comes out zero: that is the no-internal-force
    condition, and a test checks it. Needs ``mj_forward`` (or kinematics, com and bias) done on ``data``.
    """
    qfrc = data.qfrc_bias.copy()
    if object_body is None or not closures:
        return qfrc
    up = -np.asarray(model.opt.gravity) / np.linalg.norm(model.opt.gravity)
    weight = model.body_subtreemass[object_body] * np.linalg.norm(model.opt.gravity)
    shares = compute_grip_shares(data.site_xpos[ee_site_ids], data.subtree_com[object_body], weight)
    per_arm = Counter(closure.arm for closure in closures)
    jac1, jac2 = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for closure in closures:
        mujoco.mj_jacSite(model, data, jac1, None, closure.site1)
        mujoco.mj_jacSite(model, data, jac2, None, closure.site2)
        force = up * shares[closure.arm] / per_arm[closure.arm]
        qfrc -= (jac1 - jac2).T @ force
    return qfrc


def find_closures(model: mujoco.MjModel) -> list[Closure]:
    """The object's connect equalities, named ``{obj}_armK_connect_{a,b}``, in model order."""
    closures = []
    for eq_id in range(model.neq):
        name = model.equality(eq_id).name
        if model.eq_type[eq_id] == mujoco.mjtEq.mjEQ_CONNECT and "_connect_" in name:
            arm = int(name.split("_arm")[1].split("_")[0]) - 1
            closures.append(Closure(eq_id, arm, int(model.eq_obj1id[eq_id]), int(model.eq_obj2id[eq_id])))
    return closures


def find_arm_addresses(model: mujoco.MjModel, k: int, n_joints: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """(qpos addresses, dof addresses) of arm k's joints ``arm{k+1}_j1..``, k 0-based."""
    joints = [model.joint(f"arm{k + 1}_j{i}") for i in range(1, n_joints + 1)]
    return np.array([int(j.qposadr[0]) for j in joints]), np.array([int(j.dofadr[0]) for j in joints])
