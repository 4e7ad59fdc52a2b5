"""How much of an imperfection each controller tolerates: from a sweep's results table, the smallest value of each
swept axis (the other axes at their smallest value) at which a metric reaches ``factor`` × its value at the
reference point (every axis at its smallest value), per scenario and controller.

    python -m experiments.tolerance FOLDER [FOLDER ...] [--metric rms_axial_force] [--factor 2]

prints three Markdown tables (the ones docs/challenge.md holds, sweeps/challenge.toml):

- **reference**: per scenario × controller, the metric at the reference point, the share of the sweep's runs that
  ended normally (``duration`` or ``settled``) and at the goal (``time_to_goal`` finite);
- **tolerance**: per axis, the smallest swept value whose metric is ≥ ``factor`` × the reference (``> v_max``: it
  never was, within the swept range; ``—``: the reference run did not end normally). A run that stopped
  abnormally counts as reaching the factor (it did not tolerate the value);
- **ranking**: per scenario and point on an axis, the controllers that ended normally, by the metric (lowest
  first) — whether a design keeps its lead as the imperfection grows.

A pure table reader: the runs are the sweep's (``coopsim sweep``); nothing here simulates.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

NORMAL_STOPS = ("duration", "settled")
"""The stop reasons of a run that ended normally (:data:`sim.loop.STOP_REASONS`)."""


def read_table(*folders: Path):
    """The sweeps' results (one pandas DataFrame: the rows of every folder's ``results.parquet``, e.g. one sweep's
    controllers and another's on the same axes), with ``normal``: whether each run ended normally."""
    import pandas as pd  # noqa: PLC0415 (only for this command)

    from experiments.sweep import read_results  # noqa: PLC0415

    table = pd.DataFrame([row for folder in folders for row in read_results(Path(folder) / "results.parquet")])
    table["normal"] = table["stop_reason"].isin(NORMAL_STOPS) & (table["status"] != "failed")
    return table


def list_axes(table) -> list[str]:
    """The swept axes' columns (``axis:<path>``), in the table's order."""
    return [c for c in table.columns if c.startswith("axis:")]


def compute_tolerances(table, metric: str, factor: float) -> list[dict]:
    """Per scenario × controller: the reference metric, the normal and at-goal shares, and per axis the smallest
    value at which the metric reaches ``factor`` × the reference (None: never within the range; NaN: no
    reference)."""
    axes = list_axes(table)
    lowest = {a: table[a].min() for a in axes}
    rows = []
    for (scenario, controller), group in table.groupby(["scenario", "controller"], sort=False):
        at_ref = group
        for a in axes:
            at_ref = at_ref[at_ref[a] == lowest[a]]
        ref = at_ref.iloc[0] if len(at_ref) else None
        reference = float(ref[metric]) if ref is not None and ref["normal"] else math.nan
        row = {"scenario": scenario, "controller": controller, "reference": reference,
               "normal": float(group["normal"].mean()),
               "at_goal": float(np.isfinite(group["time_to_goal"].astype(float)).mean()), "runs": len(group),
               "tolerance": {}}
        for a in axes:
            line = group
            for b in axes:
                if b != a:
                    line = line[line[b] == lowest[b]]
            line = line.sort_values(a)
            found = None
            if math.isnan(reference):
                found = math.nan
            else:
                for _, run in line.iterrows():
                    if run[a] == lowest[a]:
                        continue
                    if not run["normal"] or float(run[metric]) >= factor * reference:
                        found = float(run[a])
                        break
            row["tolerance"][a] = (found, float(line[a].max()) if len(line) else math.nan)
        rows.append(row)
    return rows


def rank_controllers(table, metric: str) -> list[dict]:
    """Per scenario, axis and value on that axis (the others at their smallest): the controllers that ended
    normally, by the metric, lowest first, as (controller, value) pairs."""
    axes = list_axes(table)
    lowest = {a: table[a].min() for a in axes}
    out = []
    for scenario, group in table.groupby("scenario", sort=False):
        for a in axes:
            line = group
            for b in axes:
                if b != a:
                    line = line[line[b] == lowest[b]]
            for value, runs in line.groupby(a):
                ok = runs[runs["normal"]].sort_values(metric)
                out.append({"scenario": scenario, "axis": a, "value": float(value),
                            "ranking": [(c, float(m)) for c, m in zip(ok["controller"], ok[metric], strict=True)],
                            "stopped": sorted(runs.loc[~runs["normal"], "controller"])})
    return out


def _format_value(v: float) -> str:
    return f"{v:g}"


def format_tables(table, metric: str, factor: float) -> str:
    """The three Markdown tables of the module docstring."""
    axes = list_axes(table)
    names = [a.removeprefix("axis:") for a in axes]
    rows = compute_tolerances(table, metric, factor)
    lines = [f"**Reference** (every axis at its smallest value): {metric}; the share of all the sweep's runs of "
             "each controller that ended normally and that reached the goal.", "",
             "| scenario | controller | reference | ended normally | at the goal | runs |", "|---|---|---|---|---|---|"]
    for r in rows:
        ref = "stopped" if math.isnan(r["reference"]) else f"{r['reference']:.3g}"
        lines.append(f"| {r['scenario']} | {r['controller']} | {ref} | {r['normal']:.0%} | {r['at_goal']:.0%} | "
                     f"{r['runs']} |")
    lines += ["", f"**Tolerance**: the smallest value of each axis (the others at their smallest) at which {metric} "
              f"reaches {factor:g} × the reference, or the run stops abnormally.", "",
              "| scenario | controller | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
    for r in rows:
        cells = []
        for a in axes:
            found, top = r["tolerance"][a]
            cells.append("—" if found is not None and math.isnan(found) else
                         f"> {_format_value(top)}" if found is None else _format_value(found))
        lines.append(f"| {r['scenario']} | {r['controller']} | " + " | ".join(cells) + " |")
    lines += ["", f"**Ranking** by {metric} (lowest first) of the controllers that ended normally, along each axis "
              "(the others at their smallest); stopped: the controllers that did not.", "",
              "| scenario | axis | value | ranking | stopped |", "|---|---|---|---|---|"]
    for r in rank_controllers(table, metric):
        ranking = ", ".join(f"{c} {m:.3g}" for c, m in r["ranking"])
        lines.append(f"| {r['scenario']} | {r['axis'].removeprefix('axis:')} | {_format_value(r['value'])} | "
                     f"{ranking} | {', '.join(r['stopped']) or '—'} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m experiments.tolerance", description=__doc__.split("\n\n")[0])
    parser.add_argument("folders", type=Path, nargs="+", help="sweep output folders (their results.parquet)")
    parser.add_argument("--metric", default="rms_axial_force", help="a results column (default: %(default)s)")
    parser.add_argument("--factor", type=float, default=2.0, help="the growth that counts (default: %(default)s)")
    args = parser.parse_args(argv)
    for folder in args.folders:
        if not (folder / "results.parquet").is_file():
            print(f"tolerance: {folder} holds no results.parquet (run `coopsim sweep` into it first)",
                  file=sys.stderr)
            return 2
    table = read_table(*args.folders)
    if args.metric not in table.columns:
        print(f"tolerance: unknown metric {args.metric!r}; the table's numeric columns: "
              f"{', '.join(c for c in table.columns if table[c].dtype.kind == 'f')}", file=sys.stderr)
        return 2
    if not args.factor > 1.0:
        print(f"tolerance: --factor must be > 1; received {args.factor}", file=sys.stderr)
        return 2
    sys.stdout.write(format_tables(table, args.metric, args.factor))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
