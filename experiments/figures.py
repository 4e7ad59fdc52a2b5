"""Figures of the paper's experiment (headless matplotlib, PNG): top-view paths (Fig. 4), the internal force along a
rigid edge over time (Fig. 5) and the inter-robot distance over time.

Each ``plot_*`` function takes already-computed trajectories and writes one PNG atomically; its ``build_*`` twin
returns the figure instead (the tests read its lines and legend); none runs a simulation.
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
    "decentralised": {"color": "tab:green", "label": "decentralised design (physics)"},
    "decentralised_linear": {"color": "yellowgreen", "label": "decentralised design (linear model)",
                             "linestyle": "--"},
}
#: the smallest formation error the log axis shows [m]: the bar holds the grips to ~1e-5 m
ERROR_FLOOR = 1e-6


@dataclass(frozen=True)
class Trace:
    """One trajectory for a figure: time [s], grip points ξ (T, N, 3) [m], and optionally the force along the first
    rigid edge [N] from the sensors (``f_axial``) and the simulator's truth (``f_axial_true``)."""

    t: np.ndarray
    xi: np.ndarray
    f_axial: np.ndarray | None = None
    f_axial_true: np.ndarray | None = None


def distinct_colours(count: int) -> list[tuple[float, float, float, float]]:
    """``count`` pairwise distinct colours (RGBA) for as many series: tab10's up to 10, then tab20's (its ten dark
    shades first, so that the first ten are tab10's), beyond 20 evenly spaced along the turbo colour map."""
    if count <= 10:
        return [plt.cm.tab10(k) for k in range(count)]
    if count <= 20:
        order = [*range(0, 20, 2), *range(1, 20, 2)]
        return [plt.cm.tab20(k) for k in order[:count]]
    return [plt.cm.turbo(x) for x in np.linspace(0.0, 1.0, count)]


def _style(key: str) -> dict:
    return dict(STYLES.get(key, {"color": "tab:gray", "label": key}))


DPI = 130
"""The figures' resolution [dots per inch]."""


def _save(fig: plt.Figure, path: Path) -> None:
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=DPI, bbox_inches="tight", format="png")
    finally:
        plt.close(fig)


def choose_snapshot_rows(trace: Trace, count: int = 7) -> np.ndarray:
    """Rows of ``count`` instants evenly spaced along the path of the formation's centre (start and end included),
    so that the snapshots show the formation all along the route, not bunched where the team moves slowly."""
    centroid = trace.xi[:, :, :2].mean(axis=1)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(centroid, axis=0), axis=-1))])
    return np.searchsorted(arc, np.linspace(0.0, arc[-1], count)).clip(0, len(arc) - 1)


def plot_top_view(path: Path, panels: Mapping[str, Mapping[str, Trace]], goal: np.ndarray, edges: np.ndarray,
                  title: str) -> None:
    """Fig. 4 (:func:`build_top_view`) written to ``path``."""
    _save(build_top_view(panels, goal, edges, title), path)


def build_top_view(panels: Mapping[str, Mapping[str, Trace]], goal: np.ndarray, edges: np.ndarray,
                   title: str) -> plt.Figure:
    """Fig. 4: the grip points' paths seen from above, one panel per initial condition (``panels``: panel title →
    traces by key of :data:`STYLES`), physics solid and linear model dashed; the formation (the grip points joined
    along the rigid ``edges``) drawn across the physics paths at 7 instants evenly spaced along the route; start points as
    black dots, the goal as green stars (``goal`` (N, 3) [m])."""
    count = 7
    n = len(panels)
    cols = min(n, 3)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 4.0 * rows + 0.6), squeeze=False)
    edges = np.asarray(edges, int).reshape(-1, 2)
    for ax, (name, traces) in zip(axes.flat, panels.items(), strict=False):
        for key, trace in traces.items():
            style = _style(key)
            label = style.pop("label")
            for i in range(trace.xi.shape[1]):
                ax.plot(trace.xi[:, i, 0], trace.xi[:, i, 1], label=label if i == 0 else None, lw=1.2, **style)
            if not key.endswith("_linear"):
                for k in choose_snapshot_rows(trace, count):
                    for i, j in edges:
                        ends = trace.xi[k, [i, j], :2]
                        ax.plot(ends[:, 0], ends[:, 1], color=style["color"], lw=2.5, alpha=0.35,
                                solid_capstyle="round")
        first = next(iter(traces.values()))
        ax.plot(first.xi[0, :, 0], first.xi[0, :, 1], "ko", ms=4, label="start")
        ax.plot(goal[:, 0], goal[:, 1], "*", color="tab:green", ms=12, mec="k", mew=0.5, label="goal")
        ax.set_title(name, fontsize=9)
        ax.grid(alpha=0.3)
    # one scale in every panel (equal axes, the same limits), so that the panels compare at a glance
    xy = np.concatenate([np.concatenate([tr.xi[:, :, :2].reshape(-1, 2) for tr in traces.values()])
                         for traces in panels.values()] + [goal[:, :2]])
    centre, half = (xy.max(axis=0) + xy.min(axis=0)) / 2, 0.55 * float(np.ptp(xy, axis=0).max()) + 0.05
    for ax in axes.flat[:n]:
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_aspect("equal", adjustable="box")
    for ax in axes.flat[n:]:
        ax.axis("off")
    for ax in axes.flat[:n]:
        ax.set_xlabel("x [m]")
    for ax in axes[:, 0]:
        ax.set_ylabel("y [m]")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 3), fontsize=8, frameon=False)
    fig.suptitle(f"{title}\nthick pale lines across the paths: the formation of the physics run (grip points joined "
                 f"along the rigid edges) at {count} instants evenly spaced along its route", fontsize=10)
    fig.tight_layout(rect=(0, 0.07 if rows > 1 else 0.12, 1, 0.95))
    return fig


def plot_axial_force(path: Path, traces: Mapping[str, Trace], title: str, edge_label: str = "the bar") -> None:
    """Fig. 5 (:func:`build_axial_force`) written to ``path``."""
    _save(build_axial_force(traces, title, edge_label), path)


def build_axial_force(traces: Mapping[str, Trace], title: str, edge_label: str = "the bar") -> plt.Figure:
    """Fig. 5: the internal force along one rigid edge over time [N] (+ = stretch, − = squeeze), from the wrist
    sensors (solid) and the simulator's ground truth (black dotted), and below the sensors' error (estimate − truth)."""
    fig, (ax, ax_err) = plt.subplots(2, 1, figsize=(7.5, 5.2), sharex=True, height_ratios=(3, 1.3))
    for key, trace in traces.items():
        if trace.f_axial is None:
            continue
        style = _style(key)
        label = style.pop("label").replace("(physics)", "— wrist-sensor estimate")
        ax.plot(trace.t, trace.f_axial, lw=1.4, label=label, **style)
        if trace.f_axial_true is not None and np.isfinite(trace.f_axial_true).any():
            ax.plot(trace.t, trace.f_axial_true, color="k", lw=0.9, ls=":",
                    label="simulator's ground truth" if key == next(iter(traces)) else None)
            ax_err.plot(trace.t, trace.f_axial - trace.f_axial_true, lw=1.0, color=style["color"])
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set_ylabel(f"internal force along {edge_label} [N]\n(+ stretch, − squeeze)", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    ax_err.axhline(0.0, color="k", lw=0.6)
    ax_err.set_ylabel("estimate − truth [N]", fontsize=9)
    ax_err.set_xlabel("time [s]")
    ax_err.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_distance(path: Path, traces: Mapping[str, Trace], rest_length: float, title: str,
                  edge: tuple[int, int] = (0, 1)) -> None:
    """The distance figure (:func:`build_distance`) written to ``path``."""
    _save(build_distance(traces, rest_length, title, edge), path)


def build_distance(traces: Mapping[str, Trace], rest_length: float, title: str,
                   edge: tuple[int, int] = (0, 1)) -> plt.Figure:
    """The distance d = ‖ξ_i − ξ_j‖ of one rigid edge over time [m] against its rest length d₀ (top), and the error
    |d − d₀| on a log axis (bottom), which separates the lines that lie on d₀ at the top's scale."""
    fig, (ax, ax_err) = plt.subplots(2, 1, figsize=(7.5, 5.6), sharex=True, height_ratios=(1.4, 2))
    i, j = edge
    for key, trace in traces.items():
        style = _style(key)
        d = np.linalg.norm(trace.xi[:, i] - trace.xi[:, j], axis=-1)
        ax.plot(trace.t, d, lw=1.2, **style)
        style.pop("label")
        ax_err.semilogy(trace.t, np.maximum(np.abs(d - rest_length), ERROR_FLOOR), lw=1.2, **style)
    ax.axhline(rest_length, color="k", lw=0.6, ls=":", label=f"rest length d₀ = {rest_length:.3g} m")
    ax.set_ylabel(f"distance d between\ngrip points {i + 1} and {j + 1} [m]", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    ax.set_title(title, fontsize=10)
    ax_err.set_ylim(bottom=ERROR_FLOOR)
    ax_err.set_ylabel(f"|d − d₀| [m], log\n(floored at {ERROR_FLOOR:g} m)", fontsize=9)
    ax_err.set_xlabel("time [s]")
    ax_err.grid(alpha=0.3, which="both")
    fig.tight_layout()
    return fig
