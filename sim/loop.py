"""The 1 kHz loop: a designed gain drives impedance-controlled arms on a following platform in a MuJoCo scene.

Each 1 ms step (``mj_step``, implicitfast): read qpos/qvel → Pinocchio (one rnea, one crba, the grip-point Jacobians)
→ x = per robot [ξ_d ; ξ ; ξ̇] → u = −K (x − x_e) = [ξ̇_d ; f_d] → impedance torques and the platform's velocity
command → step. ξ_d starts at ξ (Assumption 2) and is integrated by the controller with explicit Euler at the physics
step, ξ_d ← ξ_d + Δt ξ̇_d. The wrist sensors are MuJoCo's, one step old (computed inside the previous ``mj_step``).

Abnormal ends never lose data: :func:`run_simulation` returns a :class:`SimResult` whose ``stop_reason`` is one of
:data:`STOP_REASONS` and whose record holds every row up to the stop; ``SimResult.failed`` says whether it was
abnormal (``coopsim simulate`` then writes the files and exits with status 3). The checks (finite torques, MuJoCo's
warning counters, arm joints inside their range, |ξ_i − ξ_d,i| within the bound, settling) run at every recorded row.
"""

from __future__ import annotations

import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from controller.atomic import write_json_atomic
from controller.errors import ConfigError, SimulationError
from sim.design_check import check_design, initial_offset
from sim.frame_map import fit_frame_map
from sim.impedance import ImpedanceGains, ImpedanceLayer
from sim.plant import Plant, build_plant
from sim.platform import PlatformFollower, PlatformHome
from sim.record import BodyPoses, RunBuffer, RunRecord, describe_body_shapes, save_run_npz, write_run_rrd
from sim.summary import summarize

SCENES = ("bar", "free")
GAINS = ("relaxed", "lqr")
#: stop reason → abnormal?
STOP_REASONS = {
    "duration": False,  # ran the whole duration
    "settled": False,  # every robot within settle_tol of its goal and at rest
    "non_finite": True,  # NaN/Inf in the commanded torques or the state
    "mujoco_warning": True,  # MuJoCo raised a warning (e.g. it diverged and reset its data)
    "joint_limit": True,  # an arm joint reached its range
    "tracking_error": True,  # |ξ_i − ξ_d,i| exceeded max_tracking_error
    "singular": True,  # the grip-point Jacobians lost rank
}


@dataclass(frozen=True)
class SimConfig:
    """One run: which scene, which gain of the design, which initial condition, how long, how to record.

    ``settle_speed`` [m/s] is the 'at rest' bound of the settling test; ``platform_gain`` [1/s] the platform's P gain;
    ``ramp_time`` [s] > 0 blends u in smoothly (u · s(t/ramp), s a smoothstep), OFF (0) for the paper's experiment.
    """

    scene: str = "bar"
    gain: str = "relaxed"
    ic: int = 0
    duration: float = 60.0
    record_every: int = 10
    stop_when_settled: bool = True
    settle_tol: float = 0.01
    settle_speed: float = 0.002
    max_tracking_error: float = 0.25
    ramp_time: float = 0.0
    platform_gain: float = 8.0
    impedance: ImpedanceGains = field(default_factory=ImpedanceGains)

    def __post_init__(self) -> None:
        if self.scene not in SCENES:
            raise ConfigError(f"unknown scene {self.scene!r}; expected one of {', '.join(SCENES)}")
        if self.gain not in GAINS:
            raise ConfigError(f"unknown gain {self.gain!r}; expected one of {', '.join(GAINS)}")
        if isinstance(self.ic, bool) or not isinstance(self.ic, int | np.integer) or self.ic < 0:
            raise ConfigError(f"ic must be a row index >= 0 of the design's x0; received {self.ic!r}")
        if isinstance(self.record_every, bool) or not isinstance(self.record_every, int | np.integer) \
                or self.record_every < 1:
            raise ConfigError(f"record_every must be an integer >= 1 [steps]; received {self.record_every!r}")
        for name in ("duration", "settle_tol", "settle_speed", "max_tracking_error", "platform_gain"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"SimConfig.{name} must be a finite number > 0; received {value!r}")
        if not (math.isfinite(self.ramp_time) and self.ramp_time >= 0):
            raise ConfigError(f"SimConfig.ramp_time must be >= 0 [s]; received {self.ramp_time!r}")


@dataclass(frozen=True)
class SimResult:
    """A run: its record (rows every ``record_every`` steps), body poses for the 3-D view, summary, stop reason."""

    record: RunRecord
    poses: BodyPoses
    summary: dict[str, Any]
    stop_reason: str
    config: SimConfig
    shapes: tuple = ()

    @property
    def failed(self) -> bool:
        return STOP_REASONS[self.stop_reason]


@functools.lru_cache(maxsize=4)
def load_plant(scene: str) -> Plant:
    """The :class:`Plant` of a committed scene, built once per process (scene files are read-only at run time)."""
    return build_plant(scene)


def run_simulation(design: Any, config: SimConfig, *, progress: Callable[[float], None] | None = None,
                   plant: Plant | None = None) -> SimResult:
    """Run ``config.gain`` of ``design`` in ``config.scene`` from ``design.x0[config.ic]``.

    ``design`` has the fields of ``controller.io.Design`` (K, K_lqr, x_e, x0, edges, imp_M, imp_D, imp_K,
    n_robots). ``plant`` overrides the scene (tests use small or private scenes). ``progress`` is called with the
    fraction of ``duration`` done, about 100 times. Bad input raises :class:`ConfigError`; failures in the run are
    reported through ``stop_reason`` with the data so far.
    """
    if plant is None:
        plant = load_plant(config.scene)
    check_design(design, plant.n_robots, config.ic)
    return _Run(design, config, plant).execute(progress)


class _Run:
    """The state of one run; :meth:`execute` is the hot loop."""

    def __init__(self, design: Any, config: SimConfig, plant: Plant) -> None:
        self.config, self.plant = config, plant
        m = plant.model
        self.dt = float(m.opt.timestep)
        self.data = d = mujoco.MjData(m)
        d.qpos[:] = plant.home_qpos
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        xi_home = d.site_xpos[plant.ee_site_ids].copy()
        home = PlatformHome.from_poses(d.qpos[plant.platform_qpos], xi_home, edge=tuple(design.edges[0]))
        fmap = fit_frame_map(np.asarray(design.x0)[0], xi_home)
        shift = fmap.R @ initial_offset(design, config.ic)
        if abs(shift[2]) > 1e-9:
            raise ConfigError(f"initial condition {config.ic} moves the formation vertically by {shift[2]:.4f} m; "
                              "only horizontal shifts can be made by moving the platform")
        d.qpos[plant.platform_qpos[:2]] += shift[:2]  # the object hangs from the arms: it moves along
        mujoco.mj_forward(m, d)
        K = np.asarray(design.K if config.gain == "relaxed" else design.K_lqr, float)
        self.K_sim = np.ascontiguousarray(fmap.gain_to_sim(K))
        self.x_e = fmap.state_to_sim(np.asarray(design.x_e, float))
        self.goal = self.x_e.reshape(-1, 3, 3)[:, 1, :].copy()
        self.edges = np.asarray(design.edges, int).reshape(-1, 2)
        self.layer = ImpedanceLayer(plant.pin_model, plant.layout, np.asarray(design.imp_M, float),
                                    np.asarray(design.imp_D, float), np.asarray(design.imp_K, float),
                                    payload_mass=plant.payload_mass, gains=config.impedance)
        self.follower = PlatformFollower(home, gain=config.platform_gain, edge=tuple(self.edges[0]))
        self.fmap = fmap

    def execute(self, progress: Callable[[float], None] | None) -> SimResult:
        cfg, plant, m, d, layer = self.config, self.plant, self.plant.model, self.data, self.layer
        n, dt = plant.n_robots, self.dt
        n_steps = int(round(cfg.duration / dt))
        every = cfg.record_every
        capacity = n_steps // every + 2
        buf = RunBuffer(capacity, n, len(self.edges), m.nq, plant.layout.n_arm_joints)
        body_ids = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in plant.drawn_bodies])
        pose_pos = np.zeros((capacity, len(body_ids), 3))
        pose_quat = np.zeros((capacity, len(body_ids), 4))

        # --- views and buffers used in the hot path --------------------------------------------------------
        qpos, qvel, ctrl, sensordata, site_xmat = d.qpos, d.qvel, d.ctrl, d.sensordata, d.site_xmat
        q_pin = np.zeros(plant.pin_model.nq)
        v_pin = np.zeros(plant.pin_model.nv)
        q_map, v_map = plant.pin_from_mj_q, plant.pin_from_mj_v
        p_qpos, p_qvel = plant.platform_qpos, plant.platform_qvel
        arm_act, plat_act = plant.arm_actuators, plant.platform_actuators
        sens_idx = np.concatenate([plant.force_adr, plant.torque_adr])  # (2N, 3)
        sens_raw = np.zeros((2 * n, 3))
        sens_world = np.zeros((2, n, 3, 1))
        sens_site = plant.sensor_site_ids
        rot_s = np.zeros((n, 3, 3))
        x = np.zeros((n, 3, 3))  # per robot [ξ_d, ξ, ξ̇]
        x_flat = x.reshape(-1)
        x_e, K_sim = self.x_e, self.K_sim
        dx = np.zeros(9 * n)
        u = np.zeros(6 * n)
        u_r = u.reshape(n, 6)
        xi_d = x[:, 0, :]
        v_plat_prev = np.zeros(3)
        a_plat = np.zeros(3)
        ei, ej = self.edges[:, 0], self.edges[:, 1]
        k_ax = float(m.jnt_stiffness[m.dof_jntid[plant.axial_dof]]) if plant.axial_dof >= 0 else 0.0
        axial_dof = plant.axial_dof
        rest = None
        peak_axial = peak_true = sumsq_axial = sumsq_true = 0.0
        max_form_err = 0.0
        lo, hi = plant.joint_range[:, 0], plant.joint_range[:, 1]
        ramp = cfg.ramp_time
        goal = self.goal
        stop_reason = "duration"
        row = 0
        k = 0
        progress_every = max(1, n_steps // 100)
        wall0 = time.perf_counter()

        for k in range(n_steps + 1):
            t = k * dt
            np.take(qpos, q_map, out=q_pin)
            np.take(qvel, v_map, out=v_pin)
            v_plat = qvel[p_qvel]
            if k:
                np.subtract(v_plat, v_plat_prev, out=a_plat)
                a_plat *= 1.0 / dt
            v_plat_prev[:] = v_plat
            st = layer.update(q_pin, v_pin, a_plat)
            if k == 0:
                xi_d[:] = st.xi  # Assumption 2: ξ_d(0) = ξ(0)
                d0 = st.xi[ej] - st.xi[ei]
                rest = np.sqrt(np.einsum("ek,ek->e", d0, d0))
            x[:, 1, :] = st.xi
            x[:, 2, :] = st.xi_dot
            np.subtract(x_e, x_flat, out=dx)
            np.matmul(K_sim, dx, out=u)  # u = −K (x − x_e)
            if ramp and t < ramp:
                s = t / ramp
                u *= s * s * (3.0 - 2.0 * s)
            # wrist sensors (one step old) to the world frame
            np.take(sensordata, sens_idx, out=sens_raw)
            np.take(site_xmat, sens_site, axis=0, out=rot_s.reshape(n, 9))
            np.matmul(rot_s, sens_raw.reshape(2, n, 3, 1), out=sens_world)
            f_star = layer.set_wrist_wrenches(sens_world[0, :, :, 0], sens_world[1, :, :, 0])
            xi_dot_d = u_r[:, :3]
            try:
                tau = layer.torques(xi_d, xi_dot_d, u_r[:, 3:], qpos[p_qpos[2]], qvel[p_qvel[2]])
            except SimulationError:
                stop_reason = "singular"
                break
            cmd = self.follower.compute_command(qpos[p_qpos], xi_d, xi_dot_d)
            # internal force along each edge at the full rate (eqs. 6, 8): ½ (f*_j − f*_i)·e_ij, + = stretch
            e_vec = st.xi[ej] - st.xi[ei]
            dist = np.sqrt(np.einsum("ek,ek->e", e_vec, e_vec))
            f_ax = 0.5 * np.einsum("ek,ek->e", f_star[ej] - f_star[ei], e_vec) / dist
            fa = float(np.abs(f_ax).max())
            peak_axial = max(peak_axial, fa)
            sumsq_axial += fa * fa
            ferr = float(np.abs(dist - rest).max())
            max_form_err = max(max_form_err, ferr)
            f_true = -float(d.qfrc_passive[axial_dof]) if axial_dof >= 0 else math.nan
            if axial_dof >= 0:
                peak_true = max(peak_true, abs(f_true))
                sumsq_true += f_true * f_true

            if k % every == 0:
                if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(q_pin))):
                    stop_reason = "non_finite"
                    break
                if d.warning.number.any():
                    stop_reason = "mujoco_warning"
                    break
                q_arm = st.q_arm
                if np.any(q_arm <= lo) or np.any(q_arm >= hi):
                    stop_reason = "joint_limit"
                    break
                err = x[:, 1, :] - xi_d
                if float(np.einsum("ik,ik->i", err, err).max()) > cfg.max_tracking_error**2:
                    stop_reason = "tracking_error"
                    break
                buf.t[row] = t
                buf.xi[row] = st.xi
                buf.xi_d[row] = xi_d
                buf.xi_dot[row] = st.xi_dot
                buf.u[row] = u_r
                buf.f_int[row] = f_star - f_star.mean(axis=0)
                buf.f_axial[row] = f_ax
                buf.f_axial_true[row] = f_true
                buf.distance[row] = dist
                buf.q[row] = qpos
                buf.tau[row] = tau.reshape(n, -1)
                buf.platform[row] = qpos[p_qpos]
                row += 1
                if cfg.stop_when_settled and k:
                    g = st.xi - goal
                    if float(np.einsum("ik,ik->i", g, g).max()) <= cfg.settle_tol**2 and \
                            float(np.einsum("ik,ik->i", st.xi_dot, st.xi_dot).max()) <= cfg.settle_speed**2:
                        stop_reason = "settled"
                        # poses of this row below, then stop
                if progress is not None and k % progress_every < every:
                    progress(k / n_steps)
            if k == n_steps:
                if (k % every == 0) and row:
                    pose_pos[row - 1] = d.xpos[body_ids]
                    pose_quat[row - 1] = d.xquat[body_ids]
                break
            ctrl[arm_act] = tau
            ctrl[plat_act] = cmd
            mujoco.mj_step(m, d)
            np.add(xi_d, dt * xi_dot_d, out=xi_d)
            if k % every == 0:  # the poses of row−1 (state t_k): mj_step's forward pass computed them
                pose_pos[row - 1] = d.xpos[body_ids]
                pose_quat[row - 1] = d.xquat[body_ids]
            if stop_reason == "settled":
                break
        wall = time.perf_counter() - wall0
        if progress is not None:
            progress(min(1.0, k / max(n_steps, 1)))
        n_run = k  # steps taken
        record = buf.finish(row, edges=self.edges, rest_length=rest if rest is not None else np.zeros(len(self.edges)))
        poses = BodyPoses(t=record.t.copy(), names=plant.drawn_bodies, xpos=pose_pos[:row].copy(),
                          xquat=pose_quat[:row].copy())
        stats = {
            "steps": n_run, "wall_time": wall, "peak_axial": peak_axial, "rms_axial": math.sqrt(sumsq_axial / max(n_run, 1)),
            "peak_axial_true": peak_true if axial_dof >= 0 else math.nan,
            "rms_axial_true": math.sqrt(sumsq_true / max(n_run, 1)) if axial_dof >= 0 else math.nan,
            "max_formation_error": max_form_err, "clip_count": layer.clip_count, "clip_steps": layer.clip_steps,
            "k_axial": k_ax,
        }
        summary = summarize(record, self.goal, stats, cfg, stop_reason, STOP_REASONS[stop_reason], plant.joint_range,
                            plant.arm_qpos, plant.layout.torque_limit)
        shapes = tuple(describe_body_shapes(m, plant.drawn_bodies))
        return SimResult(record=record, poses=poses, summary=summary, stop_reason=stop_reason, config=cfg,
                         shapes=shapes)


def write_run(out_dir: str | Path, result: SimResult, *, rrd_name: str = "run.rrd") -> None:
    """Write ``run.npz``, ``rrd_name`` and ``summary.json`` into ``out_dir`` (each atomically)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    save_run_npz(out / "run.npz", result.record)
    write_run_rrd(out / rrd_name, result.record, shapes=result.shapes, poses=result.poses,
                  recording_id=f"coopsim-{result.config.scene}-{result.config.gain}-ic{result.config.ic}")
    write_json_atomic(out / "summary.json", result.summary)
