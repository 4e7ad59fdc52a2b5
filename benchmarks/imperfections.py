"""Cost of each imperfection in the 1 kHz loop, against the ideal loop on the same scene, in one run.

    python benchmarks/imperfections.py [--scenario paper_bar] [--duration 10] [--repeats 3]
    python benchmarks/imperfections.py --localisation [--scenarios paper_bar four_base_box] [--calls 200000]

Prints, for the loop with nothing active and with each imperfection alone (then all together), the best real-time
factor over ``--repeats`` interleaved repetitions (recording off: rows only for the checks) and the extra cost per
step against the ideal loop, (1/rate − 1/rate_ideal) [µs]. The ideal loop is the one every paper run takes; the
issue's targets: ≥ 28× real time with nothing active, ≤ 3 µs per active imperfection.

With ``--localisation``: the localisation piece's own cost per physics step (its two hooks, ``sense_state`` and
``command``, as the stages call them: best of ``--repeats`` × ``--calls`` calls on the scene's q, v and index
arrays, B bases), for the old one-base odometry table and for every part on (offset, drift, random walks, white
noise, a 250 Hz fix 3 ms late with its noise) on each of ``--scenarios``; then the loop's CPU time per step with it
on against off on each (best of ``--repeats`` interleaved runs of ``--duration`` s): on the fast path, where the
piece runs inside the impedance step's compiled calls (sim.fused_step.FusedStep keeps its state and platform parts),
and stage by stage, where its two hooks are calls of their own (what every localised run paid before). Off, no piece
is built: the ideal path, nothing to pay. The issue's budget: localisation + network ≤ 3 µs per step together on
four_base_box (the network's share alone: benchmarks/network.py); the loop with the lossy network of
benchmarks/network.py on, with and without the localisation, against both off, is printed too (the budget's
"together", in one run).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

from experiments.threads import limit_blas_threads

CASES = {
    "ideal (nothing active)": {},
    "sensor noise": {"sensor": {"noise_force": 0.3, "noise_torque": 0.02}},
    "sensor bias + low-pass": {"sensor": {"bias_force": [0.2, 0.0, 0.0], "filter_time_constant": 0.002}},
    "sensor delay 2 steps": {"sensor": {"delay_steps": 2}},
    "torque delay 2 steps": {"actuation": {"delay_steps": 2}},
    "friction (model only)": {"friction": {"arm_coulomb": 0.5, "grip_coulomb": 0.2}},
    "platform lag + limits": {"platform": {"max_velocity": [0.5, 0.5, 0.5], "max_acceleration": [1, 1, 1],
                                           "lag": 0.05}},
    "one push": {"pushes": [{"start": 1.0, "duration": 0.2, "force": [0, 10, 0]}]},
    "payload + link-mass error (model only)": {"model": {"payload_mass_error": 0.3, "link_mass_error": 0.05}},
    "odometry (drift, walk, noise)": {"odometry": {"drift_per_metre": 0.02, "yaw_drift_per_metre": 0.01,
                                                   "random_walk_per_metre": 0.002, "noise_position": 0.001,
                                                   "noise_yaw": 0.001}},
}
#: benchmarks/network.py's lossy network (the [network] table): delay 5 ms, jitter 2 ms, 5 % loss, bursts, extrapolated
NETWORK = {"delay": 0.005, "jitter": 0.002, "loss": 0.05, "p_gb": 0.01, "p_bg": 0.2, "belief": "extrapolate"}
#: the localisation with every part on (each base the same table)
LOCALISATION = {"calibration_offset": [0.01, -0.005, 0.002], "drift_per_metre": 0.02, "drift_per_radian": 0.02,
                "yaw_drift_per_metre": 0.01, "random_walk_per_metre": 0.002, "random_walk_per_radian": 0.001,
                "noise_position": 0.001, "noise_yaw": 0.001, "fix_rate": 250.0, "fix_latency": 0.003,
                "fix_noise_position": 0.0005, "fix_noise_yaw": 0.0005}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="paper_bar")
    p.add_argument("--duration", type=float, default=10.0)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--localisation", action="store_true", help="the localisation piece's cost (see above)")
    p.add_argument("--scenarios", nargs="+", default=["paper_bar", "four_base_box"])
    p.add_argument("--calls", type=int, default=200_000)
    args = p.parse_args(argv)
    limit_blas_threads(1)
    here = str(Path(__file__).resolve().parent)
    sys.path[:] = [x for x in sys.path if str(Path(x or ".").resolve()) != here]
    if args.localisation:
        return measure_localisation(args.scenarios, args.calls, args.repeats, args.duration)
    from controller.pipeline import run_design
    from coopsim.scenario import build_imperfections, load_scenario
    from sim.loop import load_plant, run_simulation

    scenario = load_scenario(args.scenario)
    design = run_design(scenario.design_config("fast")).to_design()
    plant = load_plant(scenario.team)
    cases = dict(CASES)
    merged: dict = {}
    for values in CASES.values():
        for key, table in values.items():
            merged[key] = table if key == "pushes" else {**merged.get(key, {}), **table}
    cases["all of them"] = merged
    rates: dict[str, list[float]] = {name: [] for name in cases}
    load_before = os.getloadavg()[0]
    for _ in range(args.repeats):
        for name, values in cases.items():
            run = dataclasses.replace(scenario, imperfections=build_imperfections(values))
            s = run_simulation(design, run, gain="relaxed", duration=args.duration, stop_when_settled=False,
                               record=False, plant=plant).summary
            rates[name].append(s["steps"] / s["wall_time"])
    ideal = max(rates["ideal (nothing active)"])
    print(f"scenario {args.scenario}, {args.duration:g} s per run, best of {args.repeats} interleaved repetitions; "
          f"1-min load average {load_before:.2f} before, {os.getloadavg()[0]:.2f} after ({os.cpu_count()} cores)")
    for name, values in rates.items():
        best = max(values)
        extra = 1e6 * (1.0 / best - 1.0 / ideal)
        print(f"{name:<42} {best * 1e-3:6.1f}x real time   {1e6 / best:6.1f} us/step   {extra:+5.1f} us/step vs ideal")
    return 0


def time_piece(piece, q, v, calls: int) -> tuple[float, float]:
    """µs per physics step of ``piece``'s two hooks as the stages call them (sense_state on q, v; command on (3B,)
    arrays): (sense_state, command), each in this thread's CPU time (``time.thread_time``: another process taking
    the core does not count, as it would in wall time on a loaded machine)."""
    import numpy as np

    computed, applied = np.full(piece.idx.size, 0.1), np.zeros(piece.idx.size)
    sense, command = piece.sense_state, piece.command
    t0 = time.thread_time()
    for _ in range(calls):
        sense(q, v)
    t1 = time.thread_time()
    for _ in range(calls):
        command(computed, applied)
    t2 = time.thread_time()
    return 1e6 * (t1 - t0) / calls, 1e6 * (t2 - t1) / calls


def time_peer(calls: int) -> float:
    """µs per call, in CPU time, of the peer: the platform law's compiled call on its live arrays (what every run
    pays per step for its base law), measured beside the piece so that the machine's state affects both."""
    import numpy as np

    from sim.platform import PlatformFollower, PlatformHome

    law = PlatformFollower(PlatformHome((0.1, 0.0), 0.0)).bind(np.zeros(3), np.array([0, 0, 0, 0, 1.0, 0, 0, 0]),
                                                               np.zeros(3))
    t0 = time.thread_time()
    for _ in range(calls):
        law()
    return 1e6 * (time.thread_time() - t0) / calls


def time_unboxing(calls: int) -> dict[int, float]:
    """µs per call, in CPU time, of an empty compiled function through its entry point with 1, 4 and 8 array
    arguments: what the piece's layout (two buffers, not seven arrays) saves."""
    import numba
    import numpy as np

    from sim.entry import entry_point

    kernels = {1: numba.njit(lambda a: None), 4: numba.njit(lambda a, b, c, d: None),
               8: numba.njit(lambda a, b, c, d, e, f, g, h: None)}
    out = {}
    for n, kernel in kernels.items():
        args = [np.zeros(3) for _ in range(n)]
        call = entry_point(kernel, *args)
        t0 = time.thread_time()
        for _ in range(calls):
            call(*args)
        out[n] = 1e6 * (time.thread_time() - t0) / calls
    return out


def measure_localisation(scenarios: list[str], calls: int, repeats: int, duration: float) -> int:
    import numpy as np

    from controller.pipeline import run_design
    from coopsim.scenario import apply_overrides, build_imperfections, load_scenario
    from coopsim.scenario.localisation import list_base_localisations
    from sim.loop import load_plant, run_simulation
    from sim.pieces.localisation import LocalisationPiece

    tables = {"odometry table (old, one base's)": {"odometry": CASES["odometry (drift, walk, noise)"]["odometry"]},
              "localisation, every part on": {"localisation": LOCALISATION}}
    load_before = os.getloadavg()[0]
    rows = []
    for name in scenarios:
        scenario = load_scenario(name)
        plant = load_plant(scenario.team)
        idx = plant.layout.platform_v_index
        n_bases = len(idx) // 3
        rng = np.random.default_rng(0)
        q0 = np.zeros(plant.pin_model.nq)
        v0 = 0.01 * rng.standard_normal(plant.pin_model.nv)  # moving: the random walks draw every step
        for label, values in tables.items():
            specs = list_base_localisations(build_imperfections(values), n_bases)
            piece = LocalisationPiece(specs, idx, np.random.default_rng(1), 1e-3)
            q, v = q0.copy(), v0.copy()
            time_piece(piece, q, v, 1000)  # bind the hooks' kernels
            times = [time_piece(piece, q, v, calls) for _ in range(repeats)]
            sense, command = min(t[0] for t in times), min(t[1] for t in times)
            peer = min(time_peer(calls) for _ in range(repeats))
            rows.append(f"{name:<14} B={n_bases}  {label:<33} {sense + command:5.2f} us/step (sense_state "
                        f"{sense:4.2f} + command {command:4.2f}; {(sense + command) / n_bases:4.2f} per base) = "
                        f"{(sense + command) / peer:4.1f} x the base law's call ({peer:4.2f} us)")
        design = run_design(scenario.design_config("fast")).to_design()
        on = dataclasses.replace(scenario, imperfections=build_imperfections(tables["localisation, every part on"]))
        networked = {f"network.{k}": v for k, v in NETWORK.items()}
        runs = {"off": (scenario, True), "on": (on, True), "off, stage by stage": (scenario, False),
                "on, stage by stage": (on, False), "network": (apply_overrides(scenario, networked), True),
                "network + on": (apply_overrides(on, networked), True)}
        cpu: dict[str, list[float]] = {key: [] for key in runs}
        for _ in range(repeats):
            for key, (run, fused) in runs.items():
                t0 = time.thread_time()
                s = run_simulation(design, run, gain="relaxed", duration=duration, stop_when_settled=False,
                                   record=False, plant=plant, fused_step=fused).summary
                cpu[key].append(1e6 * (time.thread_time() - t0) / s["steps"])
        off, with_it, off_stages, on_stages, net, both = (min(cpu[key]) for key in runs)
        rows.append(f"{name:<14} B={n_bases}  loop (CPU time per step, building the run included): fast path off "
                    f"{off:5.1f} us, on {with_it:5.1f} us: {with_it - off:+4.1f} us; stage by stage off "
                    f"{off_stages:5.1f}, on {on_stages:5.1f}: {on_stages - off_stages:+4.1f} us; on, stage by stage "
                    f"against the fast path off (the old cost) {on_stages - off:+4.1f} us")
        rows.append(f"{name:<14} B={n_bases}  loop with the lossy network (per-robot gain): network {net:5.1f} us "
                    f"({net - off:+4.1f}), network + localisation {both:5.1f} us ({both - off:+4.1f} against both "
                    f"off)")
    unbox = {n: min(t[n] for t in (time_unboxing(calls) for _ in range(repeats))) for n in (1, 4, 8)}
    rows.append("an empty compiled call through its entry point: " + ", ".join(
        f"{n} array{'s' if n > 1 else ''} {t:4.2f} us" for n, t in unbox.items()))
    print(f"localisation: best of {repeats} x {calls} calls (CPU time), loops of {duration:g} s (wall time); "
          f"1-min load average "
          f"{load_before:.2f} before, {os.getloadavg()[0]:.2f} after ({os.cpu_count()} cores)")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
