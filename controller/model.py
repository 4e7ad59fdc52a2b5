"""The linear team model of N impedance-controlled robots carrying one object (paper eqs. 1–14).

Per robot i (0-based), with Cartesian dimension 3:

    state  x_i = [ξ_d,i ; ξ_i ; ξ̇_i] ∈ R^9   desired position [m], position [m], velocity [m/s]
    input  u_i = [ξ̇_d,i ; f_d,i] ∈ R^6      desired velocity [m/s], desired force [N]

    M ξ̈_i = −D ξ̇_i + D ξ̇_d,i + f_d,i + (1/N) K Σ_j (ξ_d,j − ξ_j)

(the arms coupled through the object they carry: each one's spring term is the team's mean), so that, stacking
robot after robot, ẋ = A x + B u with A (9N × 9N) and B = blockdiag(B_ii) (9N × 6N):

    A_ii = [[0, 0, 0], [0, 0, I], [M⁻¹K/N, −M⁻¹K/N, −M⁻¹D]],   A_ij = [[0, 0, 0], [0, 0, 0], [M⁻¹K/N, −M⁻¹K/N, 0]]
    B_ii = [[I, 0], [0, 0], [M⁻¹D, M⁻¹]]

M [kg], D [N·s/m], K [N/m] are the 3 × 3 impedance matrices, equal for all robots (Assumption 1).

The same team without an object (``build_team_model(..., coupled=False)``) is N free arms, each on its own spring:

    M ξ̈_i = −D ξ̇_i + D ξ̇_d,i + f_d,i + K (ξ_d,i − ξ_i)

— the same B, and A with A_ii's spring block M⁻¹K (not M⁻¹K/N) and A_ij's zero. The design is the paper's (eq. 14);
this is the model a free team's motion follows: the governor's reference (:mod:`sim.governing`) and the MPC's plan
(:mod:`controller.mpc`) use it for a team without an object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coopsim.checks import check_n_robots, check_spd
from coopsim.errors import ConfigError

#: Cartesian dimension (translations only).
DIM = 3
#: state entries per robot: ξ_d, ξ, ξ̇
STATE_PER_ROBOT = 3 * DIM
#: input entries per robot: ξ̇_d, f_d
INPUT_PER_ROBOT = 2 * DIM


@dataclass(frozen=True, eq=False)
class TeamModel:
    """The team's ẋ = A x + B u, with the impedance matrices it came from and the state/input layout.

    Layout (0-based robot i): state ``[9i, 9i+3)`` is ξ_d,i, ``[9i+3, 9i+6)`` is ξ_i, ``[9i+6, 9i+9)`` is ξ̇_i;
    input ``[6i, 6i+3)`` is ξ̇_d,i, ``[6i+3, 6i+6)`` is f_d,i. The index methods return integer arrays of length 3;
    the ``*_indices`` properties return all robots' indices, robot after robot (length 3N).
    """

    A: np.ndarray
    B: np.ndarray
    n_robots: int
    imp_M: np.ndarray
    imp_D: np.ndarray
    imp_K: np.ndarray
    coupled: bool = True
    """True: the paper's eq. 14 (the arms coupled through a carried object); False: free arms (module docstring)."""

    @property
    def n_states(self) -> int:
        """9N."""
        return STATE_PER_ROBOT * self.n_robots

    @property
    def n_inputs(self) -> int:
        """6N."""
        return INPUT_PER_ROBOT * self.n_robots

    def _robot(self, i: int) -> int:
        if not 0 <= int(i) < self.n_robots:
            raise ConfigError(f"robot index {i} out of range; expected 0 <= i < {self.n_robots}")
        return int(i)

    def xi_d_index(self, i: int) -> np.ndarray:
        """State indices of ξ_d,i, the desired position of robot i."""
        return STATE_PER_ROBOT * self._robot(i) + np.arange(DIM)

    def xi_index(self, i: int) -> np.ndarray:
        """State indices of ξ_i, the position of robot i."""
        return STATE_PER_ROBOT * self._robot(i) + DIM + np.arange(DIM)

    def xi_dot_index(self, i: int) -> np.ndarray:
        """State indices of ξ̇_i, the velocity of robot i."""
        return STATE_PER_ROBOT * self._robot(i) + 2 * DIM + np.arange(DIM)

    def xi_d_dot_input_index(self, i: int) -> np.ndarray:
        """Input indices of ξ̇_d,i, the desired velocity of robot i."""
        return INPUT_PER_ROBOT * self._robot(i) + np.arange(DIM)

    def f_d_input_index(self, i: int) -> np.ndarray:
        """Input indices of f_d,i, the desired force of robot i."""
        return INPUT_PER_ROBOT * self._robot(i) + DIM + np.arange(DIM)

    @property
    def xi_d_indices(self) -> np.ndarray:
        """State indices of every ξ_d,i, robot after robot (3N)."""
        return position_indices(self.n_robots, offset=0)

    @property
    def xi_indices(self) -> np.ndarray:
        """State indices of every ξ_i, robot after robot (3N)."""
        return position_indices(self.n_robots, offset=DIM)

    @property
    def xi_dot_indices(self) -> np.ndarray:
        """State indices of every ξ̇_i, robot after robot (3N)."""
        return position_indices(self.n_robots, offset=2 * DIM)


def position_indices(n_robots: int, offset: int) -> np.ndarray:
    """State indices of one 3-vector per robot (``offset`` 0: ξ_d, 3: ξ, 6: ξ̇), robot after robot, length 3N."""
    return (STATE_PER_ROBOT * np.arange(n_robots)[:, None] + offset + np.arange(DIM)[None, :]).ravel()


def build_team_model(M: np.ndarray, D: np.ndarray, K: np.ndarray, n_robots: int, coupled: bool = True) -> TeamModel:
    """Build A (9N × 9N) and B (9N × 6N) of eq. 14 from the impedance M [kg], D [N·s/m], K [N/m] (3 × 3, SPD);
    ``coupled`` False: of N free arms instead, each on its own spring K (ξ_d,i − ξ_i) (module docstring).

    Raises :class:`~coopsim.errors.ConfigError` (or its :class:`~coopsim.errors.ShapeError`) if a matrix is not
    3 × 3, not symmetric or not positive definite, or if ``n_robots`` < 2.
    """
    n = check_n_robots(n_robots)
    M = check_spd(M, (DIM, DIM), "impedance M")
    D = check_spd(D, (DIM, DIM), "impedance D")
    K = check_spd(K, (DIM, DIM), "impedance K")
    M_inv = np.linalg.inv(M)
    MK = M_inv @ K / n if coupled else M_inv @ K
    MD = M_inv @ D
    eye = np.eye(DIM)

    A = np.zeros((STATE_PER_ROBOT * n, STATE_PER_ROBOT * n))
    B = np.zeros((STATE_PER_ROBOT * n, INPUT_PER_ROBOT * n))
    for i in range(n):
        r = STATE_PER_ROBOT * i
        for j in range(n) if coupled else (i,):
            c = STATE_PER_ROBOT * j
            A[r + 6 : r + 9, c : c + 3] = MK
            A[r + 6 : r + 9, c + 3 : c + 6] = -MK
        A[r + 3 : r + 6, r + 6 : r + 9] = eye
        A[r + 6 : r + 9, r + 6 : r + 9] = -MD
        u = INPUT_PER_ROBOT * i
        B[r : r + 3, u : u + 3] = eye
        B[r + 6 : r + 9, u : u + 3] = MD
        B[r + 6 : r + 9, u + 3 : u + 6] = M_inv
    for arr in (A, B, M, D, K):
        arr.setflags(write=False)
    return TeamModel(A=A, B=B, n_robots=n, imp_M=M, imp_D=D, imp_K=K, coupled=bool(coupled))
