"""The 1 kHz loop: a team controller drives impedance-controlled arms on a following platform in a MuJoCo scene.

:func:`run_simulation` takes a design and a :class:`~coopsim.scenario.Scenario` — the plant is built from the
scenario it is given (its team: arms, mounts, grips, object), never from a name — and runs one controller from one
initial condition. Each 1 ms step (``mj_step``, implicitfast) is the named stages of :mod:`sim.stages`, in the order
the data flows: sense → control → impedance → platform → actuate → record (and monitor) → physics. ξ_d starts at ξ
(Assumption 2) and is integrated by the controller with explicit Euler at the physics step, ξ_d ← ξ_d + Δt ξ̇_d
(on the fast path, :class:`sim.fused_step.FusedStep`, by the next step's first compiled call where no step hook
reads ξ_d between: the same numbers).
The wrist sensors are MuJoCo's, one step old (computed inside the previous ``mj_step``); the ground truth of the
force along the bar is the ``bar_axial`` spring-damper force of the same instant (−qfrc_passive).

A team may stand on B separate bases (``SceneLayout.bases``): each is its own body with its own joints and servos,
follows its own arms (:mod:`sim.platform`, a law per base), and an initial condition's horizontal shift moves every
base alike; the platform arrays of the plant, the record and the observation are (3B,), base-major (one base: (3,)).

The imperfections of the scenario are pieces (:mod:`sim.pieces`) at those stages; one that is off costs
nothing, so the ideal run takes exactly the ideal path. Every random draw of a run comes from one
``numpy.random.Generator`` seeded with ``RunSettings.seed``. Every step stores each formation edge's force difference
and length, so peak and RMS internal force are taken at the full 1 kHz after the loop; rows (``run.npz``, the fields
of :mod:`sim.record.schema`) are recorded every ``record_every`` steps, and at the last step, into buffers that grow in
chunks (memory follows the run, not its bound).

Abnormal ends never lose data: the :class:`SimResult`'s ``stop_reason`` is one of :data:`STOP_REASONS` and its record
holds every row up to the stop (Ctrl-C included: ``interrupted``); ``SimResult.failed`` says whether it was abnormal
(``coopsim simulate`` then writes the files and exits with status 3, or 130 when interrupted). The checks run every
:data:`~sim.stages.CHECK_EVERY` steps (10 ms), whatever ``record_every`` is; bad input raises :class:`ConfigError`
before the run.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import os
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from controller.compiled import CompiledTeamController
from controller.formation import compute_heading_weights
from controller.io import select_gain
from controller.per_robot import RobotController
from controller.registry import LINEAR_GAINS, ControllerSpec, check_controller
from controller.team import (
    LinearGainController,
    ReportsRun,
    TeamController,
    TeamDescription,
    compute_update_period,
)
from coopsim.errors import ConfigError, describe_interrupt
from coopsim.scenario import RunSettings, Scenario, load_scenario
from models.layout import SceneLayout
from sim.compiled_control import CompiledControl
from sim.design_check import check_design, initial_offset
from sim.frame_map import fit_frame_map
from sim.fused_step import STAGE_BY_STAGE, FusedStep
from sim.governing import build_govern_stage
from sim.impedance.layer import ImpedanceLayer, SingularArmError, contiguous_slice
from sim.networked_control import NetworkedControl, select_network
from sim.pieces import ControlKnowledge, RunContext, StopReasons, build_pieces, collect_record_sources
from sim.plant import Plant, build_plant
from sim.platform import PlatformFollower, PlatformHome
from sim.record.rrd import BodyPoses, describe_body_shapes
from sim.record.schema import SAMPLED_FIELDS, RecordSources, RunRecord, assemble_record, field_shape
from sim.record.stream import StreamWriter, read_stream
from sim.scene import load_scene
from sim.stages import (
    CHECK_EVERY,
    HISTORY_CHUNK,
    Actuate,
    Control,
    ControllerFailure,
    Impedance,
    Monitor,
    Physics,
    Platform,
    RampIn,
    Record,
    Sense,
)
from sim.summary import RunFigures, summarize

GAINS = ("relaxed", "lqr")
"""The gains every design holds (``controller.io.Design.gains``; a design may hold more, e.g. ``decentralised``)."""
#: the loop's own stop reason → abnormal?
LOOP_STOP_REASONS = {
    "duration": False,  # ran the whole duration
    "settled": False,  # every robot within settle_tol of its goal and at rest
    "non_finite": True,  # NaN/Inf in the commanded torques or the state
    "mujoco_warning": True,  # MuJoCo raised a warning (e.g. it diverged and reset its data)
    "joint_limit": True,  # an arm joint reached its range
    "tracking_error": True,  # |ξ_i − ξ_d,i| exceeded max_tracking_error
    "singular": True,  # the grip-point Jacobians lost rank
    "singular_arm": True,  # a non-redundant arm's grip-point Jacobian came near a singularity: σ_min(J) < MIN_SINGULAR_VALUE
    "controller_error": True,  # the team controller raised, or returned a wrong shape or non-finite numbers
    "interrupted": True,  # Ctrl-C or SIGTERM (KeyboardInterrupt): the data up to the interrupt is kept
    "write_error": True,  # the streamed record could not be written (a full disk): what is on disk is kept
}
#: every stop reason → abnormal?: the loop's own and the imperfection pieces' declared ones (sim.pieces.PIECES)
STOP_REASONS: Mapping[str, bool] = StopReasons(LOOP_STOP_REASONS)


@dataclass(frozen=True)
class SimResult:
    """A run: its record (rows every ``record_every`` steps), body poses for the 3-D view, summary, stop reason (and
    a message saying why, for an abnormal stop), and what was run: the ``scenario``, its effective ``settings``,
    the ``controller``'s name and the initial condition ``ic``."""

    record: RunRecord
    poses: BodyPoses
    summary: dict[str, Any]
    stop_reason: str
    scenario: Scenario
    settings: RunSettings
    controller: str
    ic: int
    shapes: tuple = ()
    goal: np.ndarray | None = None
    """(N, 3) the grip points' goal in the scene [m]."""
    scene_file: str | None = None
    """The MJCF file of the run's scene (a built-in's committed file, or the cache's for a scenario file)."""
    stop_message: str = ""

    @property
    def failed(self) -> bool:
        return STOP_REASONS[self.stop_reason]


def estimate_record_bytes(plant: Plant, n_edges: int, settings: RunSettings) -> int:
    """The size of a run's record if it runs its whole ``duration`` [bytes]: the per-step edge series (6 E + 1
    floats per step) and a row every ``record_every`` steps (the sampled fields of :mod:`sim.record.schema` and the bodies'
    poses). A streamed run (``run_simulation(stream=...)``) puts about this much on disk and holds one chunk of each
    table in memory; a run that settles early takes only what it did."""
    sizes = {"T": 1, "N": plant.n_robots, "E": n_edges, "Q": plant.model.nq, "J": plant.layout.max_joints,
             "3B": 3 * plant.n_bases}
    row = 1 + sum(int(np.prod(field_shape(f, sizes))) for f in SAMPLED_FIELDS) + 7 * plant.model.nbody
    steps = int(round(settings.duration / float(plant.model.opt.timestep))) + 1
    rows = steps // settings.record_every + 2 if settings.record else 2
    return 8 * (steps * (6 * n_edges + 1) + rows * row)


def load_plant(scene: str | SceneLayout | Scenario) -> Plant:
    """The :class:`Plant` of a scenario's team (a :class:`Scenario`, its layout, or a built-in's name or alias),
    built once per process and shared by every run that asks for it (see :func:`_load_plant_of_layout`)."""
    if isinstance(scene, str):
        scene = load_scenario(scene)
    if isinstance(scene, Scenario):
        scene = scene.team
    return _load_plant_of_layout(scene)


def map_design_gains(design: Any, plant: Plant) -> dict[str, np.ndarray]:
    """The design's gains in the scene's (world) frame, as an ideal run maps them: the frame fitted from the
    design's start to the plant's home grip points (what a controller's ``build(gains)`` is given)."""
    data = mujoco.MjData(plant.model)
    data.qpos[:] = plant.home_qpos
    mujoco.mj_forward(plant.model, data)
    return fit_frame_map(np.asarray(design.x0)[0], data.site_xpos[plant.ee_site_ids].copy()).gains_to_sim(design.gains)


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


def _home_each_base(plant: Plant, poses: np.ndarray, xi_home: np.ndarray, heading: np.ndarray
                    ) -> tuple[PlatformHome, ...]:
    """Each base's :class:`PlatformHome` from the bases' home poses (3B,) and the grip points at home (N, 3) [m]:
    the centroid of its own arms, the whole formation's heading (``heading``: its weights (N, 2))."""
    if plant.n_bases == 1:
        return (PlatformHome.from_poses(poses, xi_home, heading),)
    return tuple(PlatformHome.from_poses(poses[3 * b : 3 * b + 3], xi_home, heading,
                                         members=np.flatnonzero(plant.arm_base == b))
                 for b in range(plant.n_bases))


def _one_joint_count(plant: Plant) -> bool:
    """Whether every arm has the same joint count (the per-joint record rows need no padding)."""
    return len(set(plant.layout.joint_counts)) == 1


def _pad_per_arm(flat: np.ndarray, columns: np.ndarray, shape: tuple[int, int]) -> Callable[[], np.ndarray]:
    """A row source for a per-joint field of arms of different joint counts: the flat (ΣJ_k,) ``flat`` placed at
    ``columns`` of an (N, max J_k) row (flat index), the missing joints NaN
    (:attr:`sim.impedance.ArmLayout.padded_columns`)."""
    row = np.full(shape, np.nan)
    cells = row.reshape(-1)  # a view: writing it fills ``row``

    def gather() -> np.ndarray:
        cells[columns] = flat
        return row
    return gather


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


def run_simulation(design: Any, scenario: Scenario, *, controller: Any = None, gain: str | None = None, ic: int = 0,
                   hooks: tuple = (), progress: Callable[[float], None] | None = None, plant: Plant | None = None,
                   stream: str | Path | None = None, fused_step: bool = True, **settings: Any) -> SimResult:
    """Run a team controller in ``scenario``'s scene from ``design.x0[ic]``.

    The controller: ``gain`` — a gain of the design by name (``relaxed``, ``lqr``, ``decentralised``: u = −K (x −
    x_e), compiled into the impedance map); or ``controller`` — a built-in's name (:data:`controller.registry.
    BUILT_IN`), ``"path/to/file.py:Class"`` / ``"module:Class"``, a :class:`controller.registry.ControllerSpec`
    (target and parameters) or a :class:`controller.team.TeamController` object; neither: the scenario's
    ``[controller]`` table, else ``relaxed``. A name that is the scenario's controller takes its parameters.
    ``design`` has the fields of ``controller.io.Design`` (gains, x_e, x0, edges, imp_M, imp_D, imp_K, n_robots);
    the plant is the scenario's team (built once per process; ``plant``: a private :class:`Plant` of that team, e.g.
    one with altered arrays for a test). ``settings``: fields of :class:`~coopsim.scenario.RunSettings` replaced for
    this run (``duration=5.0``, ``seed=3``, ``record_every=1``, ...; None keeps the scenario's). ``hooks``: objects
    with a ``before_step(k, state)`` and/or ``after_step(k, state)`` method (``state``: a :class:`RunState`), called
    around each physics step after the imperfections' own (dm_control's before_step / after_step; a live viewer is
    one: ``coopsim view``); a hook that raises KeyboardInterrupt ends the run as ``interrupted``. ``progress`` is
    called with the fraction of ``duration`` done, about 100 times. ``stream``: a folder (made if missing; by
    convention ``<run folder>/run.partial``, :data:`sim.record.stream.STREAM_DIR`) that receives the record while
    the run goes (:mod:`sim.record.stream`: memory stays bounded whatever the duration, and a killed run leaves its
    rows up to the last second on disk); the SimResult is read back from it, bit-identical to an in-memory run's;
    the folder stays until the caller removes it (:func:`sim.record.files.write_run_in_place` does, once the run's
    files are written). ``fused_step``: the step's fast path where it applies (:class:`sim.fused_step.FusedStep`:
    the same record, bit for bit); False runs every stage as its own call, in the documented order (the reference).
    Bad input raises :class:`ConfigError`; failures in the run are reported through ``stop_reason`` with the data
    so far.
    """
    return prepare_run(design, scenario, controller=controller, gain=gain, ic=ic, hooks=hooks, plant=plant,
                       stream=stream, fused_step=fused_step, **settings).execute(progress)


def prepare_run(design: Any, scenario: Scenario, *, controller: Any = None, gain: str | None = None, ic: int = 0,
                hooks: tuple = (), plant: Plant | None = None, stream: str | Path | None = None,
                fused_step: bool = True, **settings: Any) -> _Run:
    """The run :func:`run_simulation` makes (the same arguments, checked the same way), built but not started: its
    ``execute(progress)`` runs it to the end, its ``iterate(progress, pause)`` steps it (``coopsim.envs``)."""
    if not isinstance(scenario, Scenario):
        raise ConfigError(f"run_simulation: expected a coopsim.scenario.Scenario (load_scenario(name) gives one); "
                          f"received {type(scenario).__name__}")
    unknown = sorted(set(settings) - {f.name for f in dataclasses.fields(RunSettings)})
    if unknown:
        raise ConfigError(f"run_simulation: unknown run setting(s) {unknown}; valid: "
                          f"{', '.join(f.name for f in dataclasses.fields(RunSettings))}")
    run = scenario.run.replace(**settings)
    if isinstance(ic, bool) or not isinstance(ic, int | np.integer) or ic < 0:
        raise ConfigError(f"ic must be a row index >= 0 of the design's x0; received {ic!r}")
    choice = choose_controller(scenario, controller, gain)
    if plant is None:
        plant = load_plant(scenario.team)
    elif plant.n_robots != scenario.n_robots:
        raise ConfigError(f"plant: {plant.n_robots} robots, but scenario {scenario.name!r} has {scenario.n_robots}")
    check_design(design, plant.n_robots, int(ic))
    return _Run(design, scenario, run, choice, int(ic), plant, tuple(hooks), stream, bool(fused_step))


def choose_controller(scenario: Scenario, controller: Any = None, gain: str | None = None) -> str | ControllerSpec \
        | TeamController:
    """What :func:`run_simulation` runs (see there): a design gain's name (str), a :class:`ControllerSpec` or a
    controller object; ConfigError for a bad choice (an unknown name lists the built-ins)."""
    if gain is not None and controller is not None:
        raise ConfigError(f"give either gain ({gain!r}: a design gain) or controller ({controller!r}), not both")
    if gain is not None:
        if not isinstance(gain, str) or not gain:
            raise ConfigError(f"gain must be the name of one of the design's gains; received {gain!r}")
        return gain
    if controller is None:
        return scenario.controller if scenario.controller is not None else "relaxed"
    if isinstance(controller, ControllerSpec):
        return controller
    if isinstance(controller, str):
        own = scenario.controller
        if own is not None and own.target == controller:
            return own
        if controller in LINEAR_GAINS:
            return controller
        return ControllerSpec(controller)
    check_controller(controller, f"controller {type(controller).__name__}")
    return controller


class _Run:
    """One run: :meth:`__init__` builds the run's model, data, controller and stages; :meth:`execute` is the loop."""

    def __init__(self, design: Any, scenario: Scenario, settings: RunSettings, choice: Any, ic: int, plant: Plant,
                 hooks: tuple, stream: str | Path | None = None, fused_step: bool = True) -> None:
        self.scenario, self.settings, self.ic, self.plant = scenario, settings, ic, plant
        self.model = m = copy.copy(plant.model)  # this run's options (and imperfections), not the shared plant's
        imp = scenario.imperfections
        self.rng = rng = np.random.default_rng(settings.seed)  # every random draw of the run comes from it
        self.dt = float(m.opt.timestep)
        self.data = d = mujoco.MjData(m)
        self.pieces = pieces = build_pieces(imp, RunContext(plant, m, d, rng, self.dt, scenario.name))
        for piece in pieces:
            if "prepare_model" in piece.hooks:
                piece.prepare_model(m)
        flag = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
        m.opt.disableflags = (m.opt.disableflags & ~flag) | (0 if settings.contacts else flag)
        d.qpos[:] = plant.home_qpos
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        xi_home = d.site_xpos[plant.ee_site_ids].copy()
        self.edges = np.asarray(design.edges, int).reshape(-1, 2)
        heading = compute_heading_weights(xi_home, tuple(self.edges[0]) if len(self.edges) else (0, 1))
        homes = _home_each_base(plant, d.qpos[plant.platform_qpos], xi_home, heading)
        fmap = fit_frame_map(np.asarray(design.x0)[0], xi_home)
        shift = fmap.R @ initial_offset(design, ic)
        if abs(shift[2]) > 1e-9:
            raise ConfigError(f"initial condition {ic} moves the formation vertically by {shift[2]:.4f} m; "
                              "only horizontal shifts can be made by moving the platform")
        for b in range(plant.n_bases):  # every base by the same shift: the object hangs from the arms, it moves along
            d.qpos[plant.platform_qpos[3 * b : 3 * b + 2]] += shift[:2]
        mujoco.mj_forward(m, d)
        x_e = fmap.state_to_sim(np.asarray(design.x_e, float))
        self.goal = x_e.reshape(-1, 3, 3)[:, 1, :].copy()
        knowledge = ControlKnowledge(plant.pin_model, plant.payload_mass)
        for piece in pieces:
            if "prepare_control" in piece.hooks:
                piece.prepare_control(knowledge)
        imp = (np.asarray(design.imp_M, float), np.asarray(design.imp_D, float), np.asarray(design.imp_K, float))
        R = fmap.R  # the controller is told the impedance in the scene's (world) frame: R M Rᵀ
        self.team = team = TeamDescription(
            n_robots=plant.n_robots, edges=self.edges, home=xi_home, goal=self.goal, x_e=x_e, dt=self.dt,
            imp_M=R @ imp[0] @ R.T, imp_D=R @ imp[1] @ R.T, imp_K=R @ imp[2] @ R.T, object_mass=knowledge.payload_mass,
            gravity=plant.gravity, arm_base=plant.arm_base,
            limits=scenario.limits if scenario.limits.any else None, duration=settings.duration)
        self.controller = ctrl = self._build_controller(design, choice, fmap)
        self.controller_name = ctrl.name
        if not isinstance(ctrl, RobotController):  # a per-robot controller is reset per robot by its stage
            try:
                ctrl.reset(team)
            except KeyboardInterrupt:
                raise
            except BaseException as exc:  # the user's code: refused before the run, with its name
                raise ConfigError(f"controller {ctrl.name!r}: reset(team) raised {type(exc).__name__}: {exc}"
                                  ) from exc
        # the network the control goes through (the scenario's [network], or a perfect one for a per-robot
        # controller: sim.networked_control.select_network), None for today's path: a linear gain run every step is
        # compiled into the impedance map (the designed gains' path, and a perfect network's: the same bits); any
        # other controller writes the layer's external input at its rate (sim.stages.Control)
        self.network = select_network(ctrl, scenario.network, plant.n_robots, self.edges, self.dt)
        self.in_map = self.network is None and isinstance(ctrl, LinearGainController) and ctrl.rate_hz is None
        self.period = compute_update_period(ctrl.rate_hz, self.dt, ctrl.name)
        self.layer = ImpedanceLayer(
            knowledge.pin_model, plant.layout, ctrl.K if self.in_map else None, x_e, *imp,
            payload_mass=knowledge.payload_mass, dt=self.dt, gains=scenario.impedance, edges=self.edges,
            heading_weights=heading, platform_acceleration=knowledge.platform_acceleration_known,
            input="gain" if self.in_map else "external")
        self.follower = PlatformFollower(homes, gain=settings.platform_gain)
        self.govern = build_govern_stage(scenario.limits, settings, ctrl, self.in_map, self.layer, team, heading,
                                         d.site_xpos[plant.ee_site_ids], self.dt,
                                         carries_object=plant.scene.ids.object_body_id is not None, homes=homes)
        if self.govern is not None:
            self.controller_name = f"{ctrl.name}+governor"
        self.n_steps = int(round(settings.duration / self.dt))
        self._build_stages(hooks, stream, fused_step)
        self.result: SimResult | None = None
        """The run's SimResult, once :meth:`iterate` has ended."""

    @staticmethod
    def _build_controller(design: Any, choice: Any, fmap) -> TeamController:
        """The run's controller object: a design gain's :class:`LinearGainController` (its K mapped into the
        scene's frame), a spec's built controller (given the design's gains in the scene's frame) or the object."""
        if isinstance(choice, str):
            return LinearGainController(fmap.gain_to_sim(np.asarray(select_gain(design, choice), float)), name=choice)
        if isinstance(choice, ControllerSpec):
            gains = fmap.gains_to_sim(design.gains)
            try:
                return choice.build(gains)
            except (ConfigError, KeyboardInterrupt):
                raise
            except BaseException as exc:  # the user's code (its constructor): refused before the run, with its name
                raise ConfigError(f"controller {choice.target!r}: building it raised {type(exc).__name__}: {exc}"
                                  ) from exc
        return choice

    def _build_control(self) -> Control | CompiledControl | NetworkedControl | None:
        """The control stage: None for a linear gain run every step (compiled into the impedance map: :attr:`in_map`),
        else the team controller at its rate (:class:`~sim.stages.Control`, or :class:`~sim.compiled_control.
        CompiledControl` for a :class:`~controller.compiled.CompiledTeamController`: ``bind()`` and ``seconds``, what
        the loop uses of it), or through the network (:class:`~sim.networked_control.NetworkedControl`). Built after
        the sense stage (it reads what the controller measures)."""
        if self.network is not None:  # every robot its own u_i from what it received (sim.networked_control)
            return NetworkedControl(self.controller, self.data, self.plant, self.layer, self.sense.measured,
                                    self.edges, self.period, self.dt, self.network, self.rng, self.team)
        if self.in_map:
            return None
        # a compiled controller's kernel runs on the observation's buffers (sim.compiled_control), any other's
        # compute_input on a TeamObservation
        stage = CompiledControl if isinstance(self.controller, CompiledTeamController) else Control
        return stage(self.controller, self.data, self.plant, self.layer, self.sense.measured, self.edges,
                     self.period, self.dt)

    def _build_stages(self, hooks: tuple, stream: str | Path | None, fused_step: bool) -> None:
        """The step's stages (:mod:`sim.stages`) with their pieces, and the record's sources."""
        m, d, plant, layer, pieces = self.model, self.data, self.plant, self.layer, self.pieces
        state = RunState(m, d, layer, plant, self.dt, self.edges, self.rng)
        before = [functools.partial(h.before_step, state=state) for h in hooks if hasattr(h, "before_step")]
        after = [functools.partial(h.after_step, state=state) for h in hooks if hasattr(h, "after_step")]
        self.sense = Sense(d, plant, layer, pieces)
        self.ramp = RampIn(layer, self.settings.ramp_time, self.dt)
        self.control = self._build_control()
        self.actuate = Actuate(d, plant, pieces, before, self.n_steps)
        self.impedance = Impedance(layer, self.sense.measured, self.actuate.computed)
        self.platform = Platform(d, plant, layer, self.follower, pieces)
        # the step's fast path, chosen here once (the stages' own calls otherwise; the same bits either way)
        self.step = FusedStep.choose(state=self.sense.fusable, platform=self.platform.fusable, after_hooks=after) \
            if fused_step else STAGE_BY_STAGE
        self.monitor = Monitor(d, plant, layer, self.settings, pieces)
        has_object = plant.scene.ids.object_body_id is not None
        no_true = np.full((plant.n_robots, 3), np.nan)
        true_forces = np.zeros((plant.n_robots, 3)) if has_object else no_true
        zb = layer.zb
        sources = RecordSources(
            xi=layer.xi, xi_d=layer.xi_d, xi_dot=layer.xi_dot, u=layer.u, q=d.qpos,
            tau=self.actuate.applied if _one_joint_count(plant) else _pad_per_arm(
                self.actuate.applied, plant.layout.padded_columns, (plant.n_robots, plant.layout.max_joints)),
            f_wrist=layer.z[zb.wrench].reshape(plant.n_robots, 6)[:, :3],
            acc_command=layer.z[zb.acc].reshape(plant.n_robots, 3),
            f_object_true=true_forces,
            sensor_true=self.sense.raw, sensor_measured=self.sense.measured,
            disturbance=np.zeros(6), platform_command=self.platform.applied,
            platform_velocity=d.qvel[vel] if (vel := contiguous_slice(plant.platform_qvel)) else
            (lambda: d.qvel[plant.platform_qvel]),
            platform_believed=layer.q[pv] if (pv := contiguous_slice(plant.layout.platform_v_index)) else
            (lambda: layer.q[plant.layout.platform_v_index]),
            grip_slip=np.zeros(plant.n_robots) if has_object else np.full(plant.n_robots, np.nan),
        )
        # what the pieces declare they fill replaces the defaults above
        sources = dataclasses.replace(sources, **collect_record_sources(pieces))
        body_ids = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in plant.drawn_bodies])
        reads = (plant.scene.bind_grip_forces_true(d, m, true_forces),) if has_object else ()  # before each row
        sizes = {"N": plant.n_robots, "Q": m.nq, "J": plant.layout.max_joints, "3B": 3 * plant.n_bases}
        writer = None if stream is None else StreamWriter(stream, self._describe_stream(sizes, body_ids))
        self.record = Record(d, plant, layer, len(self.edges), sources, sizes, body_ids, reads=reads, stream=writer)
        self.history, self.record_row, after_row, self.make_room = self.record.bind(self.step)
        self.physics = Physics(m, d, plant, layer, self.actuate, self.platform, after, after_row)

    def _describe_stream(self, sizes: dict, body_ids: np.ndarray) -> dict:
        """What ``stream.json`` holds (:mod:`sim.record.stream`): how to read the tables back into a record, and what
        the run is."""
        plant = self.plant
        shapes = {f.name: list(field_shape(f, {**sizes, "T": 0})[1:]) for f in SAMPLED_FIELDS}
        return {
            "status": "running", "pid": os.getpid(), "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            "scenario": self.scenario.name, "controller": self.controller_name, "ic": self.ic,
            "seed": int(self.settings.seed),
            "settings": dataclasses.asdict(self.settings), "scene_file": str(plant.scene.path),
            "sizes": {**sizes, "E": len(self.edges)}, "nbody": int(self.model.nbody), "shapes": shapes,
            "dt": self.dt, "edges": self.edges.tolist(), "bar": plant.axial_dof >= 0,
            "has_object": plant.scene.ids.object_body_id is not None,
            "platform_qpos": np.asarray(plant.platform_qpos).tolist(), "arm_base": plant.arm_base.tolist(),
            "carried_mass": np.asarray(self.layer.carried_mass, float).tolist(), "gravity": plant.gravity.tolist(),
            "body_ids": np.asarray(body_ids).tolist(), "drawn_bodies": list(plant.drawn_bodies),
            "goal": self.goal.tolist(),
        }

    def execute(self, progress: Callable[[float], None] | None) -> SimResult:
        """The whole run: :meth:`iterate` to its end, then its :class:`SimResult`."""
        for _ in self.iterate(progress):
            pass
        return self.result

    def iterate(self, progress: Callable[[float], None] | None = None, pause: int = 0) -> Iterator[int]:
        """The loop over the stages (see the module docstring), as a generator; when it ends, :attr:`result` is the
        run's :class:`SimResult`. Ctrl-C ends it as ``interrupted`` with the data so far, a controller's failure as
        ``controller_error``, a singular Jacobian as ``singular`` (an arm's near a singularity as ``singular_arm``,
        naming the arm, σ_min(J) and the threshold).

        ``pause`` > 0 (a multiple of the controller's period): it yields k after the control stage of each step k
        that ``pause`` divides (k < the last step), before the impedance stage reads the layer's external input
        :attr:`ImpedanceLayer.u_in`: a caller stepping the run from outside (``coopsim.envs``) writes u there, then
        resumes it. 0 (:meth:`execute`): it never yields, and the stages run as one sequence (the same bits)."""
        settings, n_steps, rows = self.settings, self.n_steps, self.record.rows
        step = self.step
        control = None if self.control is None else self.control.bind()
        # the stages up to the row, in the documented order (a part the fast path fused binds to None); with a
        # pause, those up to the control stage first, then the rest
        govern = None if self.govern is None else self.govern.bind()
        stages = (self.sense.bind(step), self.ramp.bind(), govern, control, self.impedance.bind(),
                  self.platform.bind(step), self.actuate.bind(), self.history)
        before_record = tuple(f for f in (stages[:4] if pause else stages) if f is not None)
        after_control = tuple(f for f in stages[4:] if f is not None) if pause else ()
        record_row, make_room, monitor, physics = self.record_row, self.make_room, self.monitor.bind(), \
            self.physics.bind(step)
        every, recording = settings.record_every, settings.record
        progress_every = max(every, (n_steps // 100) // every * every)
        warnings = self.data.warning.number
        stop_reason, message = "duration", ""
        k = 0
        wall0 = time.perf_counter()
        try:
            for k in range(n_steps + 1):
                for stage in before_record:
                    stage(k)
                if pause:
                    if k % pause == 0 and k < n_steps:
                        yield k
                    for stage in after_control:
                        stage(k)
                if k % CHECK_EVERY == 0:
                    make_room(k)
                    found = monitor(k)
                    if found is not None:
                        stop_reason, message = found, self.monitor.message
                        if found != "settled":
                            break
                # a row every `every` steps (only the first without recording), and always the last one, so that
                # the summary's times are those of the run
                if k % every == 0 and (recording or not rows.count) or \
                        (stop_reason == "settled" or k == n_steps) and rows.last_step != k:
                    record_row(k)
                if progress is not None and k % progress_every == 0:
                    progress(k / n_steps)
                if k == n_steps:
                    break
                physics(k)
                if stop_reason == "settled":
                    break
        except GeneratorExit:  # closed while paused (a stepped run dropped before its end): nothing to finish
            raise
        except ControllerFailure as exc:
            stop_reason, message = "controller_error", str(exc)
        except ArithmeticError as exc:  # a compiled kernel divided by an overflowed value (a controller's u of 1e300)
            stop_reason, message = "non_finite", f"{type(exc).__name__} in the step at t = {k * self.dt:.3f} s: {exc}"
        except np.linalg.LinAlgError as exc:
            # a diverged MuJoCo resets its data, often to a singular pose: report the cause, not the symptom
            near = "singular_arm" if isinstance(exc, SingularArmError) else "singular"
            stop_reason = "mujoco_warning" if warnings.any() else near
            message = str(exc)
        except KeyboardInterrupt as exc:
            stop_reason, message = "interrupted", describe_interrupt(exc)
        except OSError as exc:  # the stream's write failed (a full disk): what is on disk stays readable
            if self.record.stream is None:
                raise
            stop_reason, message = "write_error", f"writing the record to {self.record.stream.folder} failed: {exc}"
        wall = time.perf_counter() - wall0
        if stop_reason == "settled":  # it ended after a physics step: its deferred advance, as the step would have
            self.layer.complete_advance()
        if rows.count and rows.pos.rows < rows.count:  # the last row's poses (the loop ended before stepping)
            mujoco.mj_kinematics(self.model, self.data)
            rows.set_poses(self.data.xpos, self.data.xquat)
        if progress is not None:
            progress(min(1.0, k / max(n_steps, 1)))
        self.result = self._finish(k, stop_reason, message, wall)

    def _finish(self, k: int, stop_reason: str, message: str, wall: float) -> SimResult:
        """The SimResult of a loop that ended at step ``k`` for ``stop_reason``: the record, the per-step edge
        series at the full rate, the summary's figures."""
        plant, layer, rec = self.plant, self.layer, self.record
        written = rec.written
        # the steps taken: all written for a normal end; an abnormal check leaves out the step it stopped at; an
        # interrupt (which may come anywhere in a step) keeps what was written
        n_done = {"duration": k + 1, "settled": k + 1, "interrupted": written}.get(stop_reason, k)
        n_done = min(n_done, written)
        try:
            rows, hist, spring, pos, quat = rec.collect(n_done)
        except OSError as exc:  # the last flush failed: the record as far as it is on disk
            stop_reason, message = "write_error", f"writing the record to {rec.stream.folder} failed: {exc}"
            back = read_stream(rec.stream.folder)
            rows, (hist, spring), pos, quat = back.rows, back.history(n_done), back.xpos, back.xquat
        record, f_axial, dist, f_true = assemble_record(
            rows, hist, spring, dt=self.dt, edges=self.edges, bar=plant.axial_dof >= 0,
            platform_qpos=plant.platform_qpos, carried_mass=layer.carried_mass, gravity=plant.gravity,
            arm_base=plant.arm_base)
        rest = record.rest_length
        body_ids = rec.body_ids
        poses = BodyPoses(t=record.t.copy(), names=plant.drawn_bodies, xpos=pos[:, body_ids], xquat=quat[:, body_ids])
        # the truth along the edges: the bar's spring at every step; otherwise the grips' true forces, at the rows
        true_axial = f_true if plant.axial_dof >= 0 else record.f_axial_true[np.isfinite(record.f_axial_true)]
        has_object = plant.scene.ids.object_body_id is not None
        figures = RunFigures(
            steps=k, wall_time=wall, peak_axial=float(np.abs(f_axial).max()),
            rms_axial=float(np.sqrt(np.mean(f_axial**2))),
            peak_axial_edges=np.abs(f_axial).max(axis=0).tolist(),
            rms_axial_edges=np.sqrt(np.mean(f_axial**2, axis=0)).tolist(),
            peak_axial_true=float(np.abs(true_axial).max()) if true_axial.size else math.nan,
            rms_axial_true=float(np.sqrt(np.mean(true_axial**2))) if true_axial.size else math.nan,
            has_object=has_object, seed=int(self.settings.seed),
            imperfections=tuple(self.scenario.imperfections.active),
            max_formation_error=float(np.abs(dist - rest).max()), clip_count=layer.clip_count,
            clip_steps=layer.clip_steps,
            controller_seconds=None if self.control is None else self.control.seconds,
            network=self.control.summarize_network() if isinstance(self.control, NetworkedControl) else None)
        summary = summarize(record, self.goal, figures, scenario=self.scenario.name,
                            controller=self.controller_name, ic=self.ic, settings=self.settings,
                            stop_reason=stop_reason, failed=STOP_REASONS[stop_reason], joint_range=plant.joint_range,
                            arm_qpos=plant.arm_qpos, torque_limit=plant.layout.torque_limit, stop_message=message,
                            # (a team of one joint count: the rows as they are; a gather would change the sums'
                            # order, and the effort's last bits)
                            tau_columns=None if _one_joint_count(plant) else plant.layout.padded_columns)
        if self.govern is not None:
            summary["governor"] = self.govern.describe(k)
        if isinstance(self.controller, ReportsRun):
            summary["controller_report"] = self.controller.describe_run()
        shapes = tuple(describe_body_shapes(self.model, plant.drawn_bodies))
        return SimResult(record=record, poses=poses, summary=summary, stop_reason=stop_reason,
                         scenario=self.scenario, settings=self.settings, controller=self.controller_name,
                         ic=self.ic, shapes=shapes, goal=self.goal.copy(), scene_file=str(plant.scene.path),
                         stop_message=message)


__all__ = ["CHECK_EVERY", "GAINS", "HISTORY_CHUNK", "LOOP_STOP_REASONS", "STOP_REASONS", "RunState", "SimResult",
           "estimate_record_bytes", "load_plant", "prepare_run", "run_simulation"]
