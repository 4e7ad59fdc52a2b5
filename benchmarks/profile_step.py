"""Where one 1 kHz step's time goes: each stage of :mod:`sim.stages` and each call inside the impedance step, timed
on its own on a frozen mid-run state, then the loop's per-step budget.

    python benchmarks/profile_step.py [--scenario paper_bar] [--design FILE] [--controller relaxed] [--duration 10]
                                      [--reps 20000]

Runs the scenario's ``fast`` design (or ``--design``) for 2 s (relaxed gain) to reach a state in mid-motion, then
times every bound stage of one step (best of 5 blocks of ``--reps`` calls, ``perf_counter``; the state does not
move between calls, so the figures are the calls' own cost, not the run's) and every call inside
:meth:`ImpedanceLayer.step`. Then runs the whole loop for ``--duration`` s with recording off and on, and plain
``mj_step`` on the same scene, and prints the per-step budget: physics, the stages (the checks and rows every 10
steps: a tenth of a call per step) and the loop's own bookkeeping (what is left). The per-step history, the platform
law and the controller's Euler step of ξ_d run inside the impedance stage (its compiled tail,
:func:`sim.impedance.kernels.finish_step`) in an ideal run, so their stages read 0. One BLAS thread, like the
command-line tools.

``--controller NAME``: the run's controller (a design gain, or a built-in such as ``lqr_force``); for a compiled
controller (:mod:`sim.compiled_control`) the control stage's parts are timed too: the kinematics it runs ahead of
the impedance stage (which then skips them), the observation's fill, the kernel, the copy of u. The floor printed
last is plain ``mj_step`` plus the Pinocchio calls and the impedance kernels of one step (what the loop would cost
with no Python between them, recording off): the loop's per-step time against it says what is left to gain without
changing the computation.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

from experiments.threads import limit_blas_threads


def per_call(fn, reps: int) -> float:
    """Best of 5 blocks of ``reps`` calls of ``fn()`` [µs per call]."""
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        best = min(best, (time.perf_counter() - t0) / reps)
    return best * 1e6


def _plain_us(scene_name: str, n_steps: int) -> float:
    from sim.scene import load_scene

    scene = load_scene(scene_name)
    model = scene.model
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    data = scene.make_data()
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(n_steps):
            mujoco.mj_step(model, data)
        best = min(best, (time.perf_counter() - t0) / n_steps)
    return best * 1e6


def _loop_us(design, scene: str, duration: float, record: bool, controller: str = "relaxed") -> float:
    from controller.registry import LINEAR_GAINS
    from coopsim.scenario import load_scenario
    from sim.loop import run_simulation

    choice = {"gain": controller} if controller in LINEAR_GAINS else {"controller": controller}
    best = float("inf")
    for _ in range(3):
        r = run_simulation(design, load_scenario(scene), **choice, duration=duration, stop_when_settled=False,
                           record=record)
        best = min(best, r.summary["wall_time"] / r.summary["steps"])
    return best * 1e6


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="paper_bar")
    p.add_argument("--design", type=Path, default=None, help="design.npz (default: design the fast preset now)")
    p.add_argument("--controller", default="relaxed", help="a design gain or a built-in controller")
    p.add_argument("--duration", type=float, default=10.0)
    p.add_argument("--reps", type=int, default=20000)
    args = p.parse_args(argv)
    limit_blas_threads(1)
    here = str(Path(__file__).resolve().parent)
    sys.path[:] = [x for x in sys.path if str(Path(x or ".").resolve()) != here]  # benchmarks/sim.py shadows sim
    sys.modules.pop("sim", None)

    from controller.io import load_design
    from controller.registry import LINEAR_GAINS
    from coopsim.scenario import load_scenario
    from sim.loop import _Run, choose_controller, load_plant

    scenario = load_scenario(args.scenario)
    if args.design is None:
        from controller.pipeline import run_design

        design = run_design(scenario.design_config("fast")).to_design()
    else:
        design = load_design(args.design)
    plant = load_plant(scenario.team)
    settings = scenario.run.replace(duration=2.0, stop_when_settled=False)
    choice = args.controller if args.controller in LINEAR_GAINS else choose_controller(scenario, args.controller)
    run = _Run(design, scenario, settings, choice, 0, plant, ())
    run.execute(None)  # the layer and MuJoCo's data now hold the state at t = 2 s
    reps = args.reps
    control_rows = []
    k = 2000  # a step that is checked and recorded (k % 10 == 0)
    stage_rows = []
    for name, stage in (("sense", run.sense), ("ramp", run.ramp), ("control", run.control),
                        ("impedance", run.impedance), ("platform", run.platform), ("actuate", run.actuate)):
        takes_step = name in ("sense", "platform")  # the stages with a part the fast path may fuse
        fn = None if stage is None else stage.bind(run.step) if takes_step else stage.bind()
        share = 1.0 / run.period if name == "control" else 1.0
        stage_rows.append((name, 0.0 if fn is None else per_call(lambda fn=fn: fn(k), reps), share, fn))
        if name == "control" and fn is not None:
            control_rows = _control_calls(fn, run, reps)
    bound = {name: fn for name, _, _, fn in stage_rows}
    if bound["control"] is not None:  # the impedance stage then skips the kinematics the control stage ran
        pair = per_call(lambda: (bound["control"](k), bound["impedance"](k)), reps)
        stage_rows = [(name, pair - stage_rows[2][1] if name == "impedance" else us, share, fn)
                      for name, us, share, fn in stage_rows]
    stage_rows = [row[:3] for row in stage_rows]
    history, record_row, after_row, make_room = run.record.bind(run.step)
    if history is not None:
        stage_rows.append(("record: the per-step history", per_call(lambda: history(k), reps), 1.0))
    monitor = run.monitor.bind()
    stage_rows.append(("monitor + the history's room (every 10)", per_call(lambda: (make_room(k), monitor(k)),
                                                                           reps), 0.1))

    def row_and_poses() -> None:
        record_row(k)
        after_row(k)
    every = run.settings.record_every
    stage_rows.append((f"record: a row + its poses (every {every})", per_call(row_and_poses, max(reps // 10, 100)),
                       1.0 / every))
    layer_rows = [(name, per_call(fn, reps)) for name, fn in _layer_calls(run.layer, run.sense.measured,
                                                                         run.actuate.computed)]
    has_object = plant.scene.ids.object_body_id is not None
    read_true = per_call(lambda: plant.scene.read_grip_forces_true(run.data, run.model), reps) if has_object else 0.0

    n_steps = int(round(args.duration * 1000))
    plain = _plain_us(args.scenario, n_steps)
    off = _loop_us(design, args.scenario, args.duration, record=False, controller=args.controller)
    on = _loop_us(design, args.scenario, args.duration, record=True, controller=args.controller)
    print(f"scene {args.scenario} (N = {plant.n_robots}), controller {args.controller}, calls on a frozen state at "
          f"t = 2 s, best of 5 x {reps}; "
          f"1-min load {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    print(f"{'stage':<48} {'us/call':>8} {'us/step':>8}")
    for name, us, share in stage_rows:
        print(f"  {name:<46} {us:8.2f} {us * share:8.2f}")
    stages = sum(us * share for _, us, share in stage_rows)
    print(f"  {'sum of the stages (per step)':<46} {'':8} {stages:8.2f}")
    print(f"{'inside the impedance stage':<48} {'us/call':>8}")
    for name, us in layer_rows:
        print(f"  {name:<46} {us:8.2f}")
    print(f"  {'read_grip_forces_true (inside a row)':<46} {read_true:8.2f}")
    if control_rows:
        print(f"{'inside the control stage (per update)':<48} {'us/call':>8}")
        for name, us in control_rows:
            print(f"  {name:<46} {us:8.2f}")
    work = dict(layer_rows)
    floor_calls = ("kernels.sense", "pin.forwardKinematics(q, v, a)", "pin.computeJointJacobians",
                   "kernels.grip_kinematics + linear_middle", "pin.rnea", "kernels.torque_tail")
    floor = sum(work[name] for name in floor_calls)
    print(f"per step, whole runs of {args.duration:g} s (best of 3):")
    print(f"  plain mj_step                                  {plain:8.2f}")
    print(f"  loop, recording off                            {off:8.2f}   ratio plain/loop {plain / off:.3f}")
    print(f"  loop, recording on (no files)                  {on:8.2f}   ratio plain/loop {plain / on:.3f}")
    print(f"  recording (on - off)                           {on - off:8.2f}")
    print(f"  loop bookkeeping (on - plain - stages)         {on - plain - stages:8.2f}")
    print(f"  floor: plain + Pinocchio + impedance kernels   {plain + floor:8.2f}   ratio plain/floor "
          f"{plain / (plain + floor):.3f} (their calls: {floor:.2f}; the loop, recording off, is "
          f"{off - plain - floor:+.2f} above it)")
    return 0


def _control_calls(control, run, reps: int) -> list[tuple[str, float]]:
    """(name, µs per call) of the parts of a compiled control stage's update, read from its bound function (the
    names of :class:`sim.compiled_control.CompiledControl`'s closure); [] for another stage."""
    cells = dict(zip(control.__code__.co_freevars, (c.cell_contents for c in control.__closure__ or ()),
                     strict=True))
    if not {"call", "obs", "args", "accept"} <= set(cells):
        return []
    from sim.control_arrays import fill_control_arrays
    from sim.entry import entry_point

    call, obs, args, accept = cells["call"], cells["obs"], cells["args"], cells["accept"]
    fill = entry_point(fill_control_arrays, obs)
    t = 2.0
    return [("the update (the whole stage call)", per_call(lambda: control(2000), reps)),
            ("layer.compute_kinematics (ahead of the impedance)", per_call(run.layer.compute_kinematics, reps)),
            ("fill_control_arrays (the observation)", per_call(lambda: fill(obs), reps)),
            ("the kernel", per_call(lambda: call(t, obs, *args), reps)),
            ("accept_control_input (u -> the layer)", per_call(lambda: accept(obs), reps))]


def _layer_calls(layer, sens: np.ndarray, tau: np.ndarray) -> list:
    """(name, zero-argument call) for each call inside :meth:`ImpedanceLayer.step`, on the layer's own buffers."""
    import pinocchio as pin

    d = layer.impedance_data
    model, data, q, v = layer.model, d.pin, d.q, d.v
    layer.step(sens, tau)  # binds sens and tau into the kernels' arrays
    s = d.arrays
    sense, kin, mid, tail = layer._sense, layer._kinematics, layer._middle, layer._tail
    calls = [
        ("ImpedanceLayer.step (whole)", lambda: layer.step(sens, tau)),
        ("kernels.sense", lambda: sense(s)),
        ("pin.forwardKinematics(q, v, a)", lambda: pin.forwardKinematics(model, data, q, v, d.a_fk)),
        ("pin.computeJointJacobians", lambda: pin.computeJointJacobians(model, data)),
        ("kernels.grip_kinematics (frames, J, drift, twist)", lambda: kin(s)),
        ("kernels.grip_kinematics + linear_middle", lambda: (kin(s), mid(s))),
        ("pin.rnea", lambda: pin.rnea(model, data, q, v, d.a_id)),
        ("kernels.torque_tail", lambda: tail(s)),
        ("ImpedanceLayer.advance", layer.advance),
    ]
    return calls


if __name__ == "__main__":
    sys.exit(main())
