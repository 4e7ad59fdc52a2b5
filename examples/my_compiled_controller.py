"""A user's own team controller, compiled like the built-in baselines: examples/my_controller.py's centroid PD with a
numba kernel beside its Python ``compute_input`` (controller.compiled, docs/controllers.md "Compiling your
controller").

Load it as any controller: ``run_simulation(design, scenario, controller="examples/my_compiled_controller.py:
CompiledCentroidPD")`` or ``coopsim simulate --controller examples/my_compiled_controller.py:CompiledCentroidPD``.
The loop sees a :class:`controller.compiled.CompiledTeamController` and calls its kernel on the observation's
buffers at its rate; :class:`controller.compiled.PythonTwin` runs the Python method instead. The law (per update,
with the measured centroid c, heading ψ relative to the goal's shape s, centroid velocity ċ and yaw rate ψ̇):

    v = sat(k_p (c_g − c) − k_d ċ, v_max)     ω = sat(−k_ψ wrap(ψ) − k_ω ψ̇, ω_max)
    ξ̇_d,i = v + ω e_z × (ξ_i − c) + k_f (c + R_z(ψ) s_i − ξ_i),     f_d,i = 0

The kernel sums in loops where numpy sums pairwise or through BLAS, so its u is the twin's to round-off (≤ 1e-12 m/s
here), not bit for bit; the built-ins' kernels keep numpy's order (controller/baselines/kernels.py). Compare the two
in MuJoCo:

    python examples/my_compiled_controller.py [--scenario paper_bar] [--duration 3]
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass

import numba
import numpy as np

from controller.compiled import CompiledTeamController, ControlKernel
from controller.formation import compute_heading, rotation_z, wrap_angle
from coopsim.checks import check_number


@dataclass(frozen=True)
class CompiledCentroidPDParams:
    """Gains ``kp`` [1/s], ``kd`` [−], ``k_yaw`` [1/s], ``k_yaw_rate`` [−], ``k_shape`` [1/s]; limits ``v_max`` [m/s],
    ``w_max`` [rad/s]; ``rate_hz`` [1/s]."""

    kp: float = 0.3
    kd: float = 0.1
    k_yaw: float = 0.3
    k_yaw_rate: float = 0.1
    k_shape: float = 2.0
    v_max: float = 0.3
    w_max: float = 0.3
    rate_hz: float = 100.0

    def __post_init__(self) -> None:
        for name in ("kp", "k_yaw", "v_max", "w_max", "rate_hz"):
            check_number(getattr(self, name), f"CompiledCentroidPD.{name}", 0.0, strict=True)
        for name in ("kd", "k_yaw_rate", "k_shape"):
            check_number(getattr(self, name), f"CompiledCentroidPD.{name}", 0.0)

    def as_array(self) -> np.ndarray:
        """The gains in the kernel's order: kp, kd, k_yaw, k_yaw_rate, k_shape, v_max, w_max."""
        return np.array([self.kp, self.kd, self.k_yaw, self.k_yaw_rate, self.k_shape, self.v_max, self.w_max])


@numba.njit(cache=True, nogil=True)
def centroid_pd_update(t, obs, gains, shape, goal_centroid):
    """The law of the module docstring on the observation's ``obs.x``, into ``obs.u``."""
    x, u = obs.x, obs.u
    kp, kd, k_yaw, k_yaw_rate, k_shape, v_max, w_max = gains[0], gains[1], gains[2], gains[3], gains[4], gains[5], \
        gains[6]
    n = x.shape[0]
    c, c_dot = np.zeros(3), np.zeros(3)
    for i in range(n):
        for a in range(3):
            c[a] += x[i, 3 + a] / n
            c_dot[a] += x[i, 6 + a] / n
    h00 = h01 = h10 = h11 = 0.0
    r2 = cross = 0.0
    for i in range(n):
        h00 += shape[i, 0] * x[i, 3]
        h01 += shape[i, 0] * x[i, 4]
        h10 += shape[i, 1] * x[i, 3]
        h11 += shape[i, 1] * x[i, 4]
        ax, ay = x[i, 3] - c[0], x[i, 4] - c[1]
        r2 += ax * ax + ay * ay
        cross += ax * x[i, 7] - ay * x[i, 6]
    yaw = math.atan2(h01 - h10, h00 + h11)
    yaw_rate = cross / r2 if r2 > 0.0 else 0.0
    v = np.empty(3)
    for a in range(3):
        v[a] = kp * (goal_centroid[a] - c[a]) - kd * c_dot[a]
    speed = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if speed > v_max:
        for a in range(3):
            v[a] *= v_max / speed
    w = -k_yaw * wrap_angle_compiled(yaw) - k_yaw_rate * yaw_rate
    w = math.copysign(min(abs(w), w_max), w)
    cs, sn = math.cos(yaw), math.sin(yaw)
    for i in range(n):
        target = (c[0] + cs * shape[i, 0] - sn * shape[i, 1], c[1] + sn * shape[i, 0] + cs * shape[i, 1],
                  c[2] + shape[i, 2])
        for a in range(3):
            u[i, a] = v[a] + k_shape * (target[a] - x[i, 3 + a])
            u[i, 3 + a] = 0.0
        u[i, 0] -= w * (x[i, 4] - c[1])  # + ω e_z × (ξ_i − c)
        u[i, 1] += w * (x[i, 3] - c[0])


@numba.njit(cache=True, nogil=True)
def wrap_angle_compiled(angle):
    """``angle`` [rad] into [−π, π)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class CompiledCentroidPD(CompiledTeamController):
    """The centroid PD (see the module docstring): :meth:`compute_input` in numpy, :meth:`compile_kernel` in numba."""

    Params = CompiledCentroidPDParams

    def __init__(self, params: CompiledCentroidPDParams | None = None) -> None:
        self.params = params or CompiledCentroidPDParams()
        self.name = "compiled_centroid_pd"
        self.rate_hz = self.params.rate_hz

    def reset(self, team) -> None:
        self.shape = team.goal - team.goal.mean(axis=0)
        self.goal_centroid = team.goal.mean(axis=0)

    def compute_input(self, obs) -> np.ndarray:
        p = self.params
        xi, xi_dot = obs.x[:, 3:6], obs.x[:, 6:9]
        centroid = xi.mean(axis=0)
        yaw = compute_heading(xi, self.shape)
        arm = xi - centroid
        r2 = float(np.sum(arm[:, :2] ** 2))
        yaw_rate = float(np.sum(arm[:, 0] * xi_dot[:, 1] - arm[:, 1] * xi_dot[:, 0])) / r2 if r2 > 0 else 0.0
        v = p.kp * (self.goal_centroid - centroid) - p.kd * xi_dot.mean(axis=0)
        speed = float(np.linalg.norm(v))
        if speed > p.v_max:
            v *= p.v_max / speed
        w = -p.k_yaw * wrap_angle(yaw) - p.k_yaw_rate * yaw_rate
        w = math.copysign(min(abs(w), p.w_max), w)
        shape_now = centroid + self.shape @ rotation_z(yaw).T
        u = np.zeros((len(xi), 6))
        u[:, :3] = v + p.k_shape * (shape_now - xi)
        u[:, 0] -= w * arm[:, 1]
        u[:, 1] += w * arm[:, 0]
        return u

    def compile_kernel(self) -> ControlKernel:
        """The kernel with this run's shape and goal (after :meth:`reset`); it keeps no state."""
        return ControlKernel(centroid_pd_update, (self.params.as_array(), np.array(self.shape, float),
                                                  np.array(self.goal_centroid, float)), "centroid_pd_update")


def main(argv: list[str] | None = None) -> dict:
    """The compiled controller and its Python twin in MuJoCo from IC 0: µs per physics step of each loop (recording
    off) and the largest difference of their inputs u [m/s]."""
    from controller.compiled import PythonTwin
    from coopsim.scenario import load_scenario
    from experiments.design import find_cached_design_dir, obtain_design
    from sim.loop import run_simulation

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default="paper_bar")
    ap.add_argument("--duration", type=float, default=3.0)
    args = ap.parse_args(argv)
    scenario = load_scenario(args.scenario)
    cfg = scenario.design_config("fast")
    design = obtain_design(cfg, find_cached_design_dir(cfg))[0]
    runs = {name: run_simulation(design, scenario, controller=c, duration=args.duration, stop_when_settled=False)
            for name, c in (("compiled", CompiledCentroidPD()), ("python", PythonTwin(CompiledCentroidPD())))}
    out = {name: 1e6 * r.summary["wall_time"] / r.summary["steps"] for name, r in runs.items()}
    out["max_u_difference"] = float(np.abs(runs["compiled"].record.u - runs["python"].record.u).max())
    out["rms_axial_force"] = {name: r.summary["rms_axial_force"] for name, r in runs.items()}
    print(f"{args.scenario}, {args.duration:g} s: compiled {out['compiled']:.1f} µs/step, its Python twin "
          f"{out['python']:.1f} µs/step; largest |Δu| {out['max_u_difference']:.2e} m/s")
    return out


if __name__ == "__main__":
    main()
