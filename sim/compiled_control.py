"""The control stage of a compiled team controller (:class:`controller.compiled.CompiledTeamController`).

The same stage as :class:`sim.stages.Control` — every ``period`` steps Pinocchio's kinematics of this step, the
observation's buffers filled in one compiled call (:func:`sim.observation.fill_observation`), the input u (N, 6)
checked (finite) and held in the layer's external input — with the controller's Python ``compute_input`` replaced
by its compiled kernel, called on those buffers directly: no observation object is built and no Python runs between
the fill and the kernel. The fill, the kernel and the copy into the layer's input are three compiled calls on one
workspace (:class:`sim.control_arrays.ControlArrays`), past numba's type dispatch (:func:`sim.entry.entry_point`:
the arguments are the stage's own, bound once). A kernel that raises, or writes a non-finite u, stops the run as
``controller_error`` (:class:`sim.stages.ControllerFailure`), as a Python controller's does.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np
from numba.core.registry import CPUDispatcher

from controller.compiled import CompiledTeamController, ControlKernel
from controller.team import check_input
from coopsim.errors import ConfigError
from sim.control_arrays import accept_control_input, fill_control_arrays, new_control_arrays
from sim.entry import entry_point
from sim.impedance.layer import ImpedanceLayer
from sim.observation import select_base_state
from sim.plant import Plant
from sim.stages import ControllerFailure, StepFunction


class CompiledControl:
    """:class:`sim.stages.Control` for a :class:`~controller.compiled.CompiledTeamController`: its kernel (from
    ``compile_kernel()``, called once when the stage is bound) at its rate on the observation's buffers. ``seconds``:
    the wall time spent in the kernel [s]."""

    def __init__(self, controller: CompiledTeamController, data: mujoco.MjData, plant: Plant, layer: ImpedanceLayer,
                 measured: np.ndarray, edges: np.ndarray, period: int, dt: float) -> None:
        self.controller, self.data, self.plant, self.layer = controller, data, plant, layer
        self.measured, self.edges, self.period, self.dt = measured, edges, int(period), float(dt)
        self.seconds = 0.0

    def compile(self) -> ControlKernel:
        """The controller's kernel, checked: a :class:`ControlKernel` of a numba ``@njit`` function."""
        name = self.controller.name
        try:
            kernel = self.controller.compile_kernel()
        except (ConfigError, KeyboardInterrupt):
            raise
        except BaseException as exc:  # the user's code: refused before the run, with its name
            raise ConfigError(f"controller {name!r}: compile_kernel() raised {type(exc).__name__}: {exc}") from exc
        if not isinstance(kernel, ControlKernel):
            raise ConfigError(f"controller {name!r}: compile_kernel() must return a controller.compiled."
                              f"ControlKernel; received {type(kernel).__name__}")
        if not isinstance(kernel.function, CPUDispatcher):
            raise ConfigError(f"controller {name!r}: its kernel must be a numba @njit function (a CPUDispatcher); "
                              f"received {type(kernel.function).__name__}")
        return kernel

    def bind(self) -> StepFunction:
        layer, plant = self.layer, self.plant
        n, period, dt, name = plant.n_robots, self.period, self.dt, self.controller.name
        kernel = self.compile()
        compute_kinematics, u = layer.compute_kinematics, np.zeros((n, 6))
        q, v, pose_idx, vel_idx = select_base_state(layer, plant)  # the bases as the robots believe them (Control's)
        obs = new_control_arrays(
            xi_d=layer.xi_d, xi=layer.xi, xi_dot=layer.xi_dot, R=layer.impedance_data.R, acc=layer.impedance_data.acc,
            wrench_map=layer.impedance_model.wrench_map, sens=self.measured, carried=layer.carried_mass,
            gravity=layer.impedance_model.gravity, edges=self.edges, qpos=q, qvel=v, pose_idx=pose_idx,
            vel_idx=vel_idx, u=u, u_in=layer.u_in)
        # compiled (or loaded from numba's cache) now, not inside the run's timed loop; called past numba's type
        # dispatch: the arguments are the stage's own, bound once, of the types just compiled for
        fill, accept = entry_point(fill_control_arrays, obs), entry_point(accept_control_input, obs)
        args = kernel.args
        try:
            call = entry_point(kernel.function, 0.0, obs, *args)
        except Exception as exc:  # numba's typing error: the kernel does not fit its arguments
            raise ConfigError(f"controller {name!r}: its kernel {kernel.name!r} does not compile for "
                              f"(t, obs, *args): {type(exc).__name__}: {exc}") from exc
        clock, stage = time.perf_counter, self

        def control(k: int) -> None:
            if k % period:
                return
            compute_kinematics()
            fill(obs)
            t0 = clock()
            try:
                call(k * dt, obs, *args)
            except KeyboardInterrupt:
                raise
            except BaseException as exc:  # the kernel raised (numba's exceptions carry their message)
                raise ControllerFailure(f"controller {name!r} raised {type(exc).__name__} at t = {k * dt:.3f} s: "
                                        f"{exc}") from exc
            stage.seconds += clock() - t0
            if not accept(obs):
                try:  # the one checker's message (controller.team.check_input)
                    check_input(u, n, name)
                except ConfigError as exc:
                    raise ControllerFailure(f"{exc} (at t = {k * dt:.3f} s)") from exc
                raise ControllerFailure(f"controller {name!r} wrote an unusable u at t = {k * dt:.3f} s")
        return control
