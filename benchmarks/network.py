"""Cost of the network and of the per-robot gain, against the loop's own cost per step on the same scene.

    python benchmarks/network.py [--scenario four_base_box] [--duration 5] [--repeats 3] [--calls 200000]

Prints (best of ``--repeats``, interleaved):

1. the compiled calls alone, on the run's sizes (N robots, the full graph's N (N − 1) links): the network's step
   (sim.network.step_network: sends, loss, jitter, delivery) for a lossy bursty jittered network and for a perfect
   one, the per-robot gain (sim.networked_control.compute_robot_inputs) and both fused in one call (what the
   stage makes) [µs per physics step];
   The network's step also with the force payload (packets of [x_j ; W_j ; a_j], 18 numbers: the per-robot
   controllers' path);
2. the loop: the compiled team gain with the network off (today's path: no stage at all), and the per-robot path
   over a perfect and over the lossy network [µs per physics step], with their difference to the compiled path;
3. the force-feedback baselines (``lqr_force``, ``rigidity_force``): run as one team controller (no network), and
   as one copy per robot over a perfect and over the lossy network — the loop [µs per physics step] and the
   controllers' own share (``summary["controller_us_per_step"]``: the copies' compute_input and the forming of
   each robot's belief of the team observation).

``--physics [SCENARIO ...] [--controllers relaxed lqr lqr_force rigidity_force]`` prints instead the RMS internal
force of the relaxed and LQR gains (or the controllers named) under a few networks (delay, loss, bursts, hold vs
extrapolate; docs/network.md).

The issue's budget: localisation + network ≤ 3 µs per physics step together on four_base_box when on, nothing
when off (the network off takes today's compiled path: no stage is built).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from experiments.threads import limit_blas_threads

LOSSY = {"delay": 0.005, "jitter": 0.002, "loss": 0.05, "p_gb": 0.01, "p_bg": 0.2, "belief": "extrapolate"}
PERFECT = {"compile_perfect": False}


def _time_calls(call, args, calls: int) -> float:
    """µs per call of ``call(k, *args)`` for k = 0 … calls − 1."""
    t0 = time.perf_counter()
    for k in range(calls):
        call(k, *args)
    return 1e6 * (time.perf_counter() - t0) / calls


def time_kernels(n: int, calls: int) -> dict[str, float]:
    """The compiled calls alone on N robots and the full graph (µs per call, the Python call included)."""
    import numpy as np

    from controller.per_robot import find_gain_uses
    from coopsim.scenario.network import NetworkSpec
    from sim.entry import entry_point
    from sim.network import resolve_network, step_network
    from sim.robot_gain import compute_robot_inputs, new_gain_arrays, step_networked_gain

    rng = np.random.default_rng(0)
    x, u, K, x_e = (
        rng.normal(size=(n, 9)),
        np.zeros((n, 6)),
        rng.normal(size=(6 * n, 9 * n)),
        rng.normal(size=9 * n),
    )
    out = {}
    wrench, acc = rng.normal(size=(n, 6)), rng.normal(size=(n, 3))
    forces = resolve_network(NetworkSpec.from_table(LOSSY), n, np.zeros((0, 2), int), 1e-3, carry_forces=True)
    data = forces.create_data(rng, (x[:, :3], x[:, 3:6], x[:, 6:], wrench, acc))
    data.refill()
    out["network (lossy, force payload), bound step"] = _time_calls(data.bind(), (), calls)
    for label, table in (("lossy", LOSSY), ("perfect", PERFECT)):
        model = resolve_network(NetworkSpec.from_table(table), n, np.zeros((0, 2), int), 1e-3)
        data = model.create_data(rng, (x[:, :3], x[:, 3:6], x[:, 6:]))
        data.refill()
        s = data.arrays
        g = new_gain_arrays(find_gain_uses(K), model.link_int, K, x_e, u, 1e-3, model.extrapolate)
        step = data.bind()  # what a run calls per step: the refill test and the kernel
        out[f"network ({label}, {model.n_links} links), bound step"] = _time_calls(step, (), calls)
        out[f"network ({label}), kernel alone"] = _time_calls(entry_point(step_network, 0, s), (s,), calls)
        out[f"per-robot gain ({label} belief)"] = _time_calls(
            entry_point(compute_robot_inputs, 0, s, g), (s, g), calls
        )
        out[f"network + gain, one call ({label})"] = _time_calls(
            entry_point(step_networked_gain, 0, s, g), (s, g), calls
        )
    return out


def run_with_network(design, scenario, table: dict | None, gain: str = "relaxed", **settings):
    """The design's ``gain`` (or with ``controller=`` a built-in controller) in ``scenario`` through the network
    of ``table`` (the scenario's [network] table; None: no network)."""
    import sim.loop
    from coopsim.scenario import apply_overrides

    if table is not None:
        scenario = apply_overrides(scenario, {f"network.{k}": v for k, v in table.items()})
    kind = {"gain": gain} if "controller" not in settings else {}
    return sim.loop.run_simulation(design, scenario, **kind, **settings)


FORCE_BASELINES = ("lqr_force", "rigidity_force")


def time_force_baselines(scenario_name: str, duration: float) -> dict[str, tuple[float, float]]:
    """(loop, controllers) µs per physics step of each force baseline: as one team controller, and as one copy per
    robot over a perfect and over the lossy network (one repetition each)."""
    from controller.pipeline import run_design
    from coopsim.scenario import load_scenario

    scenario = load_scenario(scenario_name)
    design = run_design(scenario.design_config("fast")).to_design()
    out = {}
    for name in FORCE_BASELINES:
        for label, table in (("team, network off", None), ("copies, perfect network", PERFECT),
                             ("copies, lossy network", LOSSY)):  # fmt: skip
            run = run_with_network(design, scenario, table, controller=name, duration=duration,
                                   stop_when_settled=False, record=False)  # fmt: skip
            steps = max(run.summary["steps"], 1)
            out[f"{name}, {label}"] = (
                1e6 * run.summary["wall_time"] / steps,
                run.summary["controller_us_per_step"],
            )
    return out


def time_loops(scenario_name: str, duration: float) -> dict[str, float]:
    """The loop's µs per physics step: compiled gain, per-robot perfect, per-robot lossy (one repetition)."""
    from controller.pipeline import run_design
    from coopsim.scenario import load_scenario

    scenario = load_scenario(scenario_name)
    design = run_design(scenario.design_config("fast")).to_design()
    out = {}
    for label, table in (
        ("compiled gain, network off", None),
        ("per-robot gain, perfect network", PERFECT),
        ("per-robot gain, lossy network", LOSSY),
    ):
        run = run_with_network(
            design, scenario, table, duration=duration, stop_when_settled=False, record=False
        )
        out[label] = 1e6 * run.summary["wall_time"] / max(run.summary["steps"], 1)
    return out


PHYSICS = {
    "none": None,
    "delay 5 ms": {"delay": 0.005},
    "delay 20 ms": {"delay": 0.02},
    "delay 50 ms": {"delay": 0.05},
    "delay 50 ms, extrapolated": {"delay": 0.05, "belief": "extrapolate"},
    "delay 20 ms, 30 % loss": {"delay": 0.02, "loss": 0.3},
    "delay 20 ms, 30 % loss, extrapolated": {"delay": 0.02, "loss": 0.3, "belief": "extrapolate"},
    "delay 20 ms, bursts (p_gb 0.02, p_bg 0.1)": {"delay": 0.02, "p_gb": 0.02, "p_bg": 0.1},
}


def print_physics(scenarios: list[str], gains: tuple[str, ...] = ("relaxed", "lqr")) -> None:
    """RMS internal force along the edges (wrist sensors) [N] of each gain or built-in controller (``lqr_force``,
    ``rigidity_force``: one copy per robot over a network) in each scenario, from IC 0 until settled (40 s bound),
    for each network of :data:`PHYSICS`; and how each run ended."""
    from controller.pipeline import run_design
    from coopsim.scenario import load_scenario

    columns, ends = [], set()
    for name in scenarios:
        scenario = load_scenario(name)
        design = run_design(scenario.design_config("fast")).to_design()
        for gain in gains:
            column = []
            for table in PHYSICS.values():
                kind = {"controller": gain} if gain in FORCE_BASELINES else {"gain": gain}
                run = run_with_network(design, scenario, table, **kind, duration=40.0, record=False)
                column.append(run.summary["rms_axial_force"])
                ends.add(f"{name} {gain}: {run.stop_reason}")
            columns.append((f"{name} {gain}", column))
    print("\n| network | " + " | ".join(c for c, _ in columns) + " |\n|---|" + "---|" * len(columns))
    for row, label in enumerate(PHYSICS):
        print(f"| {label} | " + " | ".join(f"{c[row]:.4g}" for _, c in columns) + " |")
    print("\nends: " + "; ".join(sorted(ends)))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="four_base_box")
    p.add_argument("--duration", type=float, default=5.0)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--calls", type=int, default=200000)
    p.add_argument(
        "--physics",
        nargs="*",
        metavar="SCENARIO",
        help="instead: the internal force under each network of PHYSICS (default two_base_bar four_base_box)",
    )
    p.add_argument(
        "--controllers",
        nargs="+",
        default=["relaxed", "lqr"],
        help="with --physics: the design's gains and/or the force baselines (lqr_force rigidity_force)",
    )
    args = p.parse_args(argv)
    limit_blas_threads(1)
    here = str(Path(__file__).resolve().parent)
    sys.path[:] = [x for x in sys.path if str(Path(x or ".").resolve()) != here]
    from coopsim.scenario import load_scenario

    if args.physics is not None:
        print_physics(args.physics or ["two_base_bar", "four_base_box"], tuple(args.controllers))
        return 0
    n = load_scenario(args.scenario).n_robots
    load_before = os.getloadavg()[0]
    kernels: dict[str, list[float]] = {}
    loops: dict[str, list[float]] = {}
    forces: dict[str, list[tuple[float, float]]] = {}
    time_loops(args.scenario, 0.2)  # compile and warm up
    time_force_baselines(args.scenario, 0.2)
    for _ in range(args.repeats):
        for key, value in time_kernels(n, args.calls).items():
            kernels.setdefault(key, []).append(value)
        for key, value in time_loops(args.scenario, args.duration).items():
            loops.setdefault(key, []).append(value)
        for key, value in time_force_baselines(args.scenario, args.duration).items():
            forces.setdefault(key, []).append(value)
    print(
        f"# {args.scenario}: N = {n} robots; best of {args.repeats}; load average {load_before:.2f} -> "
        f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"
    )
    print("\n| compiled call alone | µs per physics step |\n|---|---|")
    for key, values in kernels.items():
        print(f"| {key} | {min(values):.2f} |")
    base = min(loops["compiled gain, network off"])
    print("\n| loop | µs per physics step | vs compiled |\n|---|---|---|")
    for key, values in loops.items():
        print(f"| {key} | {min(values):.1f} | {min(values) - base:+.1f} |")
    print(
        "\n| force baseline | loop µs per physics step | of which the controllers | vs its team run |\n|---|---|---|---|"
    )
    for key, values in forces.items():
        loop, own = min(values)  # the repetition of the fastest loop
        team = min(forces[key.split(",")[0] + ", team, network off"])[0]
        print(f"| {key} | {loop:.1f} | {own:.1f} | {loop - team:+.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
