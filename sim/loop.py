"""The 1 kHz loop: a designed gain drives impedance-controlled arms on a following platform in a MuJoCo scene.

Each 1 ms step (``mj_step``, implicitfast): read qpos/qvel → the impedance layer (:mod:`sim.impedance`: Pinocchio's
kinematics with the platform's acceleration, x = per robot [ξ_d ; ξ ; ξ̇], u = −K (x − x_e) = [ξ̇_d ; f_d], the
impedance torques by one rnea) → the platform's velocity command (:mod:`sim.platform`) → step. ξ_d starts at ξ
(Assumption 2) and is integrated by the controller with explicit Euler at the physics step, ξ_d ← ξ_d + Δt ξ̇_d.
The wrist sensors are MuJoCo's, one step old (computed inside the previous ``mj_step``); the ground truth of the
force along the bar is the ``bar_axial`` spring-damper force of the same instant (−qfrc_passive).

Every step stores each formation edge's force difference and length, so peak and RMS internal force are taken at the
full 1 kHz after the loop; rows (``run.npz``) are recorded every ``record_every`` steps, and at the last step, into
buffers that grow in chunks (:mod:`sim.recorder`: memory follows the run, not its bound).

The step core has four seams (:class:`_Seams`) — the controller's sensor reading, the torques' way to the motors, the
platform command's way to the servo, hooks before and after ``mj_step`` (dm_control's before_step / after_step) —
where the imperfections of :mod:`sim.imperfections` act; each is None unless one is active, so the ideal run takes
exactly the path it took before they existed. Every random draw of a run comes from one ``numpy.random.Generator``
seeded with ``SimConfig.seed``.

Abnormal ends never lose data: :func:`run_simulation` returns a :class:`SimResult` whose ``stop_reason`` is one of
:data:`STOP_REASONS` and whose record holds every row up to the stop (Ctrl-C included: ``interrupted``);
``SimResult.failed`` says whether it was abnormal (``coopsim simulate`` then writes the files and exits with status 3,
or 130 when interrupted). The checks (no NaN/Inf in the state, readings and commands, MuJoCo's warning counters, arm
joints inside their range, |ξ_i − ξ_d,i| within the bound, settling) run every :data:`CHECK_EVERY` steps (10 ms),
whatever ``record_every`` is; bad input raises :class:`ConfigError` before the run.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from controller.io import select_gain
from coopsim.checks import check_number
from coopsim.errors import ConfigError
from models.layout import SceneLayout
from sim.design_check import check_design, initial_offset
from sim.forces import compute_edge_axial_force, compute_internal_forces
from sim.frame_map import fit_frame_map
from sim.impedance import ImpedanceGains, ImpedanceLayer, compute_object_force, contiguous_slice
from sim.imperfections import Imperfections, perturb_link_masses
from sim.plant import Plant, build_plant
from sim.platform import PlatformFollower, PlatformHome, compute_heading_weights
from sim.record import BodyPoses, RunRecord, describe_body_shapes
from sim.recorder import GrowingArray, RowBuffer
from sim.scene import load_scene
from sim.seams import apply_friction, build_seams
from sim.summary import summarize

GAINS = ("relaxed", "lqr")
"""The gains every design holds (``controller.io.Design.gains``; a design may hold more, e.g. ``decentralised``)."""
#: stop reason → abnormal?
STOP_REASONS = {
    "duration": False,  # ran the whole duration
    "settled": False,  # every robot within settle_tol of its goal and at rest
    "non_finite": True,  # NaN/Inf in the commanded torques or the state
    "mujoco_warning": True,  # MuJoCo raised a warning (e.g. it diverged and reset its data)
    "joint_limit": True,  # an arm joint reached its range
    "tracking_error": True,  # |ξ_i − ξ_d,i| exceeded max_tracking_error
    "singular": True,  # the grip-point Jacobians lost rank
    "interrupted": True,  # Ctrl-C (KeyboardInterrupt): the data up to the interrupt is kept
}
CHECK_EVERY = 10
"""The safety checks and the settling test run every this many steps (10 ms), whatever ``record_every`` is."""
HISTORY_CHUNK = 16384
"""Per-step values grow by this many steps (~16 s) at a time: memory follows the run, not its bound."""



@dataclass(frozen=True)
class SimConfig:
    """One run: which scene, which gain of the design, which initial condition, how long, how to record.

    ``scene``: the scenario's name (a label of the run; the plant comes from the scenario, ``bar``/``free`` are the
    paper scenarios' aliases); ``gain``: a gain of the design by name (``relaxed``, ``lqr``, ...); ``seed``: the
    run's random generator (recorded; every random draw of a run comes from it); ``ic``: the row of
    the design's x0 (a rigid translation of row 0: the platform starts moved by it); ``duration`` [s] at most;
    ``stop_when_settled``: stop once every robot is within ``settle_tol`` [m] of its goal and slower than
    ``settle_speed`` [m/s]; ``max_tracking_error`` [m]: the bound on |ξ_i − ξ_d,i| that stops a run. The checks
    (and the settling test) run every 10 ms; rows every ``record_every`` steps and at the end; with ``record=False``
    only the first and the last row are kept (for benchmarks). ``ramp_time`` [s] > 0 blends u in smoothly (u · s(t/ramp), s a smoothstep),
    OFF (0) for the paper's experiment. ``platform_gain`` [1/s]: the platform law's P gain. ``contacts`` turns
    MuJoCo's collision detection on: the scenes' only possible contacts are of robot or bar geoms with the floor,
    which no normal run makes (runs are bit-identical either way), and detecting them costs ~4 µs of the ~15 µs of a
    physics step. ``impedance``: the rotational and posture gains of the impedance layer. ``imperfections``: what is
    not ideal about the run (:mod:`sim.imperfections`; all off by default).
    """

    scene: str = "paper_bar"
    gain: str = "relaxed"
    ic: int = 0
    seed: int = 0
    duration: float = 60.0
    record_every: int = 10
    record: bool = True
    stop_when_settled: bool = True
    settle_tol: float = 0.01
    settle_speed: float = 0.002
    max_tracking_error: float = 0.25
    ramp_time: float = 0.0
    contacts: bool = False
    platform_gain: float = 8.0
    impedance: ImpedanceGains = field(default_factory=ImpedanceGains)
    imperfections: Imperfections = field(default_factory=Imperfections)

    def __post_init__(self) -> None:
        for name in ("scene", "gain"):
            if not isinstance(getattr(self, name), str) or not getattr(self, name):
                raise ConfigError(f"SimConfig.{name} must be a non-empty name; received {getattr(self, name)!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer) or self.seed < 0:
            raise ConfigError(f"SimConfig.seed must be an integer >= 0; received {self.seed!r}")
        if isinstance(self.ic, bool) or not isinstance(self.ic, int | np.integer) or self.ic < 0:
            raise ConfigError(f"ic must be a row index >= 0 of the design's x0; received {self.ic!r}")
        if isinstance(self.record_every, bool) or not isinstance(self.record_every, int | np.integer) \
                or self.record_every < 1:
            raise ConfigError(f"record_every must be an integer >= 1 [steps]; received {self.record_every!r}")
        for name in ("duration", "settle_tol", "settle_speed", "max_tracking_error", "platform_gain", "ramp_time"):
            # ramp_time may be 0 (off); the others must be > 0
            check_number(getattr(self, name), f"SimConfig.{name}", 0.0, strict=name != "ramp_time")
        for name in ("record", "stop_when_settled", "contacts"):
            if not isinstance(getattr(self, name), bool | np.bool_):
                raise ConfigError(f"SimConfig.{name} must be True or False; received {getattr(self, name)!r}")
        if not isinstance(self.imperfections, Imperfections):
            raise ConfigError(f"SimConfig.imperfections must be an Imperfections; received "
                              f"{type(self.imperfections).__name__}")
        if not isinstance(self.impedance, ImpedanceGains):
            raise ConfigError(f"SimConfig.impedance must be an ImpedanceGains; received {type(self.impedance).__name__}")


@dataclass(frozen=True)
class SimResult:
    """A run: its record (rows every ``record_every`` steps), body poses for the 3-D view, summary, stop reason."""

    record: RunRecord
    poses: BodyPoses
    summary: dict[str, Any]
    stop_reason: str
    config: SimConfig
    shapes: tuple = ()
    goal: np.ndarray | None = None
    """(N, 3) the grip points' goal in the scene [m]."""
    scene_file: str | None = None
    """The MJCF file of the run's scene (a built-in's committed file, or the cache's for a scenario file)."""

    @property
    def failed(self) -> bool:
        return STOP_REASONS[self.stop_reason]


def load_plant(scene: str | SceneLayout) -> Plant:
    """The :class:`Plant` of a scenario's scene (a scenario name or alias, or a layout), built once per process and
    shared by every run that asks for it (see :func:`_load_plant_of_layout`)."""
    if isinstance(scene, str):
        from sim.scenario import load_scenario

        scene = load_scenario(scene).team
    return _load_plant_of_layout(scene)


@functools.lru_cache(maxsize=8)
def _load_plant_of_layout(layout: SceneLayout) -> Plant:
    """The :class:`Plant` of a layout's scene, built once per process and shared by every run that asks for it.

    Its arrays (and its layout's) are made read-only, so that writing into the shared Plant raises instead of
    silently changing later runs; a run copies the MuJoCo model before setting its options. To alter a scene, build a
    private one with :func:`sim.plant.build_plant` (or ``dataclasses.replace`` the fields that change).
    """
    plant = build_plant(load_scene(layout))
    for holder in (plant, plant.layout):
        for f in dataclasses.fields(holder):
            value = getattr(holder, f.name)
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
    return plant


@dataclass(frozen=True)
class RunState:
    """What a step hook may read (and, with care, change) of a running run: the run's MuJoCo ``model`` and ``data``,
    the impedance ``layer`` (its ``xi``, ``xi_d``, ``u``, ``f_star``, ``edge_out`` views), the ``plant``, the step
    ``dt`` [s], the formation ``edges`` and the run's random ``rng``."""

    model: mujoco.MjModel
    data: mujoco.MjData
    layer: ImpedanceLayer
    plant: Plant
    dt: float
    edges: np.ndarray
    rng: np.random.Generator


def run_simulation(design: Any, config: SimConfig, *, progress: Callable[[float], None] | None = None,
                   plant: Plant | None = None, hooks: tuple = ()) -> SimResult:
    """Run ``config.gain`` of ``design`` in ``config.scene`` from ``design.x0[config.ic]``.

    ``design`` has the fields of ``controller.io.Design`` (gains, x_e, x0, edges, imp_M, imp_D, imp_K, n_robots).
    ``plant`` overrides the scenario's scene (a scenario file's own team, or the tests' private scenes). ``hooks``:
    objects with a ``before_step(k, state)`` and/or ``after_step(k, state)`` method (``state``: a :class:`RunState`),
    called around each physics step after the imperfections' own (dm_control's before_step / after_step; a live
    viewer is one: ``coopsim view``); a hook that raises KeyboardInterrupt ends the run as ``interrupted``. ``progress`` is called with the
    fraction of ``duration`` done, about 100 times. Bad input raises :class:`ConfigError`; failures in the run are
    reported through ``stop_reason`` with the data so far.
    """
    if plant is None:
        plant = load_plant(config.scene)
    check_design(design, plant.n_robots, config.ic)
    return _Run(design, config, plant, hooks).execute(progress)


class _Run:
    """The state of one run; :meth:`execute` is the hot loop."""

    def __init__(self, design: Any, config: SimConfig, plant: Plant, hooks: tuple = ()) -> None:
        self.config, self.plant = config, plant
        self.model = m = copy.copy(plant.model)  # this run's options (and imperfections), not the shared plant's
        self.imperfections = imp = config.imperfections
        self.rng = rng = np.random.default_rng(config.seed)  # every random draw of the run comes from it
        apply_friction(m, plant, imp.friction)
        flag = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        m.opt.disableflags = (m.opt.disableflags & ~flag) | (0 if config.contacts else flag)
        self.dt = float(m.opt.timestep)
        self.data = d = mujoco.MjData(m)
        self._warnings = d.warning.number  # a live view of MuJoCo's warning counters
        d.qpos[:] = plant.home_qpos
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        xi_home = d.site_xpos[plant.ee_site_ids].copy()
        self.edges = np.asarray(design.edges, int).reshape(-1, 2)
        heading = compute_heading_weights(xi_home, tuple(self.edges[0]) if len(self.edges) else (0, 1))
        home = PlatformHome.from_poses(d.qpos[plant.platform_qpos], xi_home, heading)
        fmap = fit_frame_map(np.asarray(design.x0)[0], xi_home)
        shift = fmap.R @ initial_offset(design, config.ic)
        if abs(shift[2]) > 1e-9:
            raise ConfigError(f"initial condition {config.ic} moves the formation vertically by {shift[2]:.4f} m; "
                              "only horizontal shifts can be made by moving the platform")
        d.qpos[plant.platform_qpos[:2]] += shift[:2]  # the object hangs from the arms: it moves along
        mujoco.mj_forward(m, d)
        K = np.asarray(select_gain(design, config.gain), float)
        x_e = fmap.state_to_sim(np.asarray(design.x_e, float))
        self.goal = x_e.reshape(-1, 3, 3)[:, 1, :].copy()
        pin_model, self.link_mass_factors = plant.pin_model, None
        if imp.model.link_mass_error:
            arm_joints = [pin_model.getJointId(mujoco.mj_id2name(plant.model, mujoco.mjtObj.mjOBJ_JOINT, int(j)))
                          for j in plant.scene.ids.arm_joint_ids.ravel()]
            pin_model, self.link_mass_factors = perturb_link_masses(pin_model, np.array(arm_joints),
                                                                    imp.model.link_mass_error, rng)
        assumed_payload = plant.payload_mass + imp.model.payload_mass_error
        if assumed_payload < 0:
            raise ConfigError(f"imperfections.model.payload_mass_error {imp.model.payload_mass_error} kg makes the "
                              f"assumed payload negative (the true one is {plant.payload_mass} kg)")
        self.layer = ImpedanceLayer(pin_model, plant.layout, fmap.gain_to_sim(K), x_e,
                                    np.asarray(design.imp_M, float), np.asarray(design.imp_D, float),
                                    np.asarray(design.imp_K, float), payload_mass=assumed_payload, dt=self.dt,
                                    gains=config.impedance, edges=self.edges, heading_weights=heading,
                                    platform_acceleration=imp.model.platform_acceleration_known)
        self.follower = PlatformFollower(home, gain=config.platform_gain)
        self.fmap = fmap
        state = RunState(m, d, self.layer, plant, self.dt, self.edges, rng)
        self.seams, self.pushes = build_seams(imp, rng, plant, d, config.scene, state, tuple(hooks))

    def execute(self, progress: Callable[[float], None] | None) -> SimResult:
        """The loop: the step core with its seams (sensors → control → torques, platform → before-step → mj_step →
        after-step), the checks every ``CHECK_EVERY`` steps, a row every ``record_every`` steps (see the module
        docstring). Ctrl-C ends it as ``interrupted`` with the data so far."""
        cfg, plant, m, d, layer = self.config, self.plant, self.model, self.data, self.layer
        n, dt = plant.n_robots, self.dt
        n_edges = len(self.edges)
        n_steps = int(round(cfg.duration / dt))
        every = cfg.record_every
        # raw rows, turned into a RunRecord after the loop: z's [ξ_d, acc, H, twist] and wrench, u, qpos, τ, the step
        zb, ob = layer.zb, layer.ob
        z_rec, w_rec, out_rec = layer.z[: zb.twist.stop], layer.z[zb.wrench], layer.out[ob.u]
        rows = RowBuffer(n, m.nq, m.nbody, z_rec.size, w_rec.size, out_rec.size, plant.arm_actuators.size)
        has_object = plant.scene.ids.object_body_id is not None
        read_true = plant.scene.read_grip_forces_true
        # per step, in chunks: the edges' force difference and length (f*_j − f*_i, ξ_j − ξ_i), the bar's spring
        hist = GrowingArray((6 * n_edges,), chunk=HISTORY_CHUNK)
        hist_true = GrowingArray((), chunk=HISTORY_CHUNK)
        body_ids = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in plant.drawn_bodies])

        # --- views of the hot path (gathers only where the indices are not a contiguous range) -----------------
        qpos, qvel, ctrl, sensordata, xpos, xquat = d.qpos, d.qvel, d.ctrl, d.sensordata, d.xpos, d.xquat
        q_pin, v_pin = layer.q, layer.v  # slices of the layer's feature vector
        q_map, v_map = plant.pin_from_mj_q, plant.pin_from_mj_v
        sens_idx = np.concatenate([plant.force_adr, plant.torque_adr], axis=1)  # (N, 6)
        sens_slice = contiguous_slice(sens_idx)
        sens = sensordata[sens_slice].reshape(n, 6) if sens_slice else np.zeros((n, 6))
        arm_slice = contiguous_slice(plant.arm_actuators)
        tau_out = ctrl[arm_slice] if arm_slice else np.zeros(plant.arm_actuators.size)
        plat_slice = contiguous_slice(plant.platform_actuators)
        cmd_out = ctrl[plat_slice] if plat_slice else np.zeros(3)
        p_qpos = plant.platform_qpos
        pq_slice = contiguous_slice(p_qpos)
        plat_pose = qpos[pq_slice] if pq_slice else None  # a view of the platform's (x, y, yaw)
        plat_qvel = plant.platform_qvel
        edge_out, plat_features = layer.edge_out, layer.platform_features
        axial_dof = plant.axial_dof
        qfrc_passive = d.qfrc_passive
        command = self.follower.compute_command
        step = layer.step
        advance = layer.advance
        mid = plant.joint_range.mean(axis=1)
        inv_half = 2.0 / (plant.joint_range[:, 1] - plant.joint_range[:, 0])  # 0 for unlimited joints
        arm_q_slice = contiguous_slice(plant.layout.q_index)
        q_arm = layer.q[arm_q_slice] if arm_q_slice else layer.q_arm  # a view, or gathered at each check
        tmp_arm = np.zeros(q_arm.size)
        ramp = cfg.ramp_time
        max_err_sq = cfg.max_tracking_error**2
        settle_sq, speed_sq = cfg.settle_tol**2, cfg.settle_speed**2

        # --- the seams: with no imperfection active each is None and the ideal path runs ----------------------
        seams = self.seams
        read_sensors, delay_torques, limit_platform = seams.sensors, seams.torques, seams.platform
        before_step, after_step = seams.before_step, seams.after_step
        sens_ctrl = np.zeros((n, 6)) if read_sensors is not None else sens  # what the controller reads
        sens_raw = sens if sens_slice else np.zeros((n, 6))
        tau_cmd = np.zeros(tau_out.size) if delay_torques is not None else tau_out  # what the controller computed
        cmd_cmd = np.zeros(3) if limit_platform is not None else cmd_out  # what the platform law commanded
        disturbance = seams.wrench if seams.wrench is not None else np.zeros(6)

        stop_reason = "duration"
        recording = cfg.record
        new_row = False
        k = 0
        hk, hist_chunk, true_chunk = HISTORY_CHUNK, None, None
        progress_every = max(every, (n_steps // 100) // every * every)
        mj_step = mujoco.mj_step
        wall0 = time.perf_counter()

        def record_row() -> None:
            rows.append(k, z_rec, w_rec, out_rec, qpos, tau_out, read_true(d, m) if has_object else None,
                        sens_raw, sens_ctrl, disturbance, cmd_out, qvel[plat_qvel])

        try:
            for k in range(n_steps + 1):
                qpos.take(q_map, out=q_pin)
                qvel.take(v_map, out=v_pin)
                if not sens_slice:
                    sensordata.take(sens_idx, out=sens)
                if read_sensors is not None:
                    read_sensors(sens_raw, sens_ctrl)
                if ramp:
                    s = min(k * dt / ramp, 1.0)
                    layer.set_ramp(s * s * (3.0 - 2.0 * s))
                    if s >= 1.0:
                        ramp = 0.0
                try:
                    step(sens_ctrl, tau_cmd)  # sensors: the readings of the last mj_step (one step old)
                except np.linalg.LinAlgError:
                    # a diverged MuJoCo resets its data, often to a singular pose: report the cause, not the symptom
                    stop_reason = "mujoco_warning" if self._warnings.any() else "singular"
                    break
                command(plat_pose.tolist() if pq_slice else qpos[p_qpos].tolist(), plat_features.tolist(), cmd_cmd)
                # every step: the edges' force difference and length (for the internal force along each edge at the
                # full rate, eqs. 6 and 8, evaluated after the loop) and the bar's axial spring force, the truth
                if hk == HISTORY_CHUNK:
                    hist_chunk, true_chunk, hk = hist.new_chunk(), hist_true.new_chunk(), 0
                hist_chunk[hk] = edge_out
                if axial_dof >= 0:
                    true_chunk[hk] = qfrc_passive[axial_dof]
                hk += 1
                if delay_torques is not None:
                    delay_torques(tau_cmd, tau_out)
                if limit_platform is not None:
                    limit_platform(cmd_cmd, cmd_out)
                if before_step is not None and k < n_steps:  # e.g. a push's wrench for this step (in its row)
                    before_step(k)

                if k % CHECK_EVERY == 0:
                    stop_reason = self._check(layer, q_arm if arm_q_slice else layer.q_arm, mid, inv_half, tmp_arm,
                                              max_err_sq)
                    if stop_reason != "duration":
                        break
                    if cfg.stop_when_settled and k and self._settled(layer, settle_sq, speed_sq):
                        stop_reason = "settled"
                # a row every `every` steps (only the first without recording), and always the last one, so that
                # the summary's times are those of the run
                if k % every == 0 and (recording or not rows.count) or \
                        (stop_reason == "settled" or k == n_steps) and rows.last_step != k:
                    record_row()
                    new_row = True
                if progress is not None and k % progress_every == 0:
                    progress(k / n_steps)
                if k == n_steps:
                    break
                if not arm_slice:
                    ctrl[plant.arm_actuators] = tau_out
                if not plat_slice:
                    ctrl[plant.platform_actuators] = cmd_out
                mj_step(m, d)
                advance()
                if after_step is not None:
                    after_step(k)
                if new_row:  # the poses of the row just written (state t_k): mj_step's forward pass made them
                    rows.set_poses(xpos, xquat)
                    new_row = False
                if stop_reason == "settled":
                    break
        except KeyboardInterrupt:
            stop_reason = "interrupted"
        wall = time.perf_counter() - wall0
        if new_row:  # the last row's poses (the loop ended before stepping): the kinematics of the current state
            mujoco.mj_kinematics(m, d)
            rows.set_poses(xpos, xquat)
        if progress is not None:
            progress(min(1.0, k / max(n_steps, 1)))
        written = (hist.n_chunks - 1) * HISTORY_CHUNK + hk if hist.n_chunks else 0  # per-step entries written
        return self._finish(rows, hist, hist_true, k, stop_reason, wall, body_ids, written)

    def _finish(self, rows: RowBuffer, hist: GrowingArray, hist_true: GrowingArray, k: int, stop_reason: str,
                wall: float, body_ids: np.ndarray, written: int) -> SimResult:
        """The SimResult of a loop that ended at step ``k`` for ``stop_reason``: the record, the per-step edge
        series at the full rate, the summary's figures."""
        cfg, plant, layer = self.config, self.plant, self.layer
        n_edges = len(self.edges)
        # internal force along each edge, ½ (f*_j − f*_i)·e_ij (+ = stretch), and lengths, at every step taken
        # the steps taken: all written for a normal end; an abnormal check leaves out the step it stopped at; an
        # interrupt (which may come anywhere in a step) keeps what was written
        n_done = {"duration": k + 1, "settled": k + 1, "interrupted": written}.get(stop_reason, k)
        n_done = min(n_done, written)
        h = hist.view(max(n_done, 1)).reshape(-1, n_edges, 6)
        dist = np.linalg.norm(h[:, :, 3:], axis=2)
        f_axial = compute_edge_axial_force(h[:, :, :3], h[:, :, 3:])
        f_true = -hist_true.view(max(n_done, 1))
        rest = dist[0].copy()
        record = self._make_record(rows, f_axial, f_true, dist, rest)
        pos, quat = rows.poses()
        poses = BodyPoses(t=record.t.copy(), names=plant.drawn_bodies, xpos=pos[:, body_ids], xquat=quat[:, body_ids])
        # the truth along the edges: the bar's spring at every step; otherwise the grips' true forces, at the rows
        true_axial = f_true if plant.axial_dof >= 0 else record.f_axial_true[np.isfinite(record.f_axial_true)]
        stats = {
            "steps": k, "wall_time": wall, "peak_axial": float(np.abs(f_axial).max()),
            "rms_axial": float(np.sqrt(np.mean(f_axial**2))),
            "peak_axial_edges": np.abs(f_axial).max(axis=0).tolist(),
            "rms_axial_edges": np.sqrt(np.mean(f_axial**2, axis=0)).tolist(),
            "peak_axial_true": float(np.abs(true_axial).max()) if true_axial.size else math.nan,
            "rms_axial_true": float(np.sqrt(np.mean(true_axial**2))) if true_axial.size else math.nan,
            "has_object": plant.scene.ids.object_body_id is not None, "seed": int(cfg.seed),
            "imperfections": list(self.imperfections.active),
            "max_formation_error": float(np.abs(dist - rest).max()), "clip_count": layer.clip_count,
            "clip_steps": layer.clip_steps, "compiled_kernels": layer.compiled,
        }
        summary = summarize(record, self.goal, stats, cfg, stop_reason, STOP_REASONS[stop_reason], plant.joint_range,
                            plant.arm_qpos, plant.layout.torque_limit)
        shapes = tuple(describe_body_shapes(self.model, plant.drawn_bodies))
        return SimResult(record=record, poses=poses, summary=summary, stop_reason=stop_reason, config=cfg,
                         shapes=shapes, goal=self.goal.copy(), scene_file=str(plant.scene.path))

    def _check(self, layer: ImpedanceLayer, q_arm: np.ndarray, mid: np.ndarray, inv_half: np.ndarray,
               tmp: np.ndarray, max_err_sq: float) -> str:
        """The stop reason found at a check (every ``CHECK_EVERY`` steps; "duration" = none)."""
        if not math.isfinite(float(layer.out.sum())):  # G z carries any NaN of the state or the readings into out
            return "non_finite"
        if self._warnings.any():
            return "mujoco_warning"
        np.subtract(q_arm, mid, out=tmp)
        np.abs(tmp, out=tmp)
        tmp *= inv_half
        if tmp.max() >= 1.0:
            return "joint_limit"
        e = layer.tracking_error
        if float(np.einsum("ik,ik->i", e, e).max()) > max_err_sq:
            return "tracking_error"
        return "duration"

    @staticmethod
    def _settled(layer: ImpedanceLayer, settle_sq: float, speed_sq: float) -> bool:
        g, v = layer.goal_error, layer.xi_dot
        return float(np.einsum("ik,ik->i", g, g).max()) <= settle_sq and \
            float(np.einsum("ik,ik->i", v, v).max()) <= speed_sq

    def _make_record(self, rows: RowBuffer, f_axial: np.ndarray, f_true: np.ndarray, dist: np.ndarray,
                     rest: np.ndarray) -> RunRecord:
        """The RunRecord of the raw rows and the per-step edge series (see :meth:`execute`)."""
        n, zb, e = self.plant.n_robots, self.layer.zb, len(self.edges)
        r = rows.arrays()
        count = rows.count
        z, out, ks = r["z"], r["out"], r["k"]
        H = z[:, zb.H].reshape(count, n, 3, 4)
        wrench = r["w"].reshape(count, n, 6)
        f_star = compute_object_force(wrench[:, :, :3], z[:, zb.acc].reshape(count, n, 3), self.layer.carried_mass)
        f_int_true = compute_internal_forces(r["ftrue"]) if count else r["ftrue"]
        xi = H[:, :, :, 3]
        if self.plant.axial_dof >= 0:  # the bar: its axial spring-damper, at every step
            axial_true = np.repeat(f_true[ks][:, None], e, axis=1)
        else:  # no bar: the truth along each edge from the grips' true forces (NaN without an object)
            i, j = self.edges[:, 0], self.edges[:, 1]
            axial_true = compute_edge_axial_force(f_int_true[:, j] - f_int_true[:, i], xi[:, j] - xi[:, i])
        return RunRecord(
            t=ks * self.dt,
            xi=xi.copy(),
            xi_d=z[:, zb.xi_d].reshape(count, n, 3).copy(),
            xi_dot=z[:, zb.twist].reshape(count, n, 6)[:, :, :3].copy(),
            u=out.reshape(count, n, 6).copy(),
            f_int=compute_internal_forces(f_star),
            f_axial=f_axial[ks].copy(),
            f_axial_true=axial_true,
            f_int_true=f_int_true,
            distance=dist[ks].copy(),
            q=r["q"],
            tau=r["tau"].reshape(count, n, -1),
            platform=r["q"][:, self.plant.platform_qpos].copy(),
            edges=self.edges,
            rest_length=rest,
            f_wrist=wrench[:, :, :3].copy(),
            sensor_true=r["sens_raw"].reshape(count, n, 6),
            sensor_measured=r["sens_ctrl"].reshape(count, n, 6),
            disturbance=r["wrench"],
            platform_command=r["cmd"],
            platform_velocity=r["vel"],
        )
