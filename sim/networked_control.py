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
from controller.team import LinearGainController, TeamDescription, TeamObservation, make_observation_factory
from coopsim.errors import ConfigError
from coopsim.scenario.network import NetworkSpec
from sim.entry import entry_point
from sim.impedance.layer import ImpedanceLayer
from sim.network import AGE_MAX, AGE_SUM, USED, NetworkModel, resolve_network, summarize_traffic
from sim.observation import fill_observation, select_base_state
from sim.plant import Plant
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
        :class:`sim.stages.Control` does (each robot's own row comes from it, and the packets' W_j); each robot's
        ``compute_input(obs, received)`` (a :class:`TeamCopy`'s ``compute_row`` on its belief of the team
        observation, :meth:`_bind_belief`), checked and written into u_in; the beliefs' use counted per link."""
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
        incoming = [np.flatnonzero(self.model.link_int[:, 1] == i) for i in range(n)]
        poses, vels = np.zeros((n, 3)), np.zeros((n, 3))
        got = [(np.zeros((len(lk), 9)), np.zeros((len(lk), 6)), np.zeros(len(lk)), np.zeros(len(lk)))
               for lk in incoming]  # fmt: skip
        bx_full = [np.zeros((len(lk), self.model.payload)) for lk in incoming]  # the packets as received
        views = [
            (_read_only(x[i]), _read_only(wrench[i]), _read_only(poses[i]), _read_only(vels[i]))
            for i in range(n)
        ]
        received = [
            ReceivedMessages(_read_only(self.model.link_int[lk, 0].copy()), *map(_read_only, g))
            for lk, g in zip(incoming, got, strict=True)
        ]
        beliefs = [self._bind_belief(i, fill_args) if isinstance(r, TeamCopy) else None
                   for i, r in enumerate(self.robots)]  # fmt: skip
        robots, u_in, extrapolate, q, v = self.robots, layer.u_in, self.model.extrapolate, layer.q, layer.v
        counts, stamps = net.counts, net.belief_stamp
        used, age_sum, age_max = counts[:, USED], counts[:, AGE_SUM], counts[:, AGE_MAX]
        ages = np.zeros(len(stamps), np.int64)
        clock, stage = time.perf_counter, self

        def observe() -> None:
            fill(*fill_args)

        def control(k: int) -> None:
            t = k * dt
            q.take(base_v, out=poses)
            v.take(base_v, out=vels)
            np.subtract(k, stamps, out=ages)  # every robot reads every link into it at an update
            np.add(used, 1, out=used)
            np.add(age_sum, ages, out=age_sum)
            np.maximum(age_max, ages, out=age_max)
            for i, robot in enumerate(robots):
                bx, bw, sent, age = got[i]
                net.belief_x.take(incoming[i], axis=0, out=bx_full[i])
                bx[:] = bx_full[i][:, :9]
                bw[:] = bx_full[i][:, 9:15]
                np.multiply(stamps[incoming[i]], dt, out=sent)
                np.subtract(t, sent, out=age)
                if extrapolate:
                    bx[:, :6] += age[:, None] * np.tile(bx[:, 6:], 2)
                t0 = clock()
                try:
                    if beliefs[i] is None:
                        u = robot.compute_input(RobotObservation(t, i, *views[i]), received[i])
                    else:
                        u = robot.compute_row(beliefs[i](t, bx_full[i], bx))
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

    def _bind_belief(self, i: int, fill_args: tuple):
        """``belief(t, packets, x_received)`` → robot i's :class:`~controller.team.TeamObservation`: its own rows of
        this step's observation (x, W, a), the others' from the ``packets`` (M, 18) [x ; W ; a] received on its
        links (x as ``x_received`` (M, 9), held or extrapolated), through :func:`sim.observation.fill_observation`
        itself with R = I and the wrench map I (the rows are already world wrenches at the grip points: the same
        f_int (eq. 6) and f_edge, bit for bit, as the team's observation of the same rows); the bases' poses and
        velocities: its own base's, NaN for the others'."""
        n, layer = self.plant.n_robots, self.layer
        senders = self.model.link_int[self.model.link_int[:, 1] == i, 0]
        rows = np.full((n, 18), np.nan)  # [ξ_d ; ξ ; ξ̇ ; W ; a] per robot, as robot i believes them
        out = (np.zeros((n, 9)), np.zeros((n, 6)), np.zeros((n, 3)), np.zeros(len(self.edges)))
        pose, vel = np.full(len(self.observed[4]), np.nan), np.full(len(self.observed[5]), np.nan)
        own_base = np.arange(3 * int(self.plant.arm_base[i]), 3 * int(self.plant.arm_base[i]) + 3)
        none = np.zeros(0, np.int64)
        args = (rows[:, 0:3], rows[:, 3:6], rows[:, 6:9], np.tile(np.eye(3), (n, 1, 1)), rows[:, 15:18],
                np.tile(np.eye(6), (n, 1, 1)), rows[:, 9:15], *fill_args[7:10], layer.q, layer.v, none, none,
                *out, np.zeros(0), np.zeros(0))  # fmt: skip
        fill = entry_point(fill_observation, *args)
        x, wrench, acc = self.observed[0], self.observed[1], layer.impedance_data.acc
        obs_pose, obs_vel = self.observed[4], self.observed[5]
        observe = make_observation_factory(*map(_read_only, (*out, pose, vel)))

        def belief(t: float, packets: np.ndarray, x_received: np.ndarray) -> TeamObservation:
            rows[senders, 9:] = packets[:, 9:]
            rows[senders, :9] = x_received
            rows[i, :9], rows[i, 9:15], rows[i, 15:] = x[i], wrench[i], acc[i]
            fill(*args)
            pose[own_base], vel[own_base] = obs_pose[own_base], obs_vel[own_base]
            return observe(t)

        return belief


def _read_only(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view


__all__ = ["NetworkedControl", "select_network"]
