"""Per-robot control (engine-free, world frame, SI units): robot i computes its own input u_i = [ξ̇_d,i ; f_d,i]
(6,) [m/s, N] from its own fresh observation and the messages it has received from the others over the network
(:mod:`sim.network`), instead of one team controller reading everyone's state.

A :class:`RobotController` is one instance per robot: ``reset(team, robot)`` before a run, ``compute_input(obs,
received)`` → (6,) at its ``rate_hz`` (None: every physics step). It sees a :class:`RobotObservation` (its own time,
state, wrench and base) and the :class:`ReceivedMessages` (for every robot it hears: the belief of that robot's
state x_j = [ξ_d ; ξ ; ξ̇], with its send time and age). Nothing else of the team reaches it. In a scenario it is
named like a team controller, ``[controller] target = "path/file.py:Class"`` (a class deriving from
:class:`RobotController`, with an optional ``Params`` dataclass), and runs through the network of the scenario's
``[network]`` table (a perfect one without the table); the loop builds one instance per robot.

:class:`PerRobotGain` is the designed linear gain run this way: u_i = −K_i (x̂⁽ⁱ⁾ − x_e), K_i the rows 6i…6i+6 of
K (6N × 9N), x̂⁽ⁱ⁾ (9N,) robot i's belief of the team state (:func:`assemble_belief`: its own fresh x_i, the others'
as received). Its :meth:`~PerRobotGain.compute_input` is the readable reference; the loop runs the same arithmetic
compiled (:mod:`sim.networked_control`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from controller.model import INPUT_PER_ROBOT, STATE_PER_ROBOT
from controller.team import TeamDescription
from coopsim.checks import check_shape
from coopsim.errors import ConfigError, ShapeError


@dataclass(frozen=True, eq=False, slots=True)
class RobotObservation:
    """What robot ``robot`` reads of itself at one update (world frame; read-only arrays, valid until the next
    update): ``t`` [s]; ``x`` (9,) [ξ_d ; ξ ; ξ̇] [m, m, m/s]; ``wrench`` (6,) the measured wrist wrench at its grip
    point [N, N·m]; ``platform_pose`` (3,) its base's believed x [m], y [m], yaw [rad]; ``platform_velocity`` (3,)
    [m/s, m/s, rad/s]."""

    t: float
    robot: int
    x: np.ndarray
    wrench: np.ndarray
    platform_pose: np.ndarray
    platform_velocity: np.ndarray


@dataclass(frozen=True, eq=False, slots=True)
class ReceivedMessages:
    """What a robot believes of the robots it hears (M of them; read-only arrays): ``senders`` (M,) their indices;
    ``x`` (M, 9) their states [ξ_d ; ξ ; ξ̇] as last received (``network.belief = "hold"``) or extrapolated
    (``"extrapolate"``: ξ_d and ξ advanced by ξ̇ × ``age``, ξ̇ held); ``sent_at`` (M,) [s] the send time of that
    packet (0 before the first: the known start); ``age`` (M,) [s] now − sent_at."""

    senders: np.ndarray
    x: np.ndarray
    sent_at: np.ndarray
    age: np.ndarray


class RobotController(ABC):
    """One robot's controller (see the module docstring). Subclasses set ``name`` and may set ``rate_hz``."""

    name: str = "robot"
    rate_hz: float | None = None

    @abstractmethod
    def reset(self, team: TeamDescription, robot: int) -> None:
        """Before a run: the team (every robot's home and goal are common knowledge) and this robot's index."""

    @abstractmethod
    def compute_input(self, obs: RobotObservation, received: ReceivedMessages) -> np.ndarray:
        """u_i (6,) = [ξ̇_d,i ; f_d,i] [m/s, N], world frame."""


def assemble_belief(own: np.ndarray, robot: int, received: ReceivedMessages, n_robots: int) -> np.ndarray:
    """x̂⁽ⁱ⁾ (9N,): robot ``robot``'s own ``own`` (9,) and the received states at their senders' blocks; the blocks of
    robots it does not hear are NaN (a gain that uses them is refused before a run: sim.network.build_links)."""
    x_hat = np.full((n_robots, STATE_PER_ROBOT), np.nan)
    x_hat[np.asarray(received.senders, int)] = received.x
    x_hat[robot] = own
    return x_hat.reshape(-1)


def find_gain_uses(K: np.ndarray) -> np.ndarray:
    """(N, N) bool: robot i's input uses x_j (the block K_ij, rows 6i…6i+6 and columns 9j…9j+9, has a nonzero)."""
    n = K.shape[1] // STATE_PER_ROBOT
    return np.abs(np.asarray(K)).reshape(n, INPUT_PER_ROBOT, n, STATE_PER_ROBOT).max(axis=(1, 3)) > 0.0


class PerRobotGain(RobotController):
    """Robot i's share of the linear gain: u_i = −K_i (x̂⁽ⁱ⁾ − x_e). ``K`` (6N × 9N) world frame; ``x_e`` (9N,) or
    None (the team's at :meth:`reset`)."""

    def __init__(self, K, x_e=None, name: str = "linear") -> None:
        if not isinstance(name, str) or not name:
            raise ConfigError(f"PerRobotGain: name must be a non-empty string; received {name!r}")
        K = check_shape(K, ("6N", "9N"), f"gain {name!r}")
        n = K.shape[1] // STATE_PER_ROBOT
        if K.shape != (INPUT_PER_ROBOT * n, STATE_PER_ROBOT * n) or n < 2:
            raise ShapeError(
                f"gain {name!r}: expected shape (6N, 9N) for N >= 2 robots but received {K.shape}"
            )
        K.setflags(write=False)
        self.K, self.n_robots, self.name = K, n, name
        self._x_e_given = (
            None if x_e is None else check_shape(x_e, (STATE_PER_ROBOT * n,), f"gain {name!r}: x_e")
        )
        self.x_e, self.robot = self._x_e_given, -1

    @property
    def uses(self) -> np.ndarray:
        """(N, N) bool: whose states each robot's input uses (:func:`find_gain_uses`)."""
        return find_gain_uses(self.K)

    def reset(self, team: TeamDescription, robot: int) -> None:
        """Check K against the team; take the team's x_e unless one was given; this robot's rows."""
        if team.n_robots != self.n_robots:
            raise ShapeError(
                f"gain {self.name!r} is for {self.n_robots} robots (K {self.K.shape}); the team has "
                f"{team.n_robots}"
            )
        if (
            isinstance(robot, bool)
            or not isinstance(robot, int | np.integer)
            or not 0 <= robot < self.n_robots
        ):
            raise ConfigError(
                f"gain {self.name!r}: robot must be an index 0..{self.n_robots - 1}; received {robot!r}"
            )
        self.x_e = team.x_e if self._x_e_given is None else self._x_e_given
        self.robot = int(robot)

    def compute_input(self, obs: RobotObservation, received: ReceivedMessages) -> np.ndarray:
        """u_i = −K_i (x̂⁽ⁱ⁾ − x_e) (6,), summed over the blocks robot i uses only (an unheard robot's NaN block is
        never read when K_i's block is zero)."""
        if self.robot < 0:
            raise ConfigError(f"controller {self.name!r}: reset(team, robot) must come before compute_input")
        i, n = self.robot, self.n_robots
        x_hat = assemble_belief(obs.x, i, received, n)
        rows = self.K[INPUT_PER_ROBOT * i : INPUT_PER_ROBOT * (i + 1)]
        cols = np.repeat(self.uses[i], STATE_PER_ROBOT)
        return -rows[:, cols] @ (x_hat[cols] - self.x_e[cols])


__all__ = [
    "PerRobotGain",
    "ReceivedMessages",
    "RobotController",
    "RobotObservation",
    "assemble_belief",
    "find_gain_uses",
]
