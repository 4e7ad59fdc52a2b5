"""Learning in the env, numpy only: augmented random search (ARS) of a linear policy on paper_bar, then the learned
policy ranked by ``coopsim bench`` beside the designed gains.

    python examples/learn_ars.py [--iterations 30] [--directions 8] [--workers 2] [--out results/learn_ars]
    coopsim bench --scenarios paper_bar --ics 0 --samples 0 \\
        --controllers relaxed lqr examples/learn_ars.py:LearnedLinearPolicy

The policy, one weight matrix W (6 × 15) shared by every robot (each robot applies it to its own features):

    φ_i = [goal_i − ξ_i ; ξ̇_i ; ξ_d,i − ξ_i ; f_int,i / 10 N ; mean_j (goal_j − ξ_j)]   [m, m/s, m, -, m]
    a_i = clip(W φ_i, −1, 1)        (the env's action: u_i = [0.5 m/s · a_i,0:3 ; 20 N · a_i,3:6])

ARS V1-t (Mania, Guy, Recht 2018): each iteration draws ``--directions`` Gaussian perturbations δ_k of W, runs the
env with W ± ν δ_k (``--noise`` ν), keeps the ``--top`` best directions by max(r⁺, r⁻) and steps
W ← W + α / (b σ_R) Σ (r⁺ − r⁻) δ_k (σ_R the standard deviation of the 2b returns kept). Every rollout is one
episode of ``coopsim/PaperBar-v0`` at 20 Hz, 12 s, from initial condition 0, with the env's default reward
(progress toward the goal, internal force along the bar, formation error; docs/envs.md) and a seed per rollout
(the scenario is ideal: the seed changes nothing but is kept for the imperfect ones). Rollouts run on a process pool
(``--workers``). Writes ``<out>/policy.npz`` (W), ``<out>/curve.csv`` and the learning curve ``<out>/curve.png``
(the return of the current W after each iteration, and the best of its perturbations).

:class:`LearnedLinearPolicy` reads ``policy.npz`` (``$COOPSIM_ARS_POLICY``, else ``results/learn_ars/policy.npz``)
and runs W as a team controller at 20 Hz: what ``coopsim simulate --controller`` and ``coopsim bench --controllers``
take.
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from coopsim.envs import PolicyController

N_FEATURES = 15
CONTROL_HZ = 20.0
DURATION = 12.0
POLICY_FILE = Path("results") / "learn_ars" / "policy.npz"


def compute_features(obs: dict) -> np.ndarray:
    """φ (N, 15) of the env's Dict observation (see the module docstring)."""
    xi, goal = obs["x"][:, 3:6], obs["goal"]
    error = goal - xi
    return np.concatenate([error, obs["x"][:, 6:9], obs["x"][:, 0:3] - xi, obs["f_int"] / 10.0,
                           np.broadcast_to(error.mean(axis=0), error.shape)], axis=1)


def act(W: np.ndarray, obs: dict) -> np.ndarray:
    """a (N, 6) = clip(W φ_i, −1, 1) for every robot."""
    return np.clip(compute_features(obs) @ W.T, -1.0, 1.0)


_ENV = None


def rollout(args: tuple[np.ndarray, int]) -> float:
    """The return of one episode of W (a worker keeps its env between calls)."""
    global _ENV
    W, seed = args
    if _ENV is None:
        from coopsim.envs.gym_env import CoopsimEnv

        _ENV = CoopsimEnv("paper_bar", control_hz=CONTROL_HZ, ic=0, run={"duration": DURATION})
    obs, _ = _ENV.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = _ENV.step(act(W, obs))
        total += reward
        done = terminated or truncated
    return total


def train(iterations: int, directions: int, top: int, noise: float, step: float, workers: int, seed: int,
          log=print) -> tuple[np.ndarray, list[tuple[int, float, float, float]]]:
    """ARS V1-t (see the module docstring): the final W and the curve (iteration, return of W, best perturbed
    return, wall time [s])."""
    rng = np.random.default_rng(seed)
    W = np.zeros((6, N_FEATURES))
    curve = []
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        for it in range(iterations + 1):
            base = pool.submit(rollout, (W, int(rng.integers(2**31)))).result() if it == 0 else curve[-1][1]
            if it == 0:
                curve.append((0, base, base, time.perf_counter() - t0))
                log(f"iteration 0: return {base:.3f}")
                continue
            deltas = rng.standard_normal((directions, *W.shape))
            seeds = rng.integers(2**31, size=directions)
            jobs = [(W + s * noise * d, int(k)) for d, k in zip(deltas, seeds, strict=True) for s in (1.0, -1.0)]
            returns = np.array(list(pool.map(rollout, jobs))).reshape(directions, 2)
            best = np.argsort(-returns.max(axis=1))[:top]
            kept = returns[best]
            sigma = float(kept.std()) or 1.0
            W = W + step / (top * sigma) * np.einsum("k,kij->ij", kept[:, 0] - kept[:, 1], deltas[best])
            value = pool.submit(rollout, (W, int(rng.integers(2**31)))).result()
            curve.append((it, value, float(returns.max()), time.perf_counter() - t0))
            log(f"iteration {it}: return {value:.3f} (best perturbed {returns.max():.3f}), "
                f"{time.perf_counter() - t0:.0f} s")
    return W, curve


def plot_curve(curve, path: Path, relaxed: float | None = None) -> None:
    """The learning curve: the return of W per iteration (and the best perturbed one; the relaxed gain's)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    it, value, best, _ = (np.array(c) for c in zip(*curve, strict=True))
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(it, value, "o-", label="learned W")
    ax.plot(it, best, ".", color="0.6", label="best perturbation")
    if relaxed is not None:
        ax.axhline(relaxed, color="tab:green", ls="--", label="relaxed gain (designed)")
    ax.set_xlabel("ARS iteration")
    ax.set_ylabel("episode return")
    ax.set_title("ARS of a linear policy on paper_bar (12 s, 20 Hz)")
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def score_relaxed() -> float:
    """The return of the designed relaxed gain as a policy in the same env (u = −K (x − x_e), clipped as any
    action is)."""
    from coopsim.envs.gym_env import CoopsimEnv

    env = CoopsimEnv("paper_bar", control_hz=CONTROL_HZ, ic=0, run={"duration": DURATION})
    obs, _ = env.reset(seed=0)
    K, x_e, scale = env.episode.gains["relaxed"], env.episode.team.x_e, env.episode.scale
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step((K @ (x_e - obs["x"].reshape(-1))).reshape(-1, 6) / scale)
        total += reward
        done = terminated or truncated
    return total


class LearnedLinearPolicy(PolicyController):
    """The W of ``policy.npz`` (``$COOPSIM_ARS_POLICY``, else ``results/learn_ars/policy.npz``) as a team
    controller at 20 Hz."""

    def __init__(self) -> None:
        path = Path(os.environ.get("COOPSIM_ARS_POLICY", POLICY_FILE))
        W = np.load(path)["W"]
        super().__init__(lambda obs: act(W, obs), name="ars_linear", control_hz=CONTROL_HZ)


def main(argv: list[str] | None = None) -> list[tuple[int, float, float, float]]:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--iterations", type=int, default=30)
    p.add_argument("--directions", type=int, default=8)
    p.add_argument("--top", type=int, default=4)
    p.add_argument("--noise", type=float, default=0.05)
    p.add_argument("--step", type=float, default=0.02)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=POLICY_FILE.parent)
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    W, curve = train(args.iterations, args.directions, min(args.top, args.directions), args.noise, args.step,
                     args.workers, args.seed)
    np.savez(args.out / "policy.npz", W=W)
    np.savetxt(args.out / "curve.csv", np.array(curve), delimiter=",", header="iteration,return,best,wall_s")
    relaxed = score_relaxed()
    plot_curve(curve, args.out / "curve.png", relaxed)
    print(f"final return {curve[-1][1]:.3f} (relaxed gain in the same env: {relaxed:.3f}); wrote "
          f"{args.out / 'policy.npz'}, {args.out / 'curve.png'}")
    return curve


if __name__ == "__main__":
    main()
