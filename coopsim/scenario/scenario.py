"""A scenario: one frozen, validated description of a team, its object, its goal, its design and its run.

Every layer reads it: :meth:`Scenario.design_config` gives the design problem (its start is the scene's home grip
points, its goal the scenario's goal: one source), :attr:`Scenario.team` the scene's layout (a
:class:`models.layout.SceneLayout`: ``models.build`` writes or finds its MJCF file, ``sim.scene.load_scene`` loads
it), :attr:`Scenario.run` the run's settings
(:class:`~coopsim.scenario.run.RunSettings`). Built-ins are in :data:`SCENARIOS`
(``coopsim scenarios`` lists them); a TOML file describes another one, optionally starting from a built-in::

    name = "heavy_bar"                 # default: the file's stem
    base = "paper_bar"                 # a built-in to start from (default: paper_bar)
    description = "the paper's team with a 4 kg bar"
    edges = [[0, 1]]                   # rigid formation edges (0-based robots); default: the object's
    ic_shifts = [[0, 0, 0]]            # initial conditions: shifts of the home formation [m]

    [arms.my_ur5]                      # an arm model of the scenario's own, from a URDF: one table
    example_robot_data = "ur5"         # or urdf = "path/relative/to/this/file.urdf"
    flange_link = "tool0"              # every key: models.arms.urdf_arm
    tool_length = 0.12
    posture_deg = [0, -100, 60, -50, -90, 70]

    [team]                             # any subset; what is not given is the base's
    arms = ["lwr", "lwr"]              # arm model per robot (models.arms.ARMS, or the [arms.*] tables)
    mounts = [[0, 0.28, 0], [0, -0.28, 0]]   # per arm on the platform top: x [m], y [m], yaw [deg]
    grips = [[1.769, 2.08, 1.0], [1.769, 1.52, 1.0]]   # home grip points, world [m]
    platform_home = [1.419, 1.8, 0]    # x [m], y [m], yaw [deg]
    tool_home_rpy_deg = [[0, 180, 0], [0, 180, 0]]   # per arm the tool at home in its heading frame [deg]:
                                       # [0, 180, 0] down (default), [0, 90, 0] forward (a side grasp)
    mount_tilts_deg = [[0, 0], [0, 0]]  # per arm the base's roll, pitch on the platform [deg] (default upright)
    bases = [0, 1]                     # per arm the base (0-based) it stands on (default: all on the one platform);
                                       # mounts are then in the frame of the arm's own base
    base_homes = [[1.419, 2.08, 0], [1.419, 1.52, 0]]  # per base x [m], y [m], yaw [deg] (with several bases
                                       # instead of platform_home; base 0's is the platform_home then)
    base_footprint = 0.25              # half side of each base's square footprint [m] (default 0.30); bases whose
                                       # footprints overlap at home are refused

    [object]                           # kind = "none" for no object
    kind = "bar"                       # bar | plate | box | none (models.objects)
    mass = 4.0                         # [kg]
    radius = 0.02                      # the kind's own dimensions [m]: bar radius / plate edge radius;
                                       # box: height, length, width
    grasp_points = [[...], ...]        # optional: the home grip points again, one per arm (sets team.grips)

    [goal]                             # either points, or a translation and yaw of the home formation
    translation = [-2.569, -2.75]      # of the formation's centroid [m]
    yaw_deg = 90                       # about the centroid's vertical [deg]
    # points = [[-1.08, -0.95, 1.0], [-0.52, -0.95, 1.0]]

    [design]                           # a preset and any DesignConfig field but the derived ones
    preset = "fast"
    q_bar = 1000.0

    [impedance]                        # coopsim.scenario.impedance.ImpedanceGains
    rot_stiffness = 400.0

    [run]                              # coopsim.scenario.run.RunSettings: every knob of a run
    duration = 60.0                    # the run's bound [s]
    platform_gain = 8.0                # [1/s]
    seed = 0                           # the run's random generator (used by imperfections)
    record_every = 10                  # [steps]; also record, stop_when_settled, settle_tol [m],
                                       # settle_speed [m/s], max_tracking_error [m], ramp_time [s], contacts

    [controller]                       # which controller the runs take (default relaxed): a built-in's
    name = "lqr_force"                 # name, or target = "path/file.py:Class" / "module:Class", and its
    kp = 1.0                           # parameters (validated by the controller's Params)

    [network]                          # coopsim.scenario.network: the robots talk over a network (off
    delay = 0.005                      # without the table): delay, jitter [s], rate [Hz], loss, loss_bad,
    loss = 0.1                         # p_gb, p_bg, graph, directed, belief, compile_perfect

    [imperfections.sensor]             # coopsim.scenario.imperfections: every table optional, all off by default
    noise_force = 0.5                  # σ [N] per axis; also noise_torque, bias_force, bias_torque,
                                       # filter_time_constant [s], delay_steps
    [imperfections.actuation]
    delay_steps = 2                    # torques reach the motors 2 ms late
    [imperfections.friction]           # arm_coulomb [N·m], arm_viscous [N·m·s/rad], grip_coulomb, grip_viscous
    [imperfections.platform]           # max_velocity, max_acceleration (x, y, yaw), lag [s]
    [[imperfections.pushes]]           # start [s], duration [s], force [N], point [m], torque [N·m]
    [imperfections.random_pushes]      # count, window [s], force_max [N], duration [s]
    [imperfections.model]              # payload_mass_error [kg], link_mass_error (relative σ),
                                       # platform_acceleration_known (true/false)
    [imperfections.load_friction]      # coefficient μ, radius [m]: hinge friction μ r |F|
    [imperfections.safety]             # max_wrist_force [N], max_torque_ratio, over_time [s], brake_time [s], ...
    [imperfections.grasp]              # friction_coefficient μ, grip_force [N], slip_damping [N·s/m]
    [imperfections.odometry]           # drift_per_metre, drift_per_radian, yaw_drift_per_metre [rad/m], random
                                       # walks σ [m/√m], [rad/√rad], noise_position [m], noise_yaw [rad]
    [imperfections.localisation]       # each base's own estimate (coopsim.scenario.localisation): a calibration
                                       # offset, odometry as above, a fix at fix_rate [Hz] with fix_latency [s];
                                       # [[imperfections.localisation]]: one table per base
    [[imperfections.platform]]         # one platform table per base (a single [imperfections.platform]: every base)

Unknown keys are rejected with the list of valid ones; a wrong value names its field (``object.mass``,
``team.grips[1]``, ...). Dotted paths (``object.mass``, ``design.q_bar``, ``run.seed``) name the same fields for
:func:`apply_overrides`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from controller.config import (
    DesignConfig,
    build_config_from_mapping,
    build_state_at_rest,
    list_field_names,
    preset,
)
from controller.limits import LIMITS_KEYS, Limits
from controller.registry import BUILT_IN, ControllerSpec
from controller.rigidity import list_all_pairs, validate_edges
from coopsim import paper
from coopsim.checks import check_number, check_table, freeze, read_table, read_toml_file
from coopsim.errors import ConfigError
from coopsim.resources import ResourceNotFoundError, describe_builtins, find_scenario_file
from coopsim.scenario.impedance import IMPEDANCE_FIELDS, ImpedanceGains
from coopsim.scenario.imperfections import (
    Imperfections,
    build_imperfections,
    list_base_platforms,
    list_imperfection_fields,
)
from coopsim.scenario.localisation import list_base_localisations
from coopsim.scenario.network import NETWORK_KEYS, NetworkSpec
from coopsim.scenario.run import RUN_KEYS, RunSettings
from models.arms.urdf_arm import build_arm_specs
from models.layout import BUILT_IN_LAYOUTS, SceneLayout
from models.objects import build_object_spec, get_object_kind, list_object_fields

_DERIVED_DESIGN_FIELDS = ("n_robots", "start", "goal", "edges", "ic_shifts")
"""DesignConfig fields a scenario derives (from its team, goal, edges and initial conditions)."""
DESIGN_FIELDS = tuple(k for k in list_field_names() if k not in _DERIVED_DESIGN_FIELDS)
"""The keys of a scenario's ``[design]`` table besides ``preset``."""
_DERIVED_NOTE = "(n_robots, start, goal, edges and ic_shifts come from the scenario's team, goal, edges and ic_shifts)"


@dataclass(frozen=True)
class GoalSpec:
    """The team's goal: explicit grip points ``points`` (N, 3) [m], or the home formation moved rigidly by
    ``translation`` (x, y) [m] of its centroid and turned by ``yaw_deg`` [deg] about the centroid's vertical."""

    points: tuple[tuple[float, float, float], ...] | None = None
    translation: tuple[float, float] = (0.0, 0.0)
    yaw_deg: float = 0.0

    def __post_init__(self) -> None:
        if self.points is not None:
            pts = np.asarray(self.points, dtype=float)
            if pts.ndim != 2 or pts.shape[1] != 3 or not np.all(np.isfinite(pts)):
                raise ConfigError(f"goal.points: expected finite (x, y, z) rows [m]; received {self.points!r}")
            object.__setattr__(self, "points", tuple(tuple(float(v) for v in p) for p in pts))
        t = np.asarray(self.translation, dtype=float)
        if t.shape != (2,) or not np.all(np.isfinite(t)):
            raise ConfigError(f"goal.translation: expected (x, y) [m]; received {self.translation!r}")
        object.__setattr__(self, "translation", (float(t[0]), float(t[1])))
        check_number(self.yaw_deg, "goal.yaw_deg")

    def compute_points(self, home: np.ndarray) -> np.ndarray:
        """The goal grip points (N, 3) [m] for the home grip points ``home`` (N, 3)."""
        if self.points is not None:
            if len(self.points) != len(home):
                raise ConfigError(f"goal.points: expected one point per robot ({len(home)}); received "
                                  f"{len(self.points)}")
            return np.asarray(self.points)
        c = home.mean(axis=0)
        a = math.radians(self.yaw_deg)
        R = np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])
        return (home - c) @ R.T + c + np.array([*self.translation, 0.0])


@dataclass(frozen=True)
class Scenario:
    """One team, object, goal, design and run; see the module docstring for every field and its units.

    ``team``: the scene's layout (arms, mounts, home grip points, platform home, object); ``edges``: the rigid
    formation edges (None: the object's — bar (0, 1), plate all pairs — or all pairs without an object);
    ``ic_shifts``: the initial conditions, shifts (S, 3) [m] of the home formation (the platform moves them);
    ``preset`` and ``design``: the design's base preset and overrides of its DesignConfig fields; ``impedance``: the
    impedance layer's rotational and posture gains; ``run``: bound, platform gain, seed.
    """

    name: str
    team: SceneLayout
    goal: GoalSpec
    description: str = ""
    edges: tuple[tuple[int, int], ...] | None = None
    ic_shifts: tuple[tuple[float, float, float], ...] = paper.IC_SHIFTS
    preset: str = "fast"
    design: Mapping[str, Any] | tuple = ()
    """Overrides of the preset's DesignConfig fields; stored as sorted (key, value) pairs (picklable, hashable)."""
    impedance: ImpedanceGains = field(default_factory=ImpedanceGains)
    run: RunSettings = field(default_factory=RunSettings)
    imperfections: Imperfections = field(default_factory=Imperfections)
    controller: ControllerSpec | None = None
    """The ``[controller]`` table: which controller the runs take when they are not told (None: ``relaxed``)."""
    network: NetworkSpec = field(default_factory=NetworkSpec)
    """The ``[network]`` table: how the robots talk to each other (off by default: every robot reads every other's
    state instantly and exactly)."""
    limits: Limits = field(default_factory=Limits)
    """The ``[limits]`` table: the hardware limits the controller is told, the governor's switch
    (:mod:`controller.limits`)."""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"name: expected a non-empty string; received {self.name!r}")
        if not isinstance(self.team, SceneLayout):
            raise ConfigError(f"team: expected a models.layout.SceneLayout; received {type(self.team).__name__}")
        n = self.team.n_arms
        if self.edges is not None:
            try:
                set_(self, "edges", validate_edges(self.edges, n))
            except ConfigError as exc:
                raise ConfigError(f"edges: {exc} (the team has {n} robots, 0..{n - 1})") from exc
        shifts = np.asarray(self.ic_shifts, dtype=float)
        if shifts.ndim != 2 or shifts.shape[1] != 3 or shifts.shape[0] < 1 or not np.all(np.isfinite(shifts)):
            raise ConfigError(f"ic_shifts: expected finite rows (dx, dy, dz) [m], at least one; received "
                              f"shape {shifts.shape}")
        if np.abs(shifts[:, 2]).max() > 0:
            raise ConfigError("ic_shifts: only horizontal shifts (dz = 0) can be made by moving the platform; "
                              f"received {shifts.tolist()}")
        set_(self, "ic_shifts", tuple(tuple(float(v) for v in row) for row in shifts))
        preset(self.preset)  # raises, listing the presets
        design = read_table(dict(self.design), DESIGN_FIELDS, "design", note=_DERIVED_NOTE)
        set_(self, "design", tuple(sorted((k, freeze(v)) for k, v in design.items())))
        if not isinstance(self.impedance, ImpedanceGains):
            raise ConfigError(f"impedance: expected an ImpedanceGains; received {type(self.impedance).__name__}")
        if self.controller is not None and not isinstance(self.controller, ControllerSpec):
            raise ConfigError(f"controller: expected a controller.registry.ControllerSpec or None; received "
                              f"{type(self.controller).__name__}")
        if not isinstance(self.network, NetworkSpec):
            raise ConfigError(f"network: expected a coopsim.scenario.network.NetworkSpec; received "
                              f"{type(self.network).__name__}")
        if not isinstance(self.run, RunSettings):
            raise ConfigError(f"run: expected a coopsim.scenario.RunSettings; received {type(self.run).__name__}")
        if not isinstance(self.imperfections, Imperfections):
            raise ConfigError(f"imperfections: expected a coopsim.scenario.imperfections.Imperfections; received "
                              f"{type(self.imperfections).__name__}")
        if not isinstance(self.limits, Limits):
            raise ConfigError(f"limits: expected a controller.limits.Limits; received {type(self.limits).__name__}")
        self.goal.compute_points(np.asarray(self.team.grips))  # checks the goal's size against the team
        list_base_localisations(self.imperfections, self.team.n_bases)  # one table, or one per base
        list_base_platforms(self.imperfections, self.team.n_bases)
        self.design_config()  # every design field is checked here, once, with its name

    # --- what the layers read ---------------------------------------------------------------------------------
    @property
    def n_robots(self) -> int:
        return self.team.n_arms

    @property
    def rigid_edges(self) -> tuple[tuple[int, int], ...]:
        """The rigid edges: ``edges``, or the object kind's default (``models.objects``: bar (0, 1), plate and box all
        pairs), or all pairs without an object."""
        if self.edges is not None:
            return self.edges
        if self.team.obj is not None:
            return get_object_kind(self.team.obj.kind).rigid_edges(self.n_robots)
        return tuple(list_all_pairs(self.n_robots))

    def design_config(self, preset_name: str | None = None) -> DesignConfig:
        """The design problem: the preset (``preset_name`` overrides the scenario's) with its ``design`` overrides,
        N robots starting at rest on the home grip points, the goal, the rigid edges and the initial conditions."""
        base = preset(preset_name or self.preset)
        home = np.asarray(self.team.grips, dtype=float)
        goal = self.goal.compute_points(home)
        values = {**dict(self.design), "n_robots": self.n_robots, "start": build_state_at_rest(self.team.grips),
                  "goal": build_state_at_rest(goal), "edges": self.rigid_edges, "ic_shifts": self.ic_shifts}
        try:
            return build_config_from_mapping(values, base)
        except ConfigError as exc:
            raise ConfigError(f"design: {exc}") from exc

    def without_object(self) -> Scenario:
        """The same team, goal and design with nothing in its hands (the rigid edges kept: the same design)."""
        team = dataclasses.replace(self.team, name=f"{self.team.name}_free" if self.team.obj else self.team.name,
                                   obj=None)
        if self.name == "paper_bar":  # the paper's free scene is a built-in of its own
            return SCENARIOS["paper_free"]()
        return dataclasses.replace(self, name=f"{self.name}_free" if self.team.obj else self.name, team=team,
                                   edges=self.rigid_edges)

    def describe(self) -> str:
        """One line: name, arms, object, goal."""
        obj = "no object" if self.team.obj is None else f"{self.team.obj.kind} {self.team.obj.mass:g} kg"
        arms = ", ".join(f"{self.team.arms.count(a)} × {a}" for a in dict.fromkeys(self.team.arms))
        if self.team.n_bases > 1:
            arms += f" on {self.team.n_bases} bases"
        return f"{self.name}: {arms}, {obj}, {len(self.rigid_edges)} rigid edge(s) — {self.description}"



# --- built-ins -------------------------------------------------------------------------------------------------
_PAPER_GOAL = GoalSpec(points=paper.GOAL_POSITIONS)
_PLATE_GOAL = GoalSpec(translation=(2.0, 1.0), yaw_deg=90.0)


def _paper_bar() -> Scenario:
    return Scenario("paper_bar", BUILT_IN_LAYOUTS["paper_bar"], _PAPER_GOAL, edges=((0, 1),),
                    description="the paper's experiment: two LWR-like arms on one platform carry a 2 kg bar "
                                "0.56 m long 3.8 m and turn it 90°")


def _paper_free() -> Scenario:
    return Scenario("paper_free", BUILT_IN_LAYOUTS["paper_free"], _PAPER_GOAL, edges=((0, 1),),
                    description="the paper's experiment without the bar (the formation is held by the gain alone)")


def _panda_bar() -> Scenario:
    return Scenario("panda_bar", BUILT_IN_LAYOUTS["panda_bar"], _PAPER_GOAL, edges=((0, 1),),
                    description="two Franka Panda arms (example-robot-data, Gaz et al. 2019 inertias) carry the "
                                "paper's bar along the paper's path")


def _three_arm_plate() -> Scenario:
    return Scenario("three_arm_plate", BUILT_IN_LAYOUTS["three_arm_plate"], _PLATE_GOAL,
                    description="three LWR-like arms 120° apart carry a 3 kg triangular plate 2.2 m and turn it "
                                "90° (all three edges rigid)")


def _four_arm_plate() -> Scenario:
    return Scenario("four_arm_plate", BUILT_IN_LAYOUTS["four_arm_plate"], _PLATE_GOAL,
                    description="four LWR-like arms carry a 3 kg rectangular plate 2.2 m and turn it 90° (all six "
                                "pairs rigid)")


_PAPER_MOVE = GoalSpec(translation=(-2.569, -2.75), yaw_deg=90.0)
"""The paper's goal as a move of the home formation: the same path for grip points at another height."""


def _ur5_bar() -> Scenario:
    return Scenario("ur5_bar", BUILT_IN_LAYOUTS["ur5_bar"], _PAPER_MOVE, edges=((0, 1),),
                    description="two UR5s (6 joints, no null space; example-robot-data URDF) carry the paper's bar "
                                "along the paper's path, 0.8 m high")


def _mixed_bar() -> Scenario:
    return Scenario("mixed_bar", BUILT_IN_LAYOUTS["mixed_bar"], _PAPER_GOAL, edges=((0, 1),),
                    description="an LWR-like arm and a UFACTORY xArm7 (example-robot-data URDF) carry the paper's "
                                "bar along the paper's path")


def _four_arm_box() -> Scenario:
    return Scenario("four_arm_box", BUILT_IN_LAYOUTS["four_arm_box"], _PLATE_GOAL,
                    description="four LWR-like arms around a 3 kg box, each holding a side face (tools "
                                "horizontal), carry it 2.2 m and turn it 90° (all six pairs rigid)")


def _ur5_panda_bar() -> Scenario:
    return Scenario("ur5_panda_bar", BUILT_IN_LAYOUTS["ur5_panda_bar"], _PAPER_MOVE, edges=((0, 1),),
                    description="a UR5 (6 joints, no posture term) and a Franka Panda (7 joints) carry the paper's "
                                "bar along the paper's path, 0.8 m high: a team of different joint counts")


def _two_base_bar() -> Scenario:
    return Scenario("two_base_bar", BUILT_IN_LAYOUTS["two_base_bar"], _PAPER_GOAL, edges=((0, 1),),
                    description="the paper's experiment with each LWR-like arm on its own base (two 0.5 m bases where "
                                "the paper's arms stand): the same bar, grip points and goal as paper_bar")


def _four_base_box() -> Scenario:
    return Scenario("four_base_box", BUILT_IN_LAYOUTS["four_base_box"], _PLATE_GOAL,
                    description="four_arm_box with each arm on its own base around the 3 kg box (the arms where "
                                "four_arm_box mounts them): carry it 2.2 m and turn it 90° (all six pairs rigid)")


def _six_base_ring() -> Scenario:
    return Scenario("six_base_ring", BUILT_IN_LAYOUTS["six_base_ring"], _PLATE_GOAL,
                    description="six mobile manipulators, one LWR-like arm on each base, around a 6 kg hexagonal "
                                "plate 1.5 m across: carry it 2.2 m and turn it 90° (all 15 pairs rigid)")


#: built-in scenario name → factory
SCENARIOS: Mapping[str, Callable[[], Scenario]] = MappingProxyType({
    "paper_bar": _paper_bar,
    "paper_free": _paper_free,
    "panda_bar": _panda_bar,
    "three_arm_plate": _three_arm_plate,
    "four_arm_plate": _four_arm_plate,
    "ur5_bar": _ur5_bar,
    "mixed_bar": _mixed_bar,
    "four_arm_box": _four_arm_box,
    "ur5_panda_bar": _ur5_panda_bar,
    "two_base_bar": _two_base_bar,
    "four_base_box": _four_base_box,
    "six_base_ring": _six_base_ring,
})
#: the paper scenes' old names (``--scene bar|free``), kept so that existing scripts do not break
ALIASES: Mapping[str, str] = MappingProxyType({"bar": "paper_bar", "free": "paper_free"})


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name (or alias), or a TOML scenario file: an existing path, or the name of one that
    ships with coopsim (``heavy_bar``, ``heavy_bar.toml``: :func:`coopsim.resources.find_scenario_file`). ConfigError
    listing the built-ins and the shipped files."""
    text = str(name_or_path)
    name = ALIASES.get(text, text)
    if name in SCENARIOS:
        return SCENARIOS[name]()
    return read_scenario_file(locate_scenario_file(text))


def locate_scenario_file(name_or_path: str | Path) -> Path | None:
    """The TOML file :func:`load_scenario` reads for ``name_or_path`` (an existing path wins, else a shipped file's
    name), None for a built-in (made in code, no file); ConfigError naming the built-ins and the shipped files."""
    text = str(name_or_path)
    if ALIASES.get(text, text) in SCENARIOS:
        return None
    try:
        return find_scenario_file(text)
    except ResourceNotFoundError:
        pass
    names = (f"built-in scenarios: {', '.join(SCENARIOS)} (aliases: "
             f"{', '.join(f'{a} = {b}' for a, b in ALIASES.items())}); scenario files shipped with coopsim: "
             f"{describe_builtins('scenario')}")
    path = Path(text)
    if path.suffix or len(path.parts) > 1:  # meant as a path
        problem = "is a directory" if path.is_dir() else "does not exist"
        raise ConfigError(f"scenario file {text!r} {problem}; expected the path of a .toml file, or a name: {names}")
    raise ConfigError(f"unknown scenario {text!r}; {names}; or the path of a .toml file")


# --- TOML -------------------------------------------------------------------------------------------------------
_TOP_KEYS = ("name", "base", "description", "edges", "ic_shifts", "arms", "team", "object", "goal", "design",
             "impedance", "run", "imperfections", "controller", "network", "limits")
_TEAM_KEYS = ("arms", "mounts", "grips", "platform_home", "postures", "tool_home_rpy_deg", "mount_tilts_deg", "bases",
              "base_homes", "base_footprint")
_OBJECT_KEYS = list_object_fields()
_GOAL_KEYS = tuple(f.name for f in dataclasses.fields(GoalSpec))
_RUN_KEYS = RUN_KEYS


def build_scenario(values: Mapping[str, Any], base: Scenario | None = None,
                   base_dir: str | Path | None = None) -> Scenario:
    """A scenario from a TOML-shaped mapping (see the module docstring) over ``base`` (or ``values["base"]``, else
    ``paper_bar``): what the mapping gives replaces the base's, field by field. ``base_dir``: the folder relative
    ``[arms.*]`` URDF paths start from (the scenario file's; default the working folder)."""
    values = read_table(values, _TOP_KEYS, "scenario")
    if "base" in values:
        base = load_scenario(str(values.pop("base")))
    base = base or SCENARIOS["paper_bar"]()
    team = base.team
    team_values = read_table(values.get("team", {}), _TEAM_KEYS, "team")
    obj_values = values.get("object")
    grips = team_values.get("grips")
    obj = team.obj
    if obj_values is not None:
        obj_values = dict(check_table(obj_values, "object"))  # its keys are the kind's own (models.objects)
        if "grasp_points" in obj_values:
            points = obj_values.pop("grasp_points")
            n_arms = len(team_values.get("mounts", team.mounts))
            if np.ndim(points) != 2 or len(points) != n_arms:
                raise ConfigError(f"object.grasp_points: expected one grasp point per arm ({n_arms}); received "
                                  f"{len(points) if np.ndim(points) == 2 else points!r}")
            grips = points
        obj = build_object_spec(obj_values, obj)
    layout_values: dict[str, Any] = {"obj": obj}
    if "arms" in values:
        own = {a.name: a for a in team.custom_arms}
        own.update({a.name: a for a in build_arm_specs(values["arms"], base_dir)})
        layout_values["custom_arms"] = tuple(own.values())
    if "arms" in team_values:
        layout_values["arms"] = tuple(team_values["arms"])
    if "mounts" in team_values:
        mounts = np.asarray(team_values["mounts"], dtype=float)
        if mounts.ndim != 2 or mounts.shape[1] != 3:
            raise ConfigError(f"team.mounts: expected rows (x [m], y [m], yaw [deg]); received {mounts.tolist()}")
        layout_values["mounts"] = tuple((m[0], m[1], math.radians(m[2])) for m in mounts)
    if grips is not None:
        layout_values["grips"] = tuple(tuple(g) for g in grips)
    if "platform_home" in team_values:
        x, y, yaw = team_values["platform_home"]
        layout_values["platform_home"] = (x, y, math.radians(yaw))
    layout_values.update(_read_bases(team_values))
    if "postures" in team_values:
        layout_values["postures"] = tuple(tuple(p) for p in team_values["postures"])
    for key, field_name in (("tool_home_rpy_deg", "tool_home_rpy"), ("mount_tilts_deg", "mount_tilts")):
        if key in team_values:
            rows = np.asarray(team_values[key], dtype=float)
            layout_values[field_name] = tuple(tuple(math.radians(v) for v in row) for row in np.atleast_2d(rows))
    name = str(values.get("name", base.name))
    if any(k != "obj" for k in layout_values) or obj != team.obj:
        n_arms = len(layout_values.get("mounts", team.mounts))
        if "arms" not in layout_values and n_arms != team.n_arms:
            layout_values["arms"] = (team.arms[0],) * n_arms
        if "postures" not in layout_values:
            layout_values["postures"] = None
        for field_name in ("tool_home_rpy", "mount_tilts"):
            if field_name not in layout_values and n_arms != team.n_arms:
                layout_values[field_name] = None
        team = dataclasses.replace(team, name=f"scene_{name}", **layout_values)
    if "platform_home" in team_values and team.n_bases > 1:
        raise ConfigError(f"team.platform_home: the team stands on {team.n_bases} bases; expected their poses in "
                          "team.base_homes (x [m], y [m], yaw [deg] per base) instead; received team.platform_home = "
                          f"{team_values['platform_home']!r}")
    goal = base.goal
    if "goal" in values:
        goal = read_table(values["goal"], GoalSpec, "goal")
    design_values = read_table(values.get("design", {}), ("preset", *DESIGN_FIELDS), "design", note=_DERIVED_NOTE)
    preset_name = str(design_values.pop("preset", base.preset))
    design = {**dict(base.design), **design_values}
    imp = base.impedance
    if "impedance" in values:
        imp = read_table(values["impedance"], ImpedanceGains, "impedance", base=imp)
    run = base.run
    if "run" in values:
        run = read_table(values["run"], RunSettings, "run", base=run)
    imperfections = base.imperfections
    if "imperfections" in values:
        imperfections = build_imperfections(values["imperfections"], base.imperfections)
    controller = base.controller
    if "controller" in values:
        controller = _build_controller_spec(values["controller"], base.controller)
    network = base.network
    if "network" in values:
        network = NetworkSpec.from_table(values["network"], base.network)
    limits = base.limits
    if "limits" in values:
        limits = read_table(values["limits"], Limits, "limits", base=limits)
    edges = values.get("edges", base.edges if team.n_arms == base.team.n_arms else None)
    return Scenario(name=name, team=team, goal=goal, description=str(values.get("description", base.description)),
                    edges=None if edges is None else tuple(tuple(e) for e in edges),
                    ic_shifts=tuple(tuple(s) for s in values.get("ic_shifts", base.ic_shifts)),
                    preset=preset_name, design=design, impedance=imp, run=run, imperfections=imperfections,
                    controller=controller, network=network, limits=limits)


def _read_bases(team_values: Mapping[str, Any]) -> dict[str, Any]:
    """The SceneLayout fields of ``team.bases``, ``team.base_homes`` (yaw in degrees) and ``team.base_footprint``
    that the table gives; the layout checks them (``models.bases``)."""
    out: dict[str, Any] = {}
    if "bases" in team_values:
        bases = team_values["bases"]
        if not isinstance(bases, list | tuple):
            raise ConfigError(f"team.bases: expected a list of base indices (0-based), one per arm; received "
                              f"{bases!r}")
        out["bases"] = tuple(bases)
    if "base_homes" in team_values:
        try:
            rows = np.asarray(team_values["base_homes"], dtype=float)
        except (TypeError, ValueError):
            rows = np.zeros((0,))
        if rows.ndim != 2 or rows.shape[1] != 3 or not np.all(np.isfinite(rows)):
            raise ConfigError(f"team.base_homes: expected rows (x [m], y [m], yaw [deg]), one per base; received "
                              f"{team_values['base_homes']!r}")
        out["base_homes"] = tuple((r[0], r[1], math.radians(r[2])) for r in rows)
    if "base_footprint" in team_values:
        out["base_footprint"] = team_values["base_footprint"]
    return out


def _build_controller_spec(table: Any, base: ControllerSpec | None) -> ControllerSpec | None:
    """The ``[controller]`` table over the base's: a new ``name``/``target`` starts from that controller's defaults
    (the base's parameters belong to another controller); parameters alone change the base's. ``name = "none"``
    clears it (the runs' own choice, default ``relaxed``)."""
    check_table(table, "controller", "a table (name or target, and parameters)")
    if table.get("name") == "none":
        return None
    if "name" in table or "target" in table or base is None:
        return ControllerSpec.from_table(table)
    key = "name" if base.target in BUILT_IN else "target"
    return ControllerSpec.from_table({key: base.target, **dict(base.params), **table})


def read_scenario_file(path: str | Path) -> Scenario:
    """A scenario from a TOML file (its name defaults to the file's stem); ConfigError naming the bad field."""
    path = Path(path)
    values = read_toml_file(path, "scenario file")
    values.setdefault("name", path.stem)
    try:
        return build_scenario(values, base_dir=path.parent)
    except (ConfigError, TypeError) as exc:
        raise ConfigError(f"scenario file {str(path)!r}: {exc}") from exc


def apply_overrides(scenario: Scenario, overrides: Mapping[str, Any]) -> Scenario:
    """``scenario`` with fields named by dotted paths replaced (``{"object.mass": 4.0, "design.q_bar": 100}``)."""
    nested: dict[str, Any] = {}
    for path, value in overrides.items():
        head, _, rest = str(path).partition(".")
        if head not in _TOP_KEYS or head in ("base", "arms"):  # an arm table is given whole, in a file
            raise ConfigError(f"unknown scenario field {path!r}; valid fields: "
                              f"{', '.join(list_scenario_fields())}")
        if head == "imperfections" and "." in rest:  # imperfections.<table>.<field>
            table, _, key = rest.partition(".")
            nested.setdefault(head, {}).setdefault(table, {})[key] = value
        elif rest:
            nested.setdefault(head, {})[rest] = value
        else:
            nested[head] = value
    return build_scenario({"name": scenario.name, **nested}, base=scenario)


def list_scenario_fields() -> tuple[str, ...]:
    """Every dotted path :func:`apply_overrides` accepts."""
    out = ["name", "description", "edges", "ic_shifts"]
    out += [f"team.{k}" for k in _TEAM_KEYS] + [f"object.{k}" for k in _OBJECT_KEYS]
    out += [f"goal.{k}" for k in _GOAL_KEYS] + ["design.preset"] + [f"design.{k}" for k in DESIGN_FIELDS]
    out += [f"impedance.{k}" for k in IMPEDANCE_FIELDS] + [f"run.{k}" for k in _RUN_KEYS]
    out += [f"imperfections.{k}" for k in list_imperfection_fields()]
    out += ["controller.name", "controller.target", "controller.<parameter>"]
    out += [f"network.{k}" for k in NETWORK_KEYS]
    out += [f"limits.{k}" for k in LIMITS_KEYS]
    return tuple(out)


__all__ = ["ALIASES", "SCENARIOS", "GoalSpec", "RunSettings", "Scenario", "apply_overrides", "build_scenario",
           "list_scenario_fields", "load_scenario", "locate_scenario_file", "read_scenario_file"]
