"""The Gymnasium env's speed against the testbed's own loop, and a vector of envs on 2 worker processes.

    python benchmarks/env.py [--scenario paper_bar] [--duration 20] [--control-hz 100] [--repeats 3]

Each figure is the best of ``--repeats`` [s of wall time per simulated s] in this process, the peers' runs
interleaved (no file numbers are compared):

- ``loop``: the testbed's own loop (``run_simulation``) running a team controller at ``--control-hz`` that returns
  u = 0 (the same physics and the same seam as the env: the peer of the env's overhead);
- ``env``: ``CoopsimEnv`` stepped with a = 0 at ``--control-hz`` from ``reset`` to the end (both with ``record``
  off, the env's default: the per-step internal forces and the first and last row);
- ``relaxed``: the testbed's compiled relaxed gain (its fast path, no seam: for scale);
- the env's overhead, env / loop − 1 (the issue's bound: ≤ 10 % at 100 Hz), and, less exposed to the load's
  noise, the env's own time per step outside the run's loop (``Episode.loop_seconds``) against the loop's time;
- env steps per second: one env, and ``gymnasium.vector.AsyncVectorEnv`` of 2 envs on 2 worker processes
  (``SyncVectorEnv`` of 2 in this process beside it), each stepped with zero actions for ``--duration`` simulated s.

Prints the 1-minute load average before and after (other work on the machine slows every figure alike, not the
ratios' meaning).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
_HERE = str(Path(__file__).resolve().parent)
sys.path[:] = [str(ROOT)] + [x for x in sys.path if str(Path(x or ".").resolve()) != _HERE]  # benchmarks/sim.py


class _Zero:
    """A team controller returning u = 0 at ``rate_hz``."""

    name = "zero"

    def __init__(self, rate_hz: float) -> None:
        self.rate_hz = rate_hz

    def reset(self, team) -> None:
        self.u = np.zeros((team.n_robots, 6))

    def compute_input(self, obs) -> np.ndarray:
        return self.u


def _time_loop(design, scenario, duration: float, controller) -> float:
    from sim.loop import run_simulation

    t0 = time.perf_counter()
    kwargs = {"gain": "relaxed"} if controller is None else {"controller": controller}
    run_simulation(design, scenario, duration=duration, stop_when_settled=False, record=False, **kwargs)
    return time.perf_counter() - t0


def _time_env(env) -> tuple[float, int, float]:
    """(wall time [s], env steps, the env's own time outside the run's loop [s])."""
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape)
    in_loop = env.episode.loop_seconds  # the first pause, made by reset
    t0, steps = time.perf_counter(), 0
    while True:
        _, _, terminated, truncated, _ = env.step(zero)
        steps += 1
        if terminated or truncated:
            wall = time.perf_counter() - t0
            return wall, steps, wall - (env.episode.loop_seconds - in_loop)


def _make_env(scenario: str, control_hz: float, duration: float):
    import coopsim.envs  # noqa: F401  (registers the ids in a worker process too)
    from coopsim.envs.gym_env import CoopsimEnv

    return CoopsimEnv(scenario, control_hz=control_hz, ic=0, run={"duration": duration, "stop_when_settled": False})


def _time_vector(vec, duration: float, control_hz: float) -> tuple[float, int]:
    vec.reset(seed=0)
    zero = np.zeros(vec.action_space.shape)
    n_steps = int(round(duration * control_hz)) - 1  # every env is still running (autoreset never needed)
    t0 = time.perf_counter()
    for _ in range(n_steps):
        vec.step(zero)
    return time.perf_counter() - t0, n_steps * vec.num_envs


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenario", default="paper_bar")
    p.add_argument("--duration", type=float, default=20.0, help="simulated seconds per run")
    p.add_argument("--control-hz", type=float, default=100.0)
    p.add_argument("--repeats", type=int, default=3)
    args = p.parse_args(argv)
    import functools

    import gymnasium

    from experiments.threads import limit_blas_threads

    limit_blas_threads(1)
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    env = _make_env(args.scenario, args.control_hz, args.duration)
    design, scenario = env.design, env.scenario
    _time_loop(design, scenario, 1.0, _Zero(args.control_hz))  # every kernel compiled before the timing
    _time_env(env)
    loops, relaxeds, env_runs = [], [], []
    for _ in range(args.repeats):  # interleaved: a load that comes and goes slows each alike
        loops.append(_time_loop(design, scenario, args.duration, _Zero(args.control_hz)))
        env_runs.append(_time_env(env))
        relaxeds.append(_time_loop(design, scenario, args.duration, None))
    loop, relaxed = min(loops), min(relaxeds)
    env_time, env_steps, own = min(env_runs)
    per = args.duration
    print(f"{args.scenario}, {args.duration:g} s simulated, control at {args.control_hz:g} Hz, best of {args.repeats}")
    print(f"  loop (u = 0 at {args.control_hz:g} Hz)   {loop / per * 1e3:8.2f} ms per simulated s")
    print(f"  env  (a = 0 at {args.control_hz:g} Hz)   {env_time / per * 1e3:8.2f} ms per simulated s  "
          f"({env_steps / env_time:,.0f} env steps/s)")
    print(f"  relaxed (compiled gain)     {relaxed / per * 1e3:8.2f} ms per simulated s")
    print(f"  env overhead over the loop: {100 * (env_time / loop - 1):+.1f} % (A/B); the env's own time outside "
          f"the loop: {own / env_steps * 1e6:.1f} µs per step = {100 * own / (env_time - own):.1f} % of the loop's")
    make = functools.partial(_make_env, args.scenario, args.control_hz, args.duration)
    for name, cls in (("SyncVectorEnv x2 (1 process)", gymnasium.vector.SyncVectorEnv),
                      ("AsyncVectorEnv x2 (2 workers)", gymnasium.vector.AsyncVectorEnv)):
        vec = cls([make, make])
        _time_vector(vec, 1.0, args.control_hz)
        best = min(_time_vector(vec, args.duration, args.control_hz) for _ in range(args.repeats))
        vec.close()
        print(f"  {name:30s} {best[1] / best[0]:9,.0f} env steps/s ({best[1] / best[0] / (env_steps / env_time):.2f}x "
              "one env)")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
