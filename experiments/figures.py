"""Figures of the paper's experiment (headless matplotlib, PNG): top-view paths (Fig. 4), the internal force along the
bar over time (Fig. 5) and the inter-robot distance over time.

Each function takes already-computed trajectories and writes one PNG atomically; none runs a simulation.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from coopsim.atomic import atomic_path  # noqa: E402

STYLES = {
    "relaxed": {"color": "tab:blue", "label": "relaxed design (physics)"},
    "relaxed_linear": {"color": "tab:cyan", "label": "relaxed design (linear model)", "linestyle": "--"},
    "lqr": {"color": "tab:red", "label": "standard LQR (physics)"},
    "lqr_linear": {"color": "tab:pink", "label": "standard LQR (linear model)", "linestyle": "--"},
}


@dataclass(frozen=True)
class Trace:
    """One trajectory for a figure: time [s], grip points ξ (T, N, 3) [m], and optionally the axial force [N]."""

    t: np.ndarray
    xi: np.ndarray
    f_axial: np.ndarray | None = None


def _save(fig: plt.Figure, path: Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=130, bbox_inches="tight", format="png")
    plt.close(fig)


def _finish(fig: plt.Figure, ax: plt.Axes, path: Path, xlabel: str, ylabel: str, title: str) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    _save(fig, path)


def plot_top_view(path: Path, traces: Mapping[str, Trace], title: str, n_bars: int = 6) -> None:
    """Fig. 4: the grip points' paths seen from above, with the bar (segment ξ_1–ξ_2) drawn at ``n_bars`` instants
    evenly spaced along the path."""
    fig, ax = plt.subplots(figsize=(6.5, 6))
    for key, trace in traces.items():
        style = dict(STYLES[key])
        label = style.pop("label")
        for i in range(trace.xi.shape[1]):
            ax.plot(trace.xi[:, i, 0], trace.xi[:, i, 1], label=label if i == 0 else None, lw=1.4, **style)
        if not key.endswith("_linear"):
            # instants evenly spaced along the centroid's path, so the bars show the formation along the route
            centroid = trace.xi[:, :, :2].mean(axis=1)
            arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(centroid, axis=0), axis=-1))])
            for k in np.searchsorted(arc, np.linspace(0.0, arc[-1], n_bars)).clip(0, len(arc) - 1):
                ends = trace.xi[k, :2, :2]
                ax.plot(ends[:, 0], ends[:, 1], color=style["color"], lw=3, alpha=0.35, solid_capstyle="round")
    first = next(iter(traces.values()))
    ax.plot(first.xi[0, :, 0], first.xi[0, :, 1], "ko", ms=5, label="start")
    ax.set_aspect("equal", adjustable="datalim")
    _finish(fig, ax, path, "x [m]", "y [m]", title)


def plot_axial_force(path: Path, traces: Mapping[str, Trace], title: str) -> None:
    """Fig. 5: the internal force along the bar over time [N] (+ = stretch, − = squeeze)."""
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    for key, trace in traces.items():
        if trace.f_axial is None:
            continue
        style = dict(STYLES[key])
        ax.plot(trace.t, trace.f_axial, lw=1.2, **style)
    ax.axhline(0.0, color="k", lw=0.6)
    _finish(fig, ax, path, "time [s]", "internal force along the bar [N]", title)


def plot_distance(path: Path, traces: Mapping[str, Trace], rest_length: float, title: str) -> None:
    """The distance ‖ξ_1 − ξ_2‖ over time [m], against the formation's rest length."""
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    for key, trace in traces.items():
        style = dict(STYLES[key])
        ax.plot(trace.t, np.linalg.norm(trace.xi[:, 0] - trace.xi[:, 1], axis=-1), lw=1.2, **style)
    ax.axhline(rest_length, color="k", lw=0.6, ls=":", label=f"rest length {rest_length:.2f} m")
    _finish(fig, ax, path, "time [s]", "distance between grip points [m]", title)
