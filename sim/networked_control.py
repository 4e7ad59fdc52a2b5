"""The control stage of a networked team: every robot computes its own u_i from its own fresh state and its belief
of the others, received over the network (:mod:`sim.network`), into the impedance layer's external input u_in.

:class:`NetworkedControl` is built from what :class:`sim.stages.Control` is built from, plus the
:class:`~coopsim.scenario.network.NetworkSpec`, the run's generator (the network draws from a child of it:
``rng.spawn``, which leaves the run's own sequence untouched) and the :class:`~controller.team.TeamDescription`.
Each step k: Pinocchio's kinematics of this step (:meth:`~sim.impedance.ImpedanceLayer.compute_kinematics`), then

- a linear gain (:class:`~controller.team.LinearGainController`, :class:`~controller.per_robot.PerRobotGain`): one
  compiled call, :func:`sim.robot_gain.step_networked_gain` — the network's step (:func:`sim.network.step_network`)
  and u_i = −K_i (x̂⁽ⁱ⁾ − x_e) for every robot (:mod:`sim.robot_gain`, over the blocks K_ij robot i uses);
- per-robot controllers (:class:`~controller.per_robot.RobotController`, one instance per robot): the network's
  step, then at the controllers' rate each robot's ``compute_input(obs, received)`` (6,), held in u_in.

The belief x̂_j⁽ⁱ⁾ of robot j at robot i is the last packet received on link j → i (``hold``), or with
``extrapolate`` that packet's ξ_d and ξ (entries 0–5 of x_j) advanced by its ξ̇ (entries 6–8) times its age
(k − send step) Δt; ξ̇ is held (the same for the gain and for a per-robot controller's ReceivedMessages.x).
Robot i's own x_i is always this step's.

:func:`select_network` says which path a run takes: None (today's: a linear gain compiled into the impedance map,
or a team controller through Control) or the resolved :class:`~sim.network.NetworkModel`.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Sequence

import mujoco
import numpy as np

from controller.per_robot import (
    PerRobotGain,
    ReceivedMessages,
    RobotController,
    RobotObservation,
    find_gain_uses,
)
from controller.team import LinearGainController, TeamDescription
from coopsim.errors import ConfigError
from coopsim.scenario.network import NetworkSpec
from sim.entry import entry_point
from sim.impedance.layer import ImpedanceLayer
from sim.network import NetworkModel, resolve_network
from sim.observation import fill_observation
from sim.plant import Plant
from sim.robot_gain import compute_robot_inputs, new_gain_arrays, step_networked_gain
from sim.stages import ControllerFailure, StepFunction


def select_network(
    controller, spec: NetworkSpec | None, n_robots: int, edges: np.ndarray, dt: float
) -> NetworkModel | None:
    """The network a run's control goes through, or None for today's path: no network (``spec`` off) and a team
    controller; or a perfect network (:attr:`NetworkSpec.perfect_timing`, lossless, ``compile_perfect``) with a
    linear gain run every step (its compiled path: the same bits). A per-robot controller always goes through one
    (a perfect one when ``spec`` is off). ConfigError for a team controller that is not a linear gain with the
    network on (it reads every robot's state at once), and for what :func:`sim.network.resolve_network` refuses."""
    is_gain = isinstance(controller, LinearGainController | PerRobotGain)
    per_robot = isinstance(controller, RobotController) or (
        isinstance(controller, Sequence) and all(isinstance(c, RobotController) for c in controller)
    )
    if spec is None or not spec.enabled:
        if not per_robot:
            return None
        spec = NetworkSpec(enabled=True)
    elif not (is_gain or per_robot):
        raise ConfigError(
            f"network: controller {controller.name!r} is a team controller (it "
            "reads every robot's state at once); a networked run takes a linear gain (relaxed, lqr, "
            "decentralised) or a per-robot controller (controller.per_robot.RobotController)"
        )
    uses = find_gain_uses(controller.K) if is_gain else None
    model = resolve_network(spec, n_robots, edges, dt, uses)  # checked even when the compiled path runs
    if (
        isinstance(controller, LinearGainController)
        and controller.rate_hz is None
        and spec.compile_perfect
        and spec.perfect_timing
        and spec.lossless
    ):
        return None
    return model


class NetworkedControl:
    """The stage (see the module docstring). ``controller``: a linear gain, a :class:`RobotController` (copied
    once per robot) or a sequence of N of them; ``period``: the controller's update period [steps]; ``model``:
    :func:`select_network`'s. :attr:`seconds` is the wall time spent in the controllers [s] (the compiled gain's
    call included); :attr:`network` the run's :class:`~sim.network.NetworkData` (its ``counts`` per link)."""

    def __init__(
        self,
        controller,
        data: mujoco.MjData,
        plant: Plant,
        layer: ImpedanceLayer,
        measured: np.ndarray,
        edges: np.ndarray,
        period: int,
        dt: float,
        model: NetworkModel,
        rng: np.random.Generator,
        team: TeamDescription,
    ) -> None:
        self.data, self.plant, self.layer, self.measured = data, plant, layer, measured
        self.edges, self.period, self.dt, self.model = edges, int(period), float(dt), model
        self.network = model.create_data(rng.spawn(1)[0], (layer.xi_d, layer.xi, layer.xi_dot))
        self.seconds = 0.0
        n = plant.n_robots
        self.gain = controller if isinstance(controller, LinearGainController | PerRobotGain) else None
        if self.gain is None:
            robots = (
                list(controller)
                if isinstance(controller, Sequence)
                else [copy.deepcopy(controller) for _ in range(n)]
            )
            if len(robots) != n:
                raise ConfigError(
                    f"per-robot controllers: expected one per robot ({n}); received {len(robots)}"
                )
            for i, robot in enumerate(robots):
                try:
                    robot.reset(team, i)
                except KeyboardInterrupt:
                    raise
                except BaseException as exc:  # the user's code: refused before the run, with its name
                    raise ConfigError(
                        f"controller {robot.name!r}: reset(team, {i}) raised {type(exc).__name__}: {exc}"
                    ) from exc
            self.robots = robots
        else:
            self.robots = []
            if isinstance(self.gain, PerRobotGain):
                self.gain.reset(team, 0)

    def bind(self) -> StepFunction:
        if self.layer.u_in is None:
            raise ConfigError(
                "NetworkedControl needs the impedance layer's external input (input='external')"
            )
        net, layer, model = self.network, self.layer, self.model
        compute_kinematics, clock, stage = layer.compute_kinematics, time.perf_counter, self
        if self.gain is not None:
            s = net.arrays
            g = new_gain_arrays(find_gain_uses(self.gain.K), model.link_int, self.gain.K, self.gain.x_e,
                                layer.u_in, self.dt, model.extrapolate)  # fmt: skip
            if (
                self.period > 1
            ):  # a gain slower than the physics: the network every step, u held between updates
                network, inputs, period = net.bind(), entry_point(compute_robot_inputs, 0, s, g), self.period

                def networked_slow_gain(k: int) -> None:
                    compute_kinematics()
                    network(k)
                    if k % period == 0:
                        t0 = clock()
                        inputs(k, s, g)
                        stage.seconds += clock() - t0

                return networked_slow_gain
            kernel, refill = entry_point(step_networked_gain, 0, s, g), net.refill
            refill_every = model.period * net.draws.shape[0] if model.random else 0

            def networked_gain(k: int) -> None:
                compute_kinematics()
                if refill_every and k % refill_every == 0:
                    refill()
                t0 = clock()
                kernel(k, s, g)
                stage.seconds += clock() - t0

            return networked_gain
        network, control, period, n_period = net.bind(), self._bind_robots(), self.period, model.period

        def networked(k: int) -> None:
            acts = k % period == 0
            if acts or k % n_period == 0:  # this step's state: for the sends and for the controllers
                compute_kinematics()
            network(k)
            if acts:
                control(k)

        return networked

    def _bind_robots(self) -> StepFunction:
        """Each robot's ``compute_input`` on its own observation (its row of the team's, filled in one compiled call
        as :class:`sim.stages.Control` does) and its received messages, checked and written into u_in."""
        layer, plant, d, net, dt = self.layer, self.plant, self.data, self.network, self.dt
        n, pq = plant.n_robots, np.ascontiguousarray(plant.platform_qpos, np.int64)
        buffers = (
            np.zeros((n, 9)),
            np.zeros((n, 6)),
            np.zeros((n, 3)),
            np.zeros(len(self.edges)),
            np.zeros(len(pq)),
            np.zeros(len(pq)),
        )  # x, wrench, f_int, f_edge, platform pose, velocity
        fill_args = (
            layer.xi_d,
            layer.xi,
            layer.xi_dot,
            layer.impedance_data.R,
            layer.impedance_data.acc,
            layer.impedance_model.wrench_map,
            self.measured,
            np.asarray(layer.carried_mass, float),
            np.ascontiguousarray(layer.impedance_model.gravity, float),
            np.ascontiguousarray(self.edges, np.int64),
            d.qpos,
            d.qvel,
            pq,
            np.ascontiguousarray(plant.platform_qvel, np.int64),
            *buffers,
        )
        fill = entry_point(fill_observation, *fill_args)
        x, wrench = buffers[0], buffers[1]
        base_v = np.asarray(plant.layout.platform_v_index, np.int64).reshape(-1, 3)[
            np.asarray(plant.arm_base)
        ]
        incoming = [np.flatnonzero(self.model.link_int[:, 1] == i) for i in range(n)]
        poses, vels = np.zeros((n, 3)), np.zeros((n, 3))
        got = [(np.zeros((len(lk), 9)), np.zeros(len(lk)), np.zeros(len(lk))) for lk in incoming]
        views = [
            (_read_only(x[i]), _read_only(wrench[i]), _read_only(poses[i]), _read_only(vels[i]))
            for i in range(n)
        ]
        received = [
            ReceivedMessages(_read_only(self.model.link_int[lk, 0].copy()), *map(_read_only, g))
            for lk, g in zip(incoming, got, strict=True)
        ]
        robots, u_in, extrapolate, q, v = self.robots, layer.u_in, self.model.extrapolate, layer.q, layer.v
        clock, stage = time.perf_counter, self

        def control(k: int) -> None:
            fill(*fill_args)
            t = k * dt
            q.take(base_v, out=poses)
            v.take(base_v, out=vels)
            for i, robot in enumerate(robots):
                bx, sent, age = got[i]
                net.belief_x.take(incoming[i], axis=0, out=bx)
                np.multiply(net.belief_stamp[incoming[i]], dt, out=sent)
                np.subtract(t, sent, out=age)
                if extrapolate:
                    bx[:, :6] += age[:, None] * np.tile(bx[:, 6:], 2)
                t0 = clock()
                try:
                    u = robot.compute_input(RobotObservation(t, i, *views[i]), received[i])
                    u = np.asarray(u, float)
                except KeyboardInterrupt:
                    raise
                except BaseException as exc:  # the user's code: reported as the controller's failure
                    raise ControllerFailure(
                        f"controller {robot.name!r} (robot {i}) raised {type(exc).__name__} at "
                        f"t = {t:.3f} s: {exc}"
                    ) from exc
                stage.seconds += clock() - t0
                if u.shape != (6,) or not np.all(np.isfinite(u)):
                    raise ControllerFailure(
                        f"controller {robot.name!r} (robot {i}) returned u of shape {u.shape} "
                        f"at t = {t:.3f} s; expected 6 finite numbers [ξ̇_d ; f_d]"
                    )
                u_in[i] = u

        return control


def _read_only(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view


__all__ = ["NetworkedControl", "select_network"]
