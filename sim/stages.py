"""The 1 kHz step as named stages, in the order the data flows (:mod:`sim.loop` runs them):

    sense → control → impedance → platform → actuate → record (and monitor) → physics

- :class:`Sense` — MuJoCo's state into the impedance layer (Pinocchio's q, v) and the wrist sensors' readings (one
  step old: computed inside the previous ``mj_step``), then the sensor imperfections → what the controller reads;
- :class:`Control` — the team controller's input u = [ξ̇_d ; f_d] per robot, at its own rate (a linear gain is
  compiled into the impedance map, so it has no stage of its own; :class:`RampIn` is the smooth start of either);
- :class:`Impedance` — Pinocchio's kinematics and inverse dynamics: the arm torques (:mod:`sim.impedance`);
- :class:`Platform` — the platform law's velocity command, then the platform imperfections;
- :class:`Actuate` — the torque imperfections between computed and applied torques, the disturbances and the
  step hooks' ``before_step``;
- :class:`Record` — the per-step edge series, a row every ``record_every`` steps (:mod:`sim.record.schema`) and, with
  :class:`Monitor`, the checks that end a run;
- :class:`Physics` — ``mj_step``, the controller's Euler step of ξ_d, the hooks' ``after_step``.

What each stage reads and writes — its ports, the named arrays it is built with or exposes (a stage's output is the
next one's constructor argument, never looked up by name):

    stage       reads                                          writes
    Sense       MuJoCo qpos, qvel, sensordata                  layer.q, layer.v; raw, measured (N, 6)
    Control     layer's grip state, measured, q, v (believed)  layer.u_in (N, 6) (and the first half of the
                (a TeamObservation)                            impedance step: Pinocchio's kinematics)
    Impedance   layer.q, v, u_in or its gain, measured         actuate.computed (ΣJ,); layer.u, xi_d⁺, edge_out,
                                                               platform_features
    Platform    the bases' poses, layer.platform_features      applied (3B,) (MuJoCo ctrl's platform entries)
    Actuate     computed                                       applied (ΣJ,) (MuJoCo ctrl's arm entries); wrench (6,)
                                                               on the object (xfrc_applied)
    Record      layer.edge_out, qfrc_passive (every step);      its history chunks; a row of every
                the record's sources (every row)               :class:`~sim.record.schema.RecordSources` field
    Monitor     layer's state, MuJoCo's warnings               a stop reason (or None)
    Physics     MuJoCo ctrl                                    MuJoCo's state t_k+1; layer.xi_d ← xi_d⁺

Each stage is a small object with one job, configured when the run is built; :meth:`bind` returns its hot
function with its buffers bound as locals (a closure: what a loop body of locals cost, without the loop body), or
None when the stage has nothing to do — an imperfection that is off costs nothing, and the ideal run takes exactly
the path it took when the loop was one function. The loop runs the stages in the order above. The step's fast path
is one named choice, :class:`sim.fused_step.FusedStep`, made once per run: the stages whose part it fuses (Sense's
state gather, Record's per-step history, Platform's law, Physics' Euler step of ξ_d) bind that part into the
impedance step's compiled calls in their ``bind(step)`` and return None for it; with
:data:`~sim.fused_step.STAGE_BY_STAGE` every stage is its own call (``run_simulation(..., fused_step=False)``; the
same bits: tests/test_loop.py, every built-in). The imperfection pieces
(:class:`sim.pieces.Piece`) act at a stage through the hooks they declare (``piece.hooks``), never probed; several
at one stage are chained in the registry's order (:data:`sim.pieces.PIECES`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import mujoco
import numpy as np

from controller.team import check_input, make_observation_factory
from coopsim.errors import ConfigError
from sim.control_arrays import fill_control_arrays, new_control_arrays
from sim.fused_step import FusedStep
from sim.impedance.layer import ImpedanceLayer, contiguous_slice, kernels
from sim.observation import accept_input, select_base_state
from sim.pieces import Piece, PieceDeclarationError
from sim.plant import Plant
from sim.platform import PlatformFollower
from sim.record.buffers import GrowingArray, RowBuffer
from sim.record.schema import RecordSources
from sim.record.stream import FLUSH_STEPS, StreamWriter, read_stream

CHECK_EVERY = 10
"""The checks and the settling test run every this many steps (10 ms), whatever ``record_every`` is."""
HISTORY_CHUNK = 16384
"""Per-step values grow by this many steps (~16 s) at a time: memory follows the run, not its bound."""

StepFunction = Callable[[int], None]


def _chain(calls: Sequence[Callable[[np.ndarray, np.ndarray], None]], first: np.ndarray, last: np.ndarray,
           ) -> Callable[[], None] | None:
    """One call running ``calls`` (each ``call(src, dst)``) from ``first`` to ``last`` through buffers between
    them; None for no call."""
    if not calls:
        return None
    if len(calls) == 1:
        call = calls[0]
        return lambda: call(first, last)
    buffers = [first] + [np.zeros_like(last) for _ in calls[:-1]] + [last]
    steps = [(call, buffers[i], buffers[i + 1]) for i, call in enumerate(calls)]

    def chained() -> None:
        for call, src, dst in steps:
            call(src, dst)

    return chained


class Sense:
    """MuJoCo's qpos/qvel → the layer's Pinocchio q, v; wrist readings → :attr:`raw` (N, 6) (a view of MuJoCo's
    sensordata where its addresses are contiguous); the sensor pieces → :attr:`measured` (what the controller
    reads: :attr:`raw` itself when there is none)."""

    def __init__(self, data: mujoco.MjData, plant: Plant, layer: ImpedanceLayer, pieces: Sequence[Piece]) -> None:
        self.data, self.plant, self.layer = data, plant, layer
        n = plant.n_robots
        self.sens_idx = np.concatenate([plant.force_adr, plant.torque_adr], axis=1)  # (N, 6)
        self.sens_slice = contiguous_slice(self.sens_idx)
        self.raw = data.sensordata[self.sens_slice].reshape(n, 6) if self.sens_slice else np.zeros((n, 6))
        self.calls = [p.sense for p in pieces if "sense" in p.hooks]
        self.measured = np.zeros((n, 6)) if self.calls else self.raw
        state_pieces = [p for p in pieces if "sense_state" in p.hooks]
        self.state_calls = [p.sense_state for p in state_pieces]  # q, v → the believed
        self.fused_state = state_pieces[0] if len(state_pieces) == 1 and "sense_state" in \
            state_pieces[0].fused_hooks else None
        """The one state piece, which runs compiled in the impedance kernel's sense (None: none, or not fusable)."""
        self.fusable = bool(self.sens_slice) and not self.calls and (not state_pieces or self.fused_state is not None)
        """Nothing stands between MuJoCo's q, v and Pinocchio's but a state piece that runs compiled: the impedance
        kernel may gather them itself (and run the piece's update, :meth:`~sim.pieces.Piece.fuse_sense_state`)."""

    def bind(self, step: FusedStep) -> StepFunction | None:
        """The stage's call; None when ``step`` fuses the state gather (the impedance kernel gathers q, v:
        :meth:`~sim.impedance.ImpedanceLayer.bind_state`, then runs the state piece's compiled update if there is
        one: :meth:`~sim.impedance.ImpedanceLayer.bind_state_kernel`)."""
        qpos, qvel, sensordata = self.data.qpos, self.data.qvel, self.data.sensordata
        q_pin, v_pin = self.layer.q, self.layer.v
        q_map, v_map = self.plant.pin_from_mj_q, self.plant.pin_from_mj_v
        sens_idx, raw = self.sens_idx, self.raw
        gather = not self.sens_slice
        pieces = _chain(self.calls, self.raw, self.measured)
        state_calls = tuple(self.state_calls)
        if step.state:
            if not self.fusable:
                raise ConfigError("FusedStep.state: a sense piece, a state piece that does not run compiled or "
                                  "gathered sensors stand between MuJoCo's state and the kernel; this step cannot "
                                  "be fused")
            self.layer.bind_state(qpos, qvel, q_map, v_map)
            if self.fused_state is not None:
                self.fused_state.fuse_sense_state(self.layer)
            return None

        def sense_all(k: int) -> None:
            qpos.take(q_map, out=q_pin)
            qvel.take(v_map, out=v_pin)
            for call in state_calls:
                call(q_pin, v_pin)
            if gather:
                sensordata.take(sens_idx, out=raw)
            if pieces is not None:
                pieces()
        return sense_all


class RampIn:
    """The smooth start of a linear gain: u scaled by s(t/ramp) = 3x² − 2x³ (a smoothstep) until t = ``ramp`` [s]."""

    def __init__(self, layer: ImpedanceLayer, ramp: float, dt: float) -> None:
        self.layer, self.ramp, self.dt = layer, float(ramp), float(dt)

    def bind(self) -> StepFunction | None:
        if not self.ramp:
            return None
        set_ramp, ramp, dt = self.layer.set_ramp, self.ramp, self.dt
        done = False

        def ramp_in(k: int) -> None:
            nonlocal done
            if done:
                return
            s = min(k * dt / ramp, 1.0)
            set_ramp(s * s * (3.0 - 2.0 * s))
            done = s >= 1.0
        return ramp_in


class ControllerFailure(Exception):
    """The team controller raised, or returned u of a wrong shape or with non-finite entries; the run stops as
    ``controller_error`` with this message, its record so far kept."""


class Control:
    """A team controller that is not compiled into the impedance map (:mod:`controller.team`): every ``period``
    steps (its ``rate_hz``), Pinocchio's kinematics of this step first (:meth:`ImpedanceLayer.compute_kinematics`),
    then a :class:`~controller.team.TeamObservation` — t, x = [ξ_d ; ξ ; ξ̇] per robot, the measured wrenches at
    the grip points (world), the internal force per robot (eq. 6) and along every rigid edge, the platform's pose
    and velocity — to ``compute_input``; its u (N, 6) is checked and held in the layer's external input
    (:attr:`ImpedanceLayer.u_in`) until the next update (zero-order hold). A controller that raises, or returns a
    wrong shape or non-finite numbers, stops the run (:class:`ControllerFailure`)."""

    def __init__(self, controller, data: mujoco.MjData, plant: Plant, layer: ImpedanceLayer, measured: np.ndarray,
                 edges: np.ndarray, period: int, dt: float) -> None:
        self.controller, self.data, self.plant, self.layer = controller, data, plant, layer
        self.measured, self.edges, self.period, self.dt = measured, edges, int(period), float(dt)
        self.seconds = 0.0
        """Wall time spent in the controller's compute_input so far [s] (its own cost, without the seam's)."""

    def bind(self) -> StepFunction:
        layer, plant, controller = self.layer, self.plant, self.controller
        n, period, dt = plant.n_robots, self.period, self.dt
        compute_kinematics, u_in, name = layer.compute_kinematics, layer.u_in, controller.name
        q, v, pose_idx, vel_idx = select_base_state(layer, plant)  # the believed poses (the truth without a
        nb3 = 3 * plant.n_bases  # localisation error)
        buffers = (np.zeros((n, 9)), np.zeros((n, 6)), np.zeros((n, 3)), np.zeros(len(self.edges)), np.zeros(nb3),
                   np.zeros(nb3))  # x, wrench, f_int, f_edge, the bases' poses, their velocities (3B,)
        views = tuple(_read_only(a) for a in buffers)  # what the controller gets: read-only, refilled each update
        # the fill's twenty arrays in one workspace (the compiled stage's, sim.control_arrays): numba unboxes every
        # array argument at every call, ~38 ns each; one structref costs ~0.12 µs (0.5 µs less per update)
        workspace = new_control_arrays(
            xi_d=layer.xi_d, xi=layer.xi, xi_dot=layer.xi_dot, R=layer.impedance_data.R, acc=layer.impedance_data.acc,
            wrench_map=layer.impedance_model.wrench_map, sens=self.measured, carried=layer.carried_mass,
            gravity=layer.impedance_model.gravity, edges=self.edges, qpos=q, qvel=v, pose_idx=pose_idx,
            vel_idx=vel_idx, x=buffers[0], wrench=buffers[1], f_int=buffers[2], f_edge=buffers[3],
            platform_pose=buffers[4], platform_velocity=buffers[5], u=np.zeros((n, 6)), u_in=u_in)
        fill = kernels.entry_point(fill_control_arrays, workspace)  # compiled (or loaded) now, not inside the run's
        # timed loop; called past numba's type dispatch: the workspace is ours, bound once, of the type just compiled
        accept, shape, f64 = accept_input, (n, 6), np.dtype(np.float64)
        accept(np.zeros(shape), np.zeros(shape))
        observe = make_observation_factory(*views)
        clock, stage, ndarray = time.perf_counter, self, np.ndarray

        def control(k: int) -> None:
            if k % period:
                return
            compute_kinematics()
            fill(workspace)
            obs = observe(k * dt)
            t0 = clock()
            try:
                u = controller.compute_input(obs)
            except KeyboardInterrupt:  # Ctrl-C (or SIGTERM) while the controller ran: the run's interrupt
                raise
            except BaseException as exc:  # the user's code: any other failure is the controller's, reported
                raise ControllerFailure(f"controller {name!r} raised {type(exc).__name__} at t = {k * dt:.3f} s: "
                                        f"{exc}") from exc
            if not (type(u) is ndarray and u.shape == shape and u.dtype == f64 and accept(u, u_in)):
                if np.shape(u) == shape and accept(np.asarray(u, f64), u_in):  # a list, ints, float32: as float64
                    stage.seconds += clock() - t0
                    return
                try:  # the one checker's message (controller.team.check_input) for what was wrong
                    check_input(u, n, name)
                except ConfigError as exc:
                    raise ControllerFailure(f"{exc} (at t = {k * dt:.3f} s)") from exc
                raise ControllerFailure(f"controller {name!r} returned an unusable u at t = {k * dt:.3f} s")
            stage.seconds += clock() - t0
        return control


def _read_only(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view


class Impedance:
    """The arm torques of the impedance layer (:meth:`sim.impedance.ImpedanceLayer.step`) from what the
    controller reads, into :attr:`computed` (the motors' own view when no torque imperfection acts); raises
    :class:`numpy.linalg.LinAlgError` when the grip Jacobians lose rank."""

    def __init__(self, layer: ImpedanceLayer, measured: np.ndarray, computed: np.ndarray) -> None:
        self.layer, self.measured, self.computed = layer, measured, computed

    def bind(self) -> StepFunction:
        return self.layer.bind_step(self.measured, self.computed)


class Platform:
    """The platform law's velocity commands (:class:`sim.platform.PlatformFollower`, one per base: (3B,)) from the
    bases' poses and the layer's formation features, then the platform pieces → :attr:`applied` (a view of MuJoCo's
    ctrl when its actuators are contiguous)."""

    def __init__(self, data: mujoco.MjData, plant: Plant, layer: ImpedanceLayer, follower: PlatformFollower,
                 pieces: Sequence[Piece]) -> None:
        self.data, self.plant, self.layer, self.follower = data, plant, layer, follower
        self.ctrl_slice = contiguous_slice(plant.platform_actuators)
        size = 3 * plant.n_bases
        self.applied = data.ctrl[self.ctrl_slice] if self.ctrl_slice else np.zeros(size)
        command_pieces = [p for p in pieces if "command" in p.hooks]
        self.calls = [p.command for p in command_pieces]
        self.computed = np.zeros(size) if self.calls else self.applied
        self.believed = any("sense_state" in p.hooks for p in pieces)
        """The law reads the pose the controller believes (the layer's q) instead of MuJoCo's."""
        self.fused_command = command_pieces[0] if len(command_pieces) == 1 and "command" in \
            command_pieces[0].fused_hooks else None
        """The one platform piece, which runs compiled after the law (None: none, or not fusable)."""
        self.fusable = not self.calls or self.fused_command is not None
        """No platform piece but one that runs compiled: the impedance step's compiled tail may run the law (on the
        poses in the layer's q, which are MuJoCo's, gathered this step, or the believed ones: what this stage reads)
        and then the piece (:meth:`~sim.pieces.Piece.fuse_command`)."""

    def bind(self, step: FusedStep) -> StepFunction | None:
        """The stage's call; None when ``step`` fuses the platform law (the impedance step's compiled tail runs it:
        :meth:`~sim.impedance.ImpedanceLayer.bind_platform`, and the piece that runs compiled after it, the same
        operations on the same arrays one call earlier in the step: nothing between reads or writes them)."""
        qpos, p_qpos = self.data.qpos, self.plant.platform_qpos
        if self.believed:
            qpos, p_qpos = self.layer.q, np.asarray(self.plant.layout.platform_v_index)
        pq_slice = contiguous_slice(p_qpos)
        pose = qpos[pq_slice] if pq_slice else np.zeros(p_qpos.size)  # a view of the (x, y, yaw)s, or gathered
        if step.platform:
            if not self.fusable:
                raise ConfigError("FusedStep.platform: a platform piece that does not run compiled stands between "
                                  "the law and the servos; this step cannot be fused")
            self.layer.bind_platform(self.follower.law, self.computed)
            if self.fused_command is not None:
                self.fused_command.fuse_command(self.layer, self.computed, self.applied)
            return None
        law = self.follower.bind(pose, self.layer.platform_features, self.computed)  # the compiled law
        pieces = _chain(self.calls, self.computed, self.applied)
        gather = None if pq_slice else p_qpos

        def platform(k: int) -> None:
            if gather is not None:
                qpos.take(gather, out=pose)
            law()
            if pieces is not None:
                pieces()
        return platform


class Actuate:
    """Computed → applied arm torques through the torque pieces (:attr:`computed` is :attr:`applied`, a view of
    MuJoCo's ctrl where the actuators are contiguous, when there is none); then, before physics step k < the last,
    the disturbances (pieces declaring ``disturb``) and the step hooks' ``before_step``."""

    def __init__(self, data: mujoco.MjData, plant: Plant, pieces: Sequence[Piece],
                 before_hooks: Sequence[StepFunction], n_steps: int) -> None:
        self.ctrl_slice = contiguous_slice(plant.arm_actuators)
        self.applied = data.ctrl[self.ctrl_slice] if self.ctrl_slice else np.zeros(plant.arm_actuators.size)
        self.calls = [p.actuate for p in pieces if "actuate" in p.hooks]
        self.computed = np.zeros(self.applied.size) if self.calls else self.applied
        self.before = [p.disturb for p in pieces if "disturb" in p.hooks] + list(before_hooks)
        self.n_steps = n_steps

    def bind(self) -> StepFunction | None:
        torques = _chain(self.calls, self.computed, self.applied)
        before, n_steps = tuple(self.before), self.n_steps
        if torques is None and not before:
            return None

        def actuate(k: int) -> None:
            if torques is not None:
                torques()
            if k < n_steps:
                for call in before:
                    call(k)
        return actuate


class Monitor:
    """The checks that end a run abnormally, and the settling test, every :data:`CHECK_EVERY` steps: no NaN/Inf
    (the layer's output carries any of the state or the readings), MuJoCo's warnings, arm joints inside their
    range, |ξ_i − ξ_d,i| within ``max_tracking_error`` [m] (one compiled call, :func:`sim.impedance.kernels.check_run`);
    settled when every robot is within ``settle_tol`` [m] of its goal and slower than ``settle_speed`` [m/s] (if
    ``stop_when_settled``). The checks of the pieces declaring ``monitor`` (e.g. a safety monitor) come after the
    non-finite and warning checks and before the others: a piece's stop reason (one it declares in
    ``stop_reasons``) ends the run, its ``stop_message`` in :attr:`message`; while a piece is ``holding`` the team
    (braked after a safety stop) the controller's checks — joint range, tracking, settling — are off (the arms do
    not follow ξ_d then, by design)."""

    def __init__(self, data: mujoco.MjData, plant: Plant, layer: ImpedanceLayer, settings,
                 pieces: Sequence[Piece] = ()) -> None:
        self.data, self.plant, self.layer, self.settings = data, plant, layer, settings
        self.checks = tuple(p for p in pieces if "monitor" in p.hooks)
        self.message = ""
        """Why a piece's check stopped the run ("" otherwise)."""

    def bind(self) -> Callable[[int], str | None]:
        layer, s, plant = self.layer, self.settings, self.plant
        warnings = self.data.warning.number  # a live view of MuJoCo's warning counters
        mid = plant.joint_range.mean(axis=1)
        inv_half = 2.0 / (plant.joint_range[:, 1] - plant.joint_range[:, 0])  # 0 for unlimited joints
        q_arm_idx = np.array(np.ravel(plant.layout.q_index), np.int64)  # in Pinocchio's q (a writeable copy)
        limits = np.zeros(4)
        limits[[kernels.LIM_TRACKING_SQ, kernels.LIM_SETTLE_SQ, kernels.LIM_SPEED_SQ, kernels.LIM_SETTLE]] = \
            s.max_tracking_error**2, s.settle_tol**2, s.settle_speed**2, float(s.stop_when_settled)
        goal = np.ascontiguousarray(layer.impedance_model.goal, float)
        arrays = layer.impedance_data.arrays
        args = (arrays, warnings, q_arm_idx, mid, inv_half, goal, limits)
        check = kernels.entry_point(kernels.check_run, *args, 0)
        reasons, extra, stage = kernels.CHECKS, self.checks, self
        first = (kernels.CHECK_NON_FINITE, kernels.CHECK_WARNING)  # what no piece may come before

        def monitor(k: int) -> str | None:
            found = check(*args, k)
            if found in first or not extra:
                return reasons[found]
            for piece in extra:  # the pieces' checks: after NaN and MuJoCo's warnings, before the controller's
                stop = piece.monitor(k)
                if stop is not None:
                    if stop not in piece.stop_reasons:
                        raise PieceDeclarationError(f"{type(piece).__name__}.monitor returned {stop!r}, not one of "
                                                    f"its stop_reasons {list(piece.stop_reasons)}")
                    stage.message = piece.stop_message
                    return stop
                if piece.holding:  # braked: the arms do not follow ξ_d, by design
                    return None
            return reasons[found]
        return monitor


class Record:
    """What a run keeps: every step, each formation edge's force difference and length (f*_j − f*_i, ξ_j − ξ_i:
    the internal force along each edge at the full rate, eqs. 6 and 8, evaluated after the loop) and the bar's
    axial spring force (the truth), written by the impedance step's compiled tail into chunks given here
    (:meth:`~sim.impedance.ImpedanceLayer.bind_history`); rows of :data:`sim.record.schema.SAMPLED_FIELDS` from
    ``sources`` (a :class:`~sim.record.schema.RecordSources`: a live array or callable per field) in a
    :class:`~sim.record.buffers.RowBuffer`, with the body poses of each
    row's state."""

    def __init__(self, data: mujoco.MjData, plant: Plant, layer: ImpedanceLayer, n_edges: int,
                 sources: RecordSources, sizes: dict, body_ids: np.ndarray, reads: Sequence[Callable[[], None]] = (),
                 stream: StreamWriter | None = None) -> None:
        """``reads``: calls that fill source arrays a row reads (e.g. the true grip forces), made before each row;
        ``stream``: where the record goes as the run goes (every :data:`~sim.record.stream.FLUSH_STEPS` steps and
        when a history chunk is full; memory then holds one chunk of each table), None: it stays in memory."""
        if HISTORY_CHUNK <= CHECK_EVERY or FLUSH_STEPS % CHECK_EVERY:
            raise ConfigError(f"HISTORY_CHUNK must exceed CHECK_EVERY ({CHECK_EVERY}: the chunk is renewed at the "
                              f"checks) and FLUSH_STEPS be a multiple of it; received {HISTORY_CHUNK}, {FLUSH_STEPS}")
        self.data, self.plant, self.layer = data, plant, layer
        self.rows = RowBuffer(sources, sizes, data.xpos.shape[0])
        self.hist = GrowingArray((6 * n_edges,), chunk=HISTORY_CHUNK)
        self.hist_true = GrowingArray((), chunk=HISTORY_CHUNK)
        self.body_ids = body_ids
        self.reads = tuple(reads)
        self.stream = stream
        self._fused, self._count = True, [0, 0]

    def flush(self) -> None:
        """Write what is new (the steps, the rows, their poses) to the stream, if there is one."""
        if self.stream is None:
            return
        written = self.written  # the kernel's count on the fast path, the stage's own stage by stage
        if self.hist.taken < written:
            self.stream.append("steps", {"edges": self.hist.peek(written), "bar_spring": self.hist_true.peek(written)})
            self.hist.release(written)
            self.hist_true.release(written)
        self.rows.flush(self.stream)

    def collect(self, n_steps: int) -> tuple[dict, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The record after the loop: the rows (field → (T, ...), ``k`` as integers), the first ``n_steps`` steps'
        history (at least one row: NaN for a run that took no step) and spring force, the rows' body poses
        (T, nbody, 3|4). With a stream, everything is flushed, the stream closed and read back (the same bits)."""
        rows = self.rows
        if rows.count and rows.pos.rows < rows.count:
            rows._pad_poses(rows.count)
        if self.stream is None:
            pos, quat = rows.poses()
            return (rows.arrays(), self.hist.view(max(n_steps, 1)), self.hist_true.view(max(n_steps, 1)), pos,
                    quat)
        self.flush()
        self.stream.close()
        back = read_stream(self.stream.folder, rows=rows.count)
        return back.rows, *back.history(n_steps), back.xpos, back.xquat

    @property
    def written(self) -> int:
        """Per-step entries written so far."""
        return self.layer.history_written if self._fused else self._count[1]

    def bind(self, step: FusedStep) -> tuple[StepFunction | None, StepFunction, StepFunction, StepFunction]:
        """(the per-step history at step k — None when ``step`` fuses it into the impedance step's compiled tail,
        :meth:`~sim.impedance.ImpedanceLayer.bind_history` —, a row at step k, after physics step k: the poses of a
        row just written, before the checks every :data:`CHECK_EVERY` steps at step k: room in the history for the
        next :data:`CHECK_EVERY` steps, and with a stream every :data:`~sim.record.stream.FLUSH_STEPS` steps the
        flush)."""
        hist, hist_true, rows, layer = self.hist, self.hist_true, self.rows, self.layer
        qfrc_passive, axial_dof = self.data.qfrc_passive, self.plant.axial_dof
        xpos, xquat = self.data.xpos, self.data.xquat
        reads = self.reads
        pending = False
        self._fused = fused = step.history
        count = self._count  # (the next row of the current chunk, rows written in all): the stage's own history
        chunk: list[np.ndarray] = [np.zeros(0), np.zeros(0)]
        edge_out = layer.edge_out

        def new_chunk() -> None:
            if fused:
                layer.bind_history(hist.new_chunk(), hist_true.new_chunk(), qfrc_passive, axial_dof)
            else:
                chunk[:] = hist.new_chunk(), hist_true.new_chunk()
                count[0] = 0

        def history(k: int) -> None:  # what finish_step writes when fused: this step's edge values, the spring
            i = count[0]
            chunk[0][i] = edge_out
            if axial_dof >= 0:
                chunk[1][i] = qfrc_passive[axial_dof]
            count[0], count[1] = i + 1, count[1] + 1

        flush, streaming = self.flush, self.stream is not None

        def make_room(k: int) -> None:  # rows k+1 … k+CHECK_EVERY are written before the next call
            used = layer.history_rows if fused else count[0]
            if used + CHECK_EVERY >= HISTORY_CHUNK:  # go on in a new chunk, this one kept to its rows written
                hist.trim_last(used)
                hist_true.trim_last(used)
                new_chunk()
            if streaming and k % FLUSH_STEPS == 0:
                flush()

        def row(k: int) -> None:
            nonlocal pending
            for read in reads:
                read()
            rows.append(k)
            pending = True

        def after_physics(k: int) -> None:  # the poses of the row just written (state t_k): mj_step's forward pass
            nonlocal pending  # made them
            if pending:
                rows.set_poses(xpos, xquat)
                pending = False

        new_chunk()
        return None if fused else history, row, after_physics, make_room


class Physics:
    """The physics step: the torques and the platform command into MuJoCo's ctrl (where they are not views of it),
    ``mj_step``, the controller's Euler step of ξ_d (:meth:`~sim.impedance.ImpedanceLayer.advance`), the row's
    poses, the step hooks' ``after_step``."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, plant: Plant, layer: ImpedanceLayer,
                 actuate: Actuate, platform: Platform, after_hooks: Sequence[StepFunction],
                 after_row: StepFunction) -> None:
        self.model, self.data, self.plant, self.layer = model, data, plant, layer
        self.actuate, self.platform, self.after_hooks, self.after_row = actuate, platform, after_hooks, after_row

    def bind(self, step: FusedStep) -> StepFunction:
        """The stage's call. When ``step`` fuses the advance, the controller's Euler step is deferred to the next
        step's first compiled call (:meth:`~sim.impedance.ImpedanceLayer.defer_advance`; only without step hooks,
        which read ξ_d after it); with the torques and the command views of MuJoCo's ctrl as well, the call is then
        ``mj_step`` and the row's poses only."""
        m, d, ctrl = self.model, self.data, self.data.ctrl
        mj_step, advance, after_row = mujoco.mj_step, self.layer.advance, self.after_row
        arm_idx = None if self.actuate.ctrl_slice else self.plant.arm_actuators
        plat_idx = None if self.platform.ctrl_slice else self.plant.platform_actuators
        tau, cmd = self.actuate.applied, self.platform.applied
        after = tuple(self.after_hooks)
        deferred = step.advance
        if deferred:
            if after:
                raise ConfigError("FusedStep.advance: step hooks read ξ_d after the physics step; its Euler step "
                                  "cannot be deferred")
            self.layer.defer_advance()
            if arm_idx is None and plat_idx is None:
                def physics_only(k: int) -> None:
                    mj_step(m, d)
                    after_row(k)
                return physics_only

        def physics(k: int) -> None:
            if arm_idx is not None:
                ctrl[arm_idx] = tau
            if plat_idx is not None:
                ctrl[plat_idx] = cmd
            mj_step(m, d)
            if not deferred:  # its Euler step now (the hooks read ξ_d)
                advance()
            for call in after:
                call(k)
            after_row(k)
        return physics
