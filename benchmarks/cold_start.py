"""A fresh process's first run against its second: numba's on-disk cache present, and absent.

    python benchmarks/cold_start.py [--scenario paper_bar] [--design FILE] [--duration 10] [--repeats 2]

Each measurement is a new Python process (what a sweep's or a Dask worker is, or the first ``coopsim simulate``
after install) with ``NUMBA_CACHE_DIR`` pointed at a temporary directory: empty (no cache: every kernel compiles)
or filled by the process before it (the cache loads). The child times, in order:

- ``import``: importing the loop, the scenario and the design modules (numpy, MuJoCo, Pinocchio, numba, rerun);
- ``plant``: building the scenario's scene and its Pinocchio twin (:func:`sim.loop.load_plant`);
- ``warm-up``: :func:`experiments.runner.warm_worker` (every compiled kernel compiled or loaded from the cache;
  what a sweep's workers do before their first run); with ``--no-warm-up`` none, as in ``coopsim simulate``, whose
  one run builds its kernels in its set-up (outside its loop, inside ``run_simulation``);
- two runs of ``--duration`` simulated seconds, each: its loop's real-time factor (simulated s / wall s of the
  loop), the whole run's (``run_simulation``: setup, loop, record) and writing its files (``run.npz``,
  ``run.rrd``, ``summary.json``).

The figure that matters: the first run's real-time factor within 10 % of the second's (compilation outside the
run, the cache loading fast). Prints the 1-minute load average before and after. Without ``--design`` it designs
the scenario's ``fast`` design first, in this process (~1–6 s), and passes its file to the children.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _child(design_path: str, scene: str, duration: float, warm: bool) -> dict:
    """The timings of one fresh process (see the module docstring) [s]."""
    t0 = time.perf_counter()
    from controller.io import load_design
    from coopsim.scenario import load_scenario
    from experiments.runner import warm_worker
    from sim.loop import load_plant, run_simulation
    from sim.record.files import write_run

    t1 = time.perf_counter()
    scenario = load_scenario(scene)
    load_plant(scenario)
    design = load_design(design_path)
    t2 = time.perf_counter()
    if warm:
        warm_worker()
    t3 = time.perf_counter()
    out = {"import": t1 - t0, "plant": t2 - t1, "warm_up": t3 - t2, "runs": []}
    for _ in range(2):
        w0 = time.perf_counter()
        result = run_simulation(design, scenario, gain="relaxed", duration=duration, stop_when_settled=False)
        w1 = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix="coopsim_cold_") as tmp:
            write_run(Path(tmp), result)
            w2 = time.perf_counter()
        out["runs"].append({"loop": result.summary["wall_time"], "run": w1 - w0, "files": w2 - w1,
                            "sim_time": result.summary["sim_time"]})
    return out


def _spawn(design_path: Path, scene: str, duration: float, cache_dir: Path, warm: bool) -> dict:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache_dir), "PYTHONPATH": os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])}
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, __file__, "--child", str(design_path), "--scenario", scene,
                           "--duration", str(duration), *([] if warm else ["--no-warm-up"])], env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"cold_start: the child process failed ({done.returncode}):\n{done.stderr}")
    figures = json.loads(done.stdout.strip().splitlines()[-1])
    figures["process"] = time.perf_counter() - t0
    return figures


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", "--scene", dest="scene", default="paper_bar", help="a built-in scenario")
    p.add_argument("--design", type=Path, default=None, help="design.npz (default: design the fast preset now)")
    p.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run (default 10)")
    p.add_argument("--repeats", type=int, default=2, help="pairs of (no cache, cache) processes (default 2)")
    p.add_argument("--no-warm-up", dest="warm", action="store_false",
                   help="no warm_worker before the first run (as coopsim simulate)")
    p.add_argument("--child", default=None, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    here = str(Path(__file__).resolve().parent)
    sys.path[:] = [x for x in sys.path if str(Path(x or ".").resolve()) != here]  # benchmarks/sim.py shadows sim
    sys.modules.pop("sim", None)
    if args.child is not None:
        print(json.dumps(_child(args.child, args.scene, args.duration, args.warm)))
        return 0
    with tempfile.TemporaryDirectory(prefix="coopsim_cold_") as tmp:
        design_path = args.design
        if design_path is None:
            from controller.io import save_design
            from controller.pipeline import run_design
            from coopsim.scenario import load_scenario
            from experiments.threads import limit_blas_threads

            limit_blas_threads(1)
            design_path = save_design(Path(tmp) / "design.npz",
                                      run_design(load_scenario(args.scene).design_config("fast")).to_design())
        load_before = os.getloadavg()[0]
        rows = []
        for r in range(args.repeats):
            cache = Path(tmp) / f"numba_cache_{r}"
            cache.mkdir()
            for mode in ("no cache", "cache"):  # the first compiles and fills the cache, the second loads it
                rows.append((mode, _spawn(design_path, args.scene, args.duration, cache, args.warm)))
    print(f"scene {args.scene}, runs of {args.duration:g} s, {'after' if args.warm else 'without'} warm_worker; 1-min load average {load_before:.2f} before, "
          f"{os.getloadavg()[0]:.2f} after ({os.cpu_count()} cores); times [s], real-time factors [x]")
    print(f"{'numba cache':<12} {'process':>8} {'import':>7} {'plant':>6} {'warm-up':>8} | {'loop RTF 1st':>12} "
          f"{'2nd':>6} {'1st/2nd':>7} | {'run RTF 1st':>11} {'2nd':>6} {'1st/2nd':>7} | {'files 1st':>9} {'2nd':>6}")
    for mode, f in rows:
        first, second = f["runs"]
        loop1, loop2 = first["sim_time"] / first["loop"], second["sim_time"] / second["loop"]
        run1, run2 = first["sim_time"] / first["run"], second["sim_time"] / second["run"]
        print(f"{mode:<12} {f['process']:8.2f} {f['import']:7.2f} {f['plant']:6.2f} {f['warm_up']:8.2f} | "
              f"{loop1:12.1f} {loop2:6.1f} {loop1 / loop2:7.2f} | {run1:11.1f} {run2:6.1f} {run1 / run2:7.2f} | "
              f"{first['files']:9.3f} {second['files']:6.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
