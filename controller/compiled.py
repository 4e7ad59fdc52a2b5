"""A team controller compiled like the linear gains: its update as one compiled kernel on the observation's buffers.

A :class:`controller.team.TeamController` runs in Python at its rate; the loop builds a
:class:`~controller.team.TeamObservation` for it and calls ``compute_input``. A controller that subclasses
:class:`CompiledTeamController` declares, besides that Python method (its readable reference twin), a compiled
kernel — a numba ``@njit`` function — that the loop calls instead, at the same rate, on the observation's own
buffers, without building an observation object or calling Python:

    kernel(t, obs, *args) -> None

``t`` [s]; ``obs`` the stage's workspace (a numba structref, :class:`sim.control_arrays.ControlArrays`) whose fields
``obs.x``, ``obs.wrench``, ``obs.f_int``, ``obs.f_edge``, ``obs.platform_pose``, ``obs.platform_velocity`` are the
observation's arrays (SI units, world frame, as :class:`~controller.team.TeamObservation`'s: read them, do not write
them) and ``obs.u`` (N, 6) the kernel's output, per robot [ξ̇_d ; f_d] [m/s, N], written in full at every update
(the loop copies it, checks it is finite, and holds it until the next update); ``args`` are the arrays (and
numbers, or a numba structref of them) the controller hands over in its :class:`ControlKernel`: its gains and its state, which the kernel updates
in place (a kernel keeps no state of its own). One argument for the whole observation, because numba unboxes every
array argument at every call (its cost: docs/speed.md). :meth:`CompiledTeamController.compile_kernel` is called
once per run, after ``reset(team)``, and returns the kernel with fresh state.

The Python ``compute_input`` stays the reference: :class:`PythonTwin` wraps a compiled controller so that the loop
runs its Python method instead (the tests compare the two, record against record). A controller that is not a
:class:`CompiledTeamController` runs in Python, unchanged. How to write one: docs/controllers.md ("Compiling your
controller"); the built-ins' kernels: :mod:`controller.baselines.kernels`.

This module is engine-free and imports no numba: the kernel is checked to be a numba dispatcher by the loop
(:mod:`sim.compiled_control`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from controller.team import TeamDescription, TeamObservation
from coopsim.errors import ConfigError


@dataclass(frozen=True, eq=False)
class ControlKernel:
    """A compiled update: ``function`` (a numba ``@njit`` dispatcher with the signature of the module docstring)
    and ``args`` (what it takes after ``obs``: numpy arrays, numbers, or what else numba passes in, e.g. a structref
    holding several arrays — one argument to unbox instead of several; their types fixed for the run; the arrays the
    kernel writes are the controller's state). ``name`` is for messages. Whether the function is numba's and
    compiles for its arguments is checked by the loop (:class:`sim.compiled_control.CompiledControl`)."""

    function: Callable[..., Any]
    args: tuple = ()
    name: str = "kernel"

    def __post_init__(self) -> None:
        if not callable(self.function):
            raise ConfigError(f"ControlKernel {self.name!r}: function must be a numba @njit function; received "
                              f"{type(self.function).__name__}")
        if not isinstance(self.args, tuple):
            raise ConfigError(f"ControlKernel {self.name!r}: args must be a tuple of arrays and numbers; received "
                              f"{type(self.args).__name__}")


class CompiledTeamController:
    """The declaration that a team controller has a compiled update (see the module docstring): subclasses define
    ``name``, ``rate_hz``, ``reset``, ``compute_input`` (the Python reference) and :meth:`compile_kernel`."""

    name: str
    rate_hz: float | None

    def reset(self, team: TeamDescription) -> None:
        raise NotImplementedError

    def compute_input(self, obs: TeamObservation) -> np.ndarray:
        raise NotImplementedError

    def compile_kernel(self) -> ControlKernel:
        """The compiled update with fresh state (called after :meth:`reset`; the same input as
        :meth:`compute_input` from the same state, to the stated tolerance of each controller)."""
        raise NotImplementedError


class PythonTwin:
    """A compiled controller run through its Python ``compute_input`` (the reference twin): the same name, rate,
    reset and state; the loop sees a plain :class:`~controller.team.TeamController`."""

    def __init__(self, controller: CompiledTeamController) -> None:
        if not isinstance(controller, CompiledTeamController):
            raise ConfigError(f"PythonTwin: expected a CompiledTeamController; received "
                              f"{type(controller).__name__}")
        self.controller = controller
        self.name = controller.name
        self.rate_hz = controller.rate_hz

    def reset(self, team: TeamDescription) -> None:
        self.controller.reset(team)

    def compute_input(self, obs: TeamObservation) -> np.ndarray:
        return self.controller.compute_input(obs)
