"""The outputs of ``coopsim sweep``: its results table (``results.parquet``), ``summary.md`` and figures.

A row holds a run's parameters (scenario, controller: the sweep file's ``gains``/``controllers`` entry it ran, ic,
seed, duration, the point's index and one column per swept axis), its status (``ok``, ``abnormal``: stopped by a
safety check, ``failed``: raised), its error, and every scalar of its ``summary.json`` (:mod:`sim.summary`), with
the lists reduced to their largest entry (``final_goal_error_max``, ``peak_torque_ratio_max``) and
``platform_travel`` flattened (and a networked run's ``network`` into :data:`NETWORK_COLUMNS`). The per-edge values (``peak_axial_force_per_edge``, ``rms_axial_force_per_edge``)
become one column per rigid edge, named by its robots (1-based, as in the figures): ``peak_axial_force_edge_1_2``
[N] is the largest force along the edge between robots 1 and 2. Plain scalar columns, rather than a list column, so
that a table of several teams (one edge, or six) filters and plots by edge without unpacking; a run without that
edge (another team, or no object) holds null there. Tables written before 2026-12-24 call the ``controller`` column
``gain``: :func:`experiments.sweep.read_results` reads it as ``controller``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from coopsim.atomic import atomic_path

#: the metrics summary.md and the figures show: key -> (label, unit, scale to the unit)
HEADLINE = {
    "peak_axial_force": ("peak internal force", "N", 1.0),
    "rms_axial_force": ("RMS internal force", "N", 1.0),
    "max_formation_error": ("max formation error", "mm", 1000.0),
    "max_tracking_error": ("max tracking error", "mm", 1000.0),
    "final_goal_error_max": ("final goal error (worst robot)", "mm", 1000.0),
    "time_to_goal": ("time to within 1 cm of the goal", "s", 1.0),
}
NETWORK_COLUMNS = ("loss_share", "age_mean", "age_max")
"""The entries of a networked run's ``summary["network"]`` a row keeps (``network_<entry>``: the share of packets
lost, the mean and largest age [s] of the beliefs the controllers used; null without a network)."""
PARAMS = ("name", "scenario", "point", "controller", "ic", "seed", "duration", "design_hash")


def axis_column(path: str) -> str:
    return f"axis:{path}"


def _scalar(value):
    if isinstance(value, list | tuple | dict):
        return json.dumps(value)
    return value


def name_edge_column(key: str, edge: tuple[int, int]) -> str:
    """The column of a ``*_per_edge`` summary key for the edge (i, j) (0-based robots): ``<metric>_edge_<i+1>_<j+1>``."""
    return f"{key.removesuffix('_per_edge')}_edge_{edge[0] + 1}_{edge[1] + 1}"


def collect_rows(planned, batch_rows: dict[str, dict]) -> list[dict]:
    """One row per planned run (see the module docstring), in plan order."""
    rows = []
    for p in planned:
        t = p.task
        result = batch_rows.get(t.name, {"error": "not run"})
        row = {"name": t.name, "scenario": p.scenario, "point": p.point, "controller": t.gain, "ic": t.ic,
               "seed": t.seed, "duration": t.duration, "design_hash": t.design_hash[:12]}
        row.update({axis_column(k): _scalar(v) for k, v in p.values.items()})
        row.update({f"network_{k}": None for k in NETWORK_COLUMNS})  # null for a run without a network
        if "error" in result:
            row.update(status="failed", error=result["error"], stop_reason=None)
        else:
            row.update(status="abnormal" if result.get("failed") else "ok", error=None)
            for key, value in result.items():
                if key in ("name", "scenario", "controller", "ic", "seed"):  # the row's own (the plan's)
                    continue
                if key == "platform_travel":
                    row["platform_travel_distance"] = value["distance"]
                    row["platform_travel_yaw_deg"] = value["yaw_deg"]
                elif key == "network":
                    row.update({f"network_{k}": value[k] for k in NETWORK_COLUMNS})
                elif key in ("final_goal_error", "peak_torque_ratio"):
                    row[f"{key}_max"] = None if value is None else float(np.max(value))
                elif key.endswith("_per_edge"):
                    if value is None:  # no object: no force along the edges (the columns stay null)
                        continue
                    if len(value) != len(p.edges):
                        raise ValueError(f"{t.name}: {key} has {len(value)} values but the design has "
                                         f"{len(p.edges)} rigid edges {list(p.edges)}")
                    row.update({name_edge_column(key, e): float(v) for e, v in zip(p.edges, value, strict=True)})
                elif not isinstance(value, list | dict):
                    row[key] = value
        rows.append(row)
    return rows


def write_results_parquet(path: Path, rows: list[dict]) -> None:
    """``rows`` as a parquet table (columns: the union of the rows' keys, first seen first), atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    columns = list(dict.fromkeys(k for r in rows for k in r))
    table = pa.table({c: [r.get(c) for r in rows] for c in columns})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


def _escape(text) -> str:
    return str(text).replace("|", "\\|")


def _fmt(v: float | None) -> str:
    return "–" if v is None or not math.isfinite(v) else f"{v:.3g}"


def _stats_cells(rows: list[dict], key: str, scale: float) -> list[str]:
    values = np.array([r[key] * scale for r in rows if r.get(key) is not None and r["status"] != "failed"], float)
    if values.size == 0:
        return ["–"] * 4
    p5, p50, p95 = np.percentile(values, [5, 50, 95])
    return [_fmt(values.mean()), _fmt(p5), _fmt(p50), _fmt(p95)]


def _groups(rows: list[dict]) -> list[tuple[str, list[dict]]]:
    keys = list(dict.fromkeys((r["scenario"], r["controller"]) for r in rows))
    multi = len({k[0] for k in keys}) > 1
    return [(f"{s} / {c}" if multi else c, [r for r in rows if (r["scenario"], r["controller"]) == (s, c)])
            for s, c in keys]


def _bins(axis, rows: list[dict]) -> list[tuple[str, list[dict]]]:
    """Grid axes: one bin per value; random axes: quartiles of the samples, and all of them."""
    col = axis_column(axis.path)
    if not axis.is_random:
        return [(_escape(_scalar(v)), [r for r in rows if r[col] == _scalar(v)]) for v in axis.values]
    values = np.array([r[col] for r in rows], float)
    edges = np.quantile(values, [0, 0.25, 0.5, 0.75, 1.0])
    out = []
    for k in range(4):
        lo, hi = edges[k], edges[k + 1]
        inside = [r for r in rows if lo <= r[col] < hi or (k == 3 and r[col] == hi)]
        out.append((f"[{lo:.4g}, {hi:.4g}{']' if k == 3 else ')'}", inside))
    return out + [("all", rows)]


def format_sweep_md(spec, rows: list[dict], wall_time: float, skipped: int) -> str:
    """summary.md: per axis and metric a table of (scenario /) controller × axis value: runs, success,
    statistics."""
    status = {s: sum(r["status"] == s for r in rows) for s in ("ok", "abnormal", "failed")}
    lines = [f"# coopsim sweep — `{_escape(spec.name)}`", ""]
    if spec.description:
        lines += [spec.description, ""]
    lines += [f"{len(rows)} runs ({status['ok']} ok, {status['abnormal']} stopped abnormally, {status['failed']} "
              f"failed; {skipped} reused from an earlier call); scenarios: "
              f"{', '.join(s.name for s in spec.scenarios)}; controllers: {', '.join(spec.gains)}; initial "
              f"conditions: {', '.join(map(str, spec.ics))}; wall time {wall_time:.0f} s.", ""]
    if spec.overrides:
        lines += ["Fixed overrides: " + ", ".join(f"`{k}` = {_escape(v)}" for k, v in spec.overrides) + ".", ""]
    lines += ["Columns: runs, ok (normal end) and at goal (within 1 cm at the end) in %, then mean, 5th, 50th and "
              "95th percentile over the runs that did not fail (time to goal: over those that reached it).", ""]
    axes = spec.axes or ()
    if not axes:
        lines += _metric_tables("(no axis)", rows)
    for axis in axes:
        what = (f"grid {len(axis.values)} values" if not axis.is_random else
                f"{axis.distribution} {', '.join(f'{p:g}' for p in axis.params)}, {spec.samples} samples")
        lines += [f"## `{axis.path}` ({what})", ""]
        lines += _metric_tables(axis.path, rows, axis)
    bad = [r for r in rows if r["status"] != "ok"]
    if bad:
        lines += ["## Failed or abnormal runs", ""]
        lines += [f"- {r['name']}: {r['status']} — {_escape(r['error'] or r.get('stop_reason'))}" for r in bad]
        lines.append("")
    return "\n".join(lines)


def _metric_tables(label: str, rows: list[dict], axis=None) -> list[str]:
    lines = []
    for key, (name, unit, scale) in HEADLINE.items():
        if "axial" in key and not any(r.get("has_object") for r in rows):
            continue
        lines += [f"### {name} [{unit}]", "", f"| controller | {_escape(label)} | runs | ok % | at goal % | mean | "
                  "p5 | p50 | p95 |", "|---|---|---|---|---|---|---|---|---|"]
        for group, g_rows in _groups(rows):
            for value, b_rows in ([("all", g_rows)] if axis is None else _bins(axis, g_rows)):
                n = len(b_rows)
                if n == 0:
                    continue
                ok = 100.0 * sum(r["status"] == "ok" for r in b_rows) / n
                at_goal = 100.0 * sum(r.get("time_to_goal") is not None for r in b_rows) / n
                cells = _stats_cells(b_rows, key, scale)
                lines.append(f"| {_escape(group)} | {value} | {n} | {ok:.0f} | {at_goal:.0f} | " + " | ".join(cells)
                             + " |")
        lines.append("")
    return lines


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _panels(metrics: list[str]):
    plt = _pyplot()
    cols = math.ceil(len(metrics) / 2)
    return plt.subplots(2, cols, figsize=(5 * cols, 7), squeeze=False)


def _add_series_legend(fig, axs) -> None:
    """One legend for the whole figure, below it, with every series that has data in any panel (a series may be
    absent from some panels: a scene without an object has no internal force), each once, in plotting order."""
    entries: dict[str, object] = {}
    for ax in axs.flat:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            entries.setdefault(label, handle)
    if entries:  # no series at all (every run failed): no legend, rather than matplotlib's "no artists" warning
        fig.legend(list(entries.values()), list(entries), loc="upper center", bbox_to_anchor=(0.5, 0.0),
                   ncol=min(len(entries), 4), fontsize=8, frameon=False)


def build_axis_figure(spec, axis, rows: list[dict], metrics: list[str]):
    """The figure of ``axis_<path>.png``: each of ``metrics`` against the axis, one series per (scenario /)
    controller (grid axes: median and the 5–95 % band; random axes: points), each its own colour, one legend
    below."""
    import matplotlib.ticker as mticker

    from experiments.figures import distinct_colours

    col = axis_column(axis.path)
    groups = _groups(rows)
    colours = distinct_colours(len(groups))
    fig, axs = _panels(metrics)
    for ax, key in zip(axs.flat, metrics, strict=False):
        name, unit, scale = HEADLINE[key]
        for colour, (group, g_rows) in zip(colours, groups, strict=True):
            style = {"color": colour, "label": group}
            pts = [(r[col], r[key] * scale) for r in g_rows if r.get(key) is not None and r["status"] != "failed"]
            if not pts:
                continue
            x, y = np.array(pts).T
            if axis.is_random:
                ax.plot(x, y, ".", alpha=0.6, **style)
            else:
                xs = sorted(set(x))
                q = np.array([np.percentile(y[x == v], [5, 50, 95]) for v in xs])
                ax.plot(xs, q[:, 1], "o-", **style)
                ax.fill_between(xs, q[:, 0], q[:, 2], alpha=0.2, color=colour)
        ax.set_xscale("log" if axis.log_scale else "linear")
        if axis.log_scale:  # plain numbers at the major ticks only: matplotlib's minor labels overlap
            ax.xaxis.set_major_formatter(mticker.FuncFormatter(lambda v, _: f"{v:g}"))
            ax.xaxis.set_minor_formatter(mticker.NullFormatter())
        ax.set_xlabel(axis.path)
        ax.set_ylabel(f"{name} [{unit}]")
        ax.grid(True, alpha=0.3)
    for ax in list(axs.flat)[len(metrics):]:
        ax.axis("off")
    _add_series_legend(fig, axs)
    fig.suptitle(f"{spec.name}: metrics against {axis.path}")
    return fig


def build_distributions_figure(spec, rows: list[dict], metrics: list[str]):
    """The figure of ``distributions.png``: a histogram of each of ``metrics`` per (scenario /) controller, one set
    of bins for all (logarithmic when the values span more than two decades), one legend below."""
    from experiments.figures import distinct_colours

    groups_rows = _groups(rows)
    colours = distinct_colours(len(groups_rows))
    fig, axs = _panels(metrics)
    for ax, key in zip(axs.flat, metrics, strict=False):
        name, unit, scale = HEADLINE[key]
        groups = [(group, np.array([r[key] * scale for r in g_rows if r.get(key) is not None
                                    and r["status"] != "failed"], float)) for group, g_rows in groups_rows]
        values = np.concatenate([y for _, y in groups]) if groups else np.zeros(0)
        values = values[np.isfinite(values)]
        if not values.size:
            continue
        # one set of bins for every controller, logarithmic when the values span more than two decades (a few
        # aborted runs' forces would otherwise put every other run into one bin)
        positive = values[values > 0]
        wide = positive.size == values.size and positive.max() > 100 * positive.min()
        bins = np.geomspace(positive.min(), positive.max(), 30) if wide else \
            np.histogram_bin_edges(values, bins=30)
        for colour, (group, y) in zip(colours, groups, strict=True):
            if y.size:
                ax.hist(y, bins=bins, alpha=0.5, label=group, color=colour)
        if wide:
            ax.set_xscale("log")
        ax.set_xlabel(f"{name} [{unit}]")
        ax.set_ylabel("runs")
    for ax in list(axs.flat)[len(metrics):]:
        ax.axis("off")
    _add_series_legend(fig, axs)
    fig.suptitle(f"{spec.name}: distributions over {spec.samples} samples")
    return fig


def list_figure_metrics(rows: list[dict]) -> list[str]:
    """The headline metrics the figures show: the internal forces only when a run has an object."""
    return [k for k in HEADLINE if "axial" not in k or any(r.get("has_object") for r in rows)]


def draw_sweep_figures(out: Path, spec, rows: list[dict]) -> list[Path]:
    """``axis_<path>.png`` per numeric axis (:func:`build_axis_figure`) and ``distributions.png``
    (:func:`build_distributions_figure`) when an axis is random; the paths written."""
    metrics = list_figure_metrics(rows)
    written = []
    for axis in spec.axes:
        col = axis_column(axis.path)
        if not all(isinstance(r[col], int | float) for r in rows):
            continue  # a non-numeric axis (e.g. ic_shifts) has its table in summary.md, not a figure
        path = out / f"axis_{axis.path.replace('.', '_')}.png"
        _save(build_axis_figure(spec, axis, rows, metrics), path)
        written.append(path)
    if any(a.is_random for a in spec.axes):
        path = out / "distributions.png"
        _save(build_distributions_figure(spec, rows, metrics), path)
        written.append(path)
    return written


def _save(fig, path: Path) -> None:
    """``fig`` as a PNG at ``path``, atomically, then closed (also when the write fails: an OSError then names
    ``path``, not the temporary file)."""
    try:
        with atomic_path(path) as tmp:
            try:
                fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png")
            except OSError as exc:
                raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
    finally:
        _pyplot().close(fig)
