"""The team-controller seam: what a controller is given and what it returns (engine-free, world frame, SI units).

Each control period the loop gives a controller a :class:`TeamObservation` — the time, every robot's paper state
x_i = [ξ_d,i ; ξ_i ; ξ̇_i], the measured wrist wrenches, the internal force per robot (eq. 6) and along every rigid
edge, the platform's pose and velocity — and the controller returns the paper's input per robot,

    u_i = [ξ̇_d,i ; f_d,i]   (desired velocity [m/s], desired force [N]),   u: (N, 6), world frame,

which the impedance layer realises (M ξ̈ + D (ξ̇ − ξ̇_d) + K (ξ − ξ_d) = f_d − f, eq. 1; ξ_d = ∫ ξ̇_d dt is integrated
by the loop, explicit Euler at the physics step). A controller may run slower than the physics (``rate_hz``; u is
held between updates) and keeps its own state, cleared by ``reset`` with the :class:`TeamDescription` of the run.

:class:`LinearGainController` is the designer's u = −K (x − x_e): the loop recognises it and compiles K into its
impedance map; its :meth:`~LinearGainController.compute_input` gives the same u for anyone calling it outside the loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Protocol, runtime_checkable

import numpy as np

from controller.model import DIM, INPUT_PER_ROBOT, STATE_PER_ROBOT
from controller.rigidity import validate_edges
from coopsim.checks import check_n_robots, check_number, check_shape, check_spd
from coopsim.errors import ConfigError, ShapeError

#: standard gravity in the world frame [m/s²]: the default of an engine-free team (controller.linear_team); a run in MuJoCo
#: passes its scene's (sim.plant.Plant.gravity, from the MJCF)
GRAVITY = (0.0, 0.0, -9.81)


def _frozen(value, shape, name: str) -> np.ndarray:
    arr = check_shape(value, shape, name)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class TeamDescription:
    """What does not change during a run; given to :meth:`TeamController.reset`. World frame, SI units.

    ``n_robots`` N ≥ 2; ``edges`` (E, 2) int, the rigid formation edges (0-based robots); ``home`` (N, 3) the home
    grip points [m] (the formation's shape; a run may start shifted from it, see the first observation);
    ``goal`` (N, 3) the goal grip points [m]; ``x_e`` (9N,) the goal state (ξ_d = ξ = goal, ξ̇ = 0); ``dt`` the
    physics step [s]; ``object_mass`` [kg] (0 without an object; the impedance layer already feeds its weight forward,
    eq. 2); ``gravity`` (3,) [m/s²]; ``imp_M`` [kg], ``imp_D`` [N·s/m], ``imp_K`` [N/m] (3, 3) the impedance of
    every grip point (Assumption 1); ``arm_base`` (N,) int, the base (0..B−1) each robot's arm stands on (None:
    every arm on one base), :attr:`n_bases` B (the observation's platform arrays are (3B,)).
    """

    n_robots: int
    edges: np.ndarray
    home: np.ndarray
    goal: np.ndarray
    x_e: np.ndarray
    dt: float
    imp_M: np.ndarray
    imp_D: np.ndarray
    imp_K: np.ndarray
    object_mass: float = 0.0
    gravity: np.ndarray = GRAVITY
    arm_base: np.ndarray | None = None

    @property
    def n_bases(self) -> int:
        """B, the bases the team's arms stand on."""
        return int(self.arm_base.max()) + 1

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        n = check_n_robots(self.n_robots)
        set_(self, "n_robots", n)
        edges = np.asarray(self.edges)
        if edges.ndim != 2 or edges.shape[1] != 2:
            raise ShapeError(f"TeamDescription.edges: expected shape (E, 2) but received {edges.shape}")
        edges = np.array(validate_edges(edges.tolist(), n), dtype=np.int64)
        edges.setflags(write=False)
        set_(self, "edges", edges)
        set_(self, "home", _frozen(self.home, (n, DIM), "TeamDescription.home [m]"))
        set_(self, "goal", _frozen(self.goal, (n, DIM), "TeamDescription.goal [m]"))
        x_e = _frozen(self.x_e, (STATE_PER_ROBOT * n,), "TeamDescription.x_e")
        blocks = x_e.reshape(n, 3, DIM)
        mismatch = max(float(np.abs(blocks[:, 0] - self.goal).max()), float(np.abs(blocks[:, 1] - self.goal).max()),
                       float(np.abs(blocks[:, 2]).max()))
        if mismatch > 1e-9:
            raise ConfigError("TeamDescription.x_e must be the goal at rest (ξ_d = ξ = goal, ξ̇ = 0); it differs "
                              f"from that by up to {mismatch:.3g}")
        set_(self, "x_e", x_e)
        set_(self, "dt", check_number(self.dt, "TeamDescription.dt [s]", 0.0, strict=True))
        set_(self, "object_mass", check_number(self.object_mass, "TeamDescription.object_mass [kg]", 0.0))
        set_(self, "gravity", _frozen(self.gravity, (DIM,), "TeamDescription.gravity [m/s²]"))
        for name in ("imp_M", "imp_D", "imp_K"):
            value = check_spd(getattr(self, name), (DIM, DIM), f"TeamDescription.{name}")
            value.setflags(write=False)
            set_(self, name, value)
        bases = np.zeros(n, np.int64) if self.arm_base is None else np.asarray(self.arm_base)
        if bases.shape != (n,) or not np.issubdtype(bases.dtype, np.integer) or bases.min() < 0 or \
                set(bases.tolist()) != set(range(int(bases.max()) + 1)):
            raise ConfigError(f"TeamDescription.arm_base: expected one base index 0..B−1 per robot ({n}), every "
                              f"base carrying an arm; received {bases.tolist()}")
        bases = bases.astype(np.int64)
        bases.setflags(write=False)
        set_(self, "arm_base", bases)

    @classmethod
    def at_rest(cls, home, goal, edges, imp_M, imp_D, imp_K, dt: float, object_mass: float = 0.0,
                gravity=GRAVITY) -> TeamDescription:
        """The description of a team going from ``home`` to ``goal`` (both (N, 3) [m]); x_e is the goal at rest."""
        goal = np.asarray(goal, float)
        zeros = np.zeros_like(goal)
        x_e = np.concatenate([goal, goal, zeros], axis=1).ravel() if goal.ndim == 2 else goal
        return cls(n_robots=len(goal), edges=edges, home=home, goal=goal, x_e=x_e, dt=dt, imp_M=imp_M,
                   imp_D=imp_D, imp_K=imp_K, object_mass=object_mass, gravity=gravity)


@dataclass(frozen=True, eq=False, slots=True)
class TeamObservation:
    """What a controller reads at one update; world frame, SI units; the arrays are read-only (the loop may hand out
    views of its own buffers, valid until the next update: copy what you keep).

    ``t`` [s]; ``x`` (N, 9) per robot [ξ_d ; ξ ; ξ̇] [m, m, m/s]; ``wrench`` (N, 6) the measured wrist wrench at the
    grip point [N, N·m] (force the robot exerts on the object, then torque); ``f_int`` (N, 3) the internal force per
    robot [N] (eq. 6, f_int,i = f°_i − mean_j f°_j); ``f_edge`` (E,) the internal force along each rigid edge [N]
    (½ (f_int,j − f_int,i)·e_ij, + = stretch); ``platform_pose`` (3B,) x [m], y [m], yaw [rad] of each of the
    team's B bases, flat and base-major (base b at 3b..3b+2; one shared base: (3,)); ``platform_velocity`` (3B,)
    [m/s, m/s, rad/s] likewise.

    Not validated when built (it is built every update); :func:`check_observation` checks one against a team.
    """

    t: float
    x: np.ndarray
    wrench: np.ndarray
    f_int: np.ndarray
    f_edge: np.ndarray
    platform_pose: np.ndarray
    platform_velocity: np.ndarray


def make_observation_factory(x: np.ndarray, wrench: np.ndarray, f_int: np.ndarray, f_edge: np.ndarray,
                             platform_pose: np.ndarray,
                             platform_velocity: np.ndarray) -> Callable[[float], TeamObservation]:
    """``new(t)`` → ``TeamObservation(t, x, wrench, f_int, f_edge, platform_pose, platform_velocity)``, the same
    (frozen) object, built faster: its slots are written through their descriptors instead of the frozen class's
    per-field ``object.__setattr__`` — for a loop that builds one per update over the same buffers (timing:
    docs/speed.md)."""
    cls, new = TeamObservation, object.__new__
    set_t, set_x, set_w, set_f, set_e, set_p, set_v = (
        getattr(TeamObservation, f.name).__set__ for f in fields(TeamObservation))

    def new_observation(t: float) -> TeamObservation:
        obs = new(cls)
        set_t(obs, t), set_x(obs, x), set_w(obs, wrench), set_f(obs, f_int), set_e(obs, f_edge)
        set_p(obs, platform_pose), set_v(obs, platform_velocity)
        return obs
    return new_observation


@runtime_checkable
class TeamController(Protocol):
    """A team controller: ``name`` (for messages and records), ``rate_hz`` (updates per second; None: every physics
    step), ``reset(team)`` before a run (clears its state), ``compute_input(obs)`` → u (N, 6) = per robot
    [ξ̇_d ; f_d] in the world frame [m/s, N]. The loop copies u, so a controller may reuse its output buffer."""

    name: str
    rate_hz: float | None

    def reset(self, team: TeamDescription) -> None: ...

    def compute_input(self, obs: TeamObservation) -> np.ndarray: ...


def check_observation(obs: TeamObservation, team: TeamDescription) -> None:
    """Raise :class:`ShapeError` if an array of ``obs`` does not have the shape ``team`` implies (for tests and for a
    loop's first update; not on the hot path)."""
    n, e = team.n_robots, len(team.edges)
    nb = 3 * team.n_bases
    shapes = {"x": (n, STATE_PER_ROBOT), "wrench": (n, 6), "f_int": (n, DIM), "f_edge": (e,), "platform_pose": (nb,),
              "platform_velocity": (nb,)}
    for key, shape in shapes.items():
        got = np.shape(getattr(obs, key))
        if got != shape:
            raise ShapeError(f"TeamObservation.{key}: expected shape {shape} but received {got}")


def check_input(u, n_robots: int, name: str) -> np.ndarray:
    """``u`` as a float array (N, 6), or ShapeError/ConfigError naming the controller ``name`` (wrong shape, not
    numeric, NaN/Inf). Cheap enough for every update (docs/speed.md)."""
    try:
        arr = np.asarray(u, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"controller {name!r} returned {type(u).__name__}, not a numeric array (N, 6) = "
                          f"({n_robots}, {INPUT_PER_ROBOT})") from exc
    if arr.shape != (n_robots, INPUT_PER_ROBOT):
        raise ShapeError(f"controller {name!r} returned u of shape {arr.shape}; expected ({n_robots}, "
                         f"{INPUT_PER_ROBOT}) = per robot [ξ̇_d ; f_d]")
    if not math.isfinite(float(arr.sum())):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ConfigError(f"controller {name!r} returned a non-finite u (robot {bad[0]}, entry {bad[1]}: "
                          f"{arr[tuple(bad)]})")
    return arr


def compute_update_period(rate_hz: float | None, dt: float, name: str = "controller") -> int:
    """Physics steps per controller update: 1 for ``rate_hz`` None, else 1 / (rate_hz · dt), which must be a whole
    number ≥ 1 (to 1e-9); ConfigError naming the controller otherwise."""
    if rate_hz is None:
        return 1
    rate = check_number(rate_hz, f"controller {name!r}: rate_hz [1/s]", 0.0, strict=True)
    steps = 1.0 / (rate * dt)
    k = round(steps)
    if k < 1 or abs(steps - k) > 1e-9 * max(1.0, steps):
        raise ConfigError(f"controller {name!r}: rate_hz {rate:g} is not the physics rate {1.0 / dt:g} Hz divided by "
                          f"a whole number (1/(rate·dt) = {steps:.6g}); e.g. {1.0 / dt:g}, {0.5 / dt:g}, "
                          f"{0.1 / dt:g}")
    return int(k)


class LinearGainController:
    """u = −K (x − x_e), K (6N × 9N) in the world frame, x the stacked paper state (robot after robot, each
    [ξ_d, ξ, ξ̇]). ``x_e`` (9N,) the goal state, or None: the team's ``x_e`` at :meth:`reset`. Runs every physics
    step (``rate_hz`` None); the loop compiles K into its impedance map instead of calling :meth:`compute_input`."""

    rate_hz: float | None = None

    def __init__(self, K, x_e=None, name: str = "linear") -> None:
        if not isinstance(name, str) or not name:
            raise ConfigError(f"LinearGainController: name must be a non-empty string; received {name!r}")
        self.name = name
        K = check_shape(K, ("6N", "9N"), f"gain {name!r}")
        n = K.shape[1] // STATE_PER_ROBOT
        if K.shape != (INPUT_PER_ROBOT * n, STATE_PER_ROBOT * n) or n < 2:
            raise ShapeError(f"gain {name!r}: expected shape (6N, 9N) for N >= 2 robots but received {K.shape}")
        K.setflags(write=False)
        self.K, self.n_robots = K, n
        self._x_e_given = None if x_e is None else _frozen(x_e, (STATE_PER_ROBOT * n,), f"gain {name!r}: x_e")
        self.x_e = self._x_e_given

    def reset(self, team: TeamDescription) -> None:
        """Check K against the team's size; take the team's x_e unless one was given."""
        if team.n_robots != self.n_robots:
            raise ShapeError(f"gain {self.name!r} is for {self.n_robots} robots (K {self.K.shape}); the team has "
                             f"{team.n_robots}")
        self.x_e = team.x_e if self._x_e_given is None else self._x_e_given

    def compute_input(self, obs: TeamObservation) -> np.ndarray:
        """u = −K (x − x_e) as (N, 6)."""
        if self.x_e is None:
            raise ConfigError(f"controller {self.name!r}: reset(team) must come before compute_input (no goal yet)")
        x = np.asarray(obs.x, float).reshape(-1)
        return (self.K @ (self.x_e - x)).reshape(self.n_robots, INPUT_PER_ROBOT)
