"""The control stage of a networked team: every robot computes its own u_i from its own fresh state and its belief
of the others, received over the network (:mod:`sim.network`), into the impedance layer's external input u_in.

:class:`NetworkedControl` is built from what :class:`sim.stages.Control` is built from, plus the
:class:`~coopsim.scenario.network.NetworkSpec`, the run's generator (the network draws from a child of it:
``rng.spawn``, which leaves the run's own sequence untouched) and the :class:`~controller.team.TeamDescription`.
Each step k: Pinocchio's kinematics of this step (:meth:`~sim.impedance.ImpedanceLayer.compute_kinematics`), then

- a linear gain (:class:`~controller.team.LinearGainController`, :class:`~controller.per_robot.PerRobotGain`): one
  compiled call, :func:`sim.robot_gain.step_networked_gain` — the network's step (:func:`sim.network.step_network`)
  and u_i = −K_i (x̂⁽ⁱ⁾ − x_e) for every robot (:mod:`sim.robot_gain`, over the blocks K_ij robot i uses);
- per-robot controllers (:class:`~controller.per_robot.RobotController`, one instance per robot; a team controller
  as one :class:`~controller.per_robot.TeamCopy` per robot): the network's step, then at the controllers' rate each
  robot's ``compute_input(obs, received)`` (6,), held in u_in.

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
    TeamCopy,
    find_gain_uses,
)
from controller.team import LinearGainController, TeamDescription, make_observation_factory
from coopsim.errors import ConfigError
from coopsim.scenario.network import NetworkSpec
from sim.entry import entry_point
from sim.impedance.layer import ImpedanceLayer
from sim.network import NetworkModel, resolve_network, summarize_traffic
from sim.observation import fill_observation, select_base_state
from sim.plant import Plant
from sim.robot_beliefs import form_copy_observations, gather_beliefs, order_links_by_receiver
from sim.robot_gain import compute_robot_inputs, new_gain_arrays, step_networked_gain
from sim.stages import ControllerFailure, StepFunction


def select_network(
    controller, spec: NetworkSpec | None, n_robots: int, edges: np.ndarray, dt: float
) -> NetworkModel | None:
    """The network a run's control goes through, or None for today's path: no network (``spec`` off) with a team
    controller, or a perfect network (:attr:`NetworkSpec.perfect_timing`, lossless) with ``compile_perfect`` and a
    linear gain run every step (its compiled path) or a team controller (sim.stages.Control): the same bits. A
    per-robot controller always goes through one (a perfect one when ``spec`` is off); a team controller over a
    network runs as one copy per robot (:class:`~controller.per_robot.TeamCopy`). Every path but a gain's sends
    packets that carry forces ([x_j ; W_j ; a_j]: :attr:`~sim.network.NetworkModel.carries_forces`). ConfigError for what
    :func:`sim.network.resolve_network` refuses (checked even when today's path runs)."""
    is_gain = isinstance(controller, LinearGainController | PerRobotGain)
    per_robot = isinstance(controller, RobotController) or (
        isinstance(controller, Sequence) and all(isinstance(c, RobotController) for c in controller)
    )
    if spec is None or not spec.enabled:
        if not per_robot:
            return None
        spec = NetworkSpec(enabled=True)
    uses = find_gain_uses(controller.K) if is_gain else None
    model = resolve_network(spec, n_robots, edges, dt, uses, carry_forces=not is_gain)
    perfect = spec.compile_perfect and spec.perfect_timing and spec.lossless
    if perfect and not per_robot:
        return None
    return model


class NetworkedControl:
    """The stage (see the module docstring). ``controller``: a linear gain, a :class:`RobotController` (copied
    once per robot), a sequence of N of them, or a team controller (a :class:`TeamCopy` of it per robot);
    ``period``: the controller's update period [steps]; ``model``: :func:`select_network`'s. :attr:`seconds` is
    the wall time spent in the controllers [s] (the compiled gain's call included); :attr:`network` the run's
    :class:`~sim.network.NetworkData` (its ``counts`` per link)."""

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
        n, n_pose = plant.n_robots, len(plant.platform_qpos)
        #: the team's observation of this step (x, wrench, f_int, f_edge, the bases' poses and velocities), filled
        #: at every send and update (the packets' W_j and each robot's own row come from it)
        self.observed = (np.zeros((n, 9)), np.zeros((n, 6)), np.zeros((n, 3)), np.zeros(len(edges)),
                         np.zeros(n_pose), np.zeros(n_pose))  # fmt: skip
        state = (layer.xi_d, layer.xi, layer.xi_dot)
        if model.carries_forces:
            state = (*state, self.observed[1], layer.impedance_data.acc)
        self.network = model.create_data(rng.spawn(1)[0], state)
        self.seconds = 0.0
        self.gain = controller if isinstance(controller, LinearGainController | PerRobotGain) else None
        if self.gain is None:
            if isinstance(controller, Sequence):
                robots = list(controller)
            elif isinstance(controller, RobotController):
                robots = [copy.deepcopy(controller) for _ in range(n)]
            else:  # a team controller: one copy per robot, each on what its robot knows
                robots = [TeamCopy(copy.deepcopy(controller)) for _ in range(n)]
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

    def summarize_network(self) -> dict:
        """The run's network so far in numbers (``summary["network"]``: :func:`sim.network.summarize_traffic`)."""
        return summarize_traffic(self.model.link_int, self.network.counts, self.dt)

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
        network, period, n_period = net.bind(), self.period, model.period
        observe, control = self._bind_robots()

        def networked(k: int) -> None:
            acts = k % period == 0
            if acts or k % n_period == 0:  # this step's observation: for the sends (W_j) and the controllers
                compute_kinematics()
                observe()
            network(k)
            if acts:
                control(k)

        return networked

    def _bind_robots(self) -> tuple:
        """(``observe()``, ``control(k)``): the team's observation of this step, filled in one compiled call as
        :class:`sim.stages.Control` does (each robot's own row comes from it, and the packets' W_j); at an update
        every link's belief and the copies' observations in two compiled calls (:mod:`sim.robot_beliefs`: the
        beliefs' use counted per link), then each robot's ``compute_input(obs, received)`` (a :class:`TeamCopy`'s
        ``compute_row`` on its belief of the team observation), checked and written into u_in."""
        layer, plant, net, dt = self.layer, self.plant, self.network, self.dt
        n = plant.n_robots
        buffers = self.observed  # x, wrench, f_int, f_edge, platform pose, velocity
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
            *select_base_state(layer, plant),  # the believed poses (the truth without a localisation error)
            *buffers,
        )
        fill = entry_point(fill_observation, *fill_args)
        x, wrench = buffers[0], buffers[1]
        base_v = np.asarray(plant.layout.platform_v_index, np.int64).reshape(-1, 3)[
            np.asarray(plant.arm_base)
        ]
        poses, vels = np.zeros((n, 3)), np.zeros((n, 3))
        views = [
            (_read_only(x[i]), _read_only(wrench[i]), _read_only(poses[i]), _read_only(vels[i]))
            for i in range(n)
        ]
        # every link's belief at an update, receiver-major: robot i's links are one block (sim.robot_beliefs)
        order, start = order_links_by_receiver(self.model.link_int, n)
        n_links = len(order)
        got = (np.zeros((n_links, 9)), np.zeros((n_links, 6)), np.zeros(n_links), np.zeros(n_links))
        senders = self.model.link_int[order, 0].copy()
        received = [
            ReceivedMessages(*(_read_only(a[start[i] : start[i + 1]]) for a in (senders, *got)))
            for i in range(n)
        ]
        robots, u_in, q, v = self.robots, layer.u_in, layer.q, layer.v
        copies = np.array([i for i, r in enumerate(robots) if isinstance(r, TeamCopy)], np.int64)
        rows = np.full((n, n, 18) if len(copies) else (0, 0, 18), np.nan)  # the copies' belief rows
        gather_args = (0, dt, self.model.extrapolate, net.arrays, order, *got, copies, rows, x, wrench,
                       layer.impedance_data.acc)  # fmt: skip
        gather = entry_point(gather_beliefs, *gather_args)
        observe_copy = [None] * n
        if len(copies):
            e, n_pose = len(self.edges), len(buffers[4])
            out = (np.zeros((n, n, 9)), np.zeros((n, n, 6)), np.zeros((n, n, 3)), np.zeros((n, e)))
            copy_pose, copy_vel = np.full((n, n_pose), np.nan), np.full((n, n_pose), np.nan)
            form_args = (copies, rows, np.tile(np.eye(3), (n, 1, 1)), np.tile(np.eye(6), (n, 1, 1)), *fill_args[7:10],
                         q, v, np.zeros(0, np.int64), *out, np.zeros(0), np.asarray(plant.arm_base, np.int64),
                         buffers[4], buffers[5], copy_pose, copy_vel)  # fmt: skip
            form = entry_point(form_copy_observations, *form_args)
            for i in copies:
                observe_copy[i] = make_observation_factory(
                    *(_read_only(a[i]) for a in (*out, copy_pose, copy_vel))
                )
        clock, stage = time.perf_counter, self

        def observe() -> None:
            fill(*fill_args)

        def control(k: int) -> None:
            t = k * dt
            q.take(base_v, out=poses)
            v.take(base_v, out=vels)
            gather(k, *gather_args[1:])
            if len(copies):
                form(*form_args)
            for i, robot in enumerate(robots):
                t0 = clock()
                try:
                    if observe_copy[i] is None:
                        u = robot.compute_input(RobotObservation(t, i, *views[i]), received[i])
                    else:
                        u = robot.compute_row(observe_copy[i](t))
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

        return observe, control


def _read_only(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view


__all__ = ["NetworkedControl", "select_network"]
