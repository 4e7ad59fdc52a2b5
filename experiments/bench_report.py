"""The outputs of ``coopsim bench`` from its rows (:func:`experiments.sweep_report.collect_rows` plus ``block``,
``bench_scenario`` and ``scene``): ``leaderboard.md`` and ``leaderboard.png``.

Per bench scenario × controller (ideal block; "with the object" is the scene named by the object's kind, "free" the
scene without it; a failed run — one that raised — counts in no figure):

- ``RMS F`` [N]: the RMS internal force along the worst rigid edge, from the wrist sensors and from the truth (the
  simulator's), mean over the initial conditions, with the object; ``peak F`` [N]: the largest over them.
- ``form. err. free`` [mm]: the largest formation error |‖ξ_i − ξ_j‖ − d₀| without the object, mean over the ICs.
- ``t goal`` [s]: the median time to within 1 cm of the goal with the object, over the runs that got there
  (``k/n`` when not all did; ``> T`` when none did within the bound T).
- ``effort`` [N²·m²·s]: ∫‖τ‖² dt with the object, mean; ``τ/limit``: the largest |τ| ÷ the joint's limit.
- ``ok``: the ideal runs (both scenes) that ended normally; ``MC ok``, ``MC goal`` [%]: the Monte Carlo's share of
  runs that ended normally and that ended at the goal (its scenario only).
- ``µs/step``: the controller's own compute_input time per physics step (``compiled``: a linear gain folded into
  the impedance map, which costs nothing beyond the map).

Then the internal force per rigid edge for the teams of more than one edge, the Monte Carlo's distribution per
controller with its stop reasons, and the runs that stopped abnormally.
"""

from __future__ import annotations

import math
import os
from collections import Counter
from pathlib import Path

import numpy as np

from coopsim.atomic import atomic_path
from experiments.sweep_report import name_edge_column

MAX_LISTED = 40
"""Abnormal runs listed by name in leaderboard.md (the rest counted)."""


def _fmt(v, digits: int = 3) -> str:
    return "–" if v is None or not math.isfinite(v) else f"{v:.{digits}g}"


def _values(rows: list[dict], key: str, scale: float = 1.0) -> np.ndarray:
    return np.array([r[key] * scale for r in rows if r.get(key) is not None and r["status"] != "failed"], float)


def _mean(rows, key, scale=1.0) -> float | None:
    v = _values(rows, key, scale)
    return float(v.mean()) if v.size else None


def _max(rows, key, scale=1.0) -> float | None:
    v = _values(rows, key, scale)
    return float(v.max()) if v.size else None


def _time_to_goal(rows: list[dict]) -> str:
    done = [r for r in rows if r["status"] != "failed"]
    times = _values(done, "time_to_goal")
    if not done:
        return "–"
    if not times.size:
        return f"> {max(r['duration'] for r in done):g}"
    cell = f"{np.median(times):.1f}"
    return cell if times.size == len(done) else f"{cell} ({times.size}/{len(done)})"


def _share(rows: list[dict], test) -> str:
    return f"{100.0 * sum(bool(test(r)) for r in rows) / len(rows):.0f}" if rows else "–"


def _at_goal(row: dict) -> bool:
    return row["status"] == "ok" and row.get("time_to_goal") is not None


def _select(rows, block, base=None, controller=None, scene=None) -> list[dict]:
    return [r for r in rows if r["block"] == block and (base is None or r["bench_scenario"] == base)
            and (controller is None or r["controller"] == controller)
            and (scene is None or (r["scene"] == "free") == (scene == "free"))]


def summarize_cell(rows: list[dict], base: str, controller: str) -> dict:
    """The leaderboard's figures of one scenario × controller (see the module docstring), as numbers."""
    loaded = _select(rows, "ideal", base, controller, "object")
    free = _select(rows, "ideal", base, controller, "free")
    mc = _select(rows, "mc", base, controller)
    everything = _select(rows, "ideal", base, controller) + mc
    us = _values(everything, "controller_us_per_step")
    return {
        "rms": _mean(loaded, "rms_axial_force"), "rms_true": _mean(loaded, "rms_axial_force_true"),
        "peak": _max(loaded, "peak_axial_force"), "peak_true": _max(loaded, "peak_axial_force_true"),
        "formation_free_mm": _mean(free, "max_formation_error", 1000.0), "time_to_goal": _time_to_goal(loaded),
        "effort": _mean(loaded, "effort"), "torque_ratio": _max(loaded, "peak_torque_ratio_max"),
        "ideal_ok": (sum(r["status"] == "ok" for r in loaded + free), len(loaded + free)),
        "mc_runs": len(mc), "mc_ok": _share(mc, lambda r: r["status"] == "ok"), "mc_goal": _share(mc, _at_goal),
        "us_per_step": float(us.mean()) if us.size else None,
        "has_runs": bool(everything),
    }


def _order(rows: list[dict], key: str) -> list[str]:
    return list(dict.fromkeys(r[key] for r in rows))


def format_leaderboard_md(plan, rows: list[dict], wall_time: float, reused: int, command: str) -> str:
    """leaderboard.md (see the module docstring)."""
    status = Counter(r["status"] for r in rows)
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg()) if hasattr(os, "getloadavg") else "?"
    mc_text = (f"a Monte Carlo of {plan.samples} samples per controller on {plan.mc_scenario}"
               if plan.mc_scenario else "no Monte Carlo")
    lines = ["# coopsim bench — leaderboard", "",
             f"`coopsim {command}`: {len(rows)} runs ({status['ok']} ended normally, {status['abnormal']} stopped "
             f"abnormally, {status['failed']} raised; {reused} reused from an earlier call) — scenarios "
             f"{', '.join(plan.scenarios)} with and without the object, controllers {', '.join(plan.controllers)}, "
             f"{mc_text}. Wall time {wall_time:.0f} s; load average (1, 5, 15 min) at the end {load}.", ""]
    if plan.skipped:
        lines += ["Skipped: " + "; ".join(plan.skipped) + ".", ""]
    lines += ["Forces [N] along the worst rigid edge (sensors / truth), with the object: RMS mean over the ICs, "
              "peak the largest; formation error [mm] without the object; columns in docs/bench.md.", "",
              "| scenario | controller | RMS F sensors | RMS F truth | peak F sensors | peak F truth | form. err. free "
              "[mm] | t goal [s] | effort [N²m²s] | τ/limit | ok | MC ok % | MC goal % | µs/step |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for base in plan.scenarios:
        for controller in plan.controllers:
            c = summarize_cell(rows, base, controller)
            if not c["has_runs"]:
                continue
            us = "compiled" if c["us_per_step"] is None else f"{c['us_per_step']:.1f}"
            mc = (c["mc_ok"], c["mc_goal"]) if c["mc_runs"] else ("–", "–")
            lines.append(
                f"| {base} | {controller} | {_fmt(c['rms'])} | {_fmt(c['rms_true'])} | {_fmt(c['peak'])} | "
                f"{_fmt(c['peak_true'])} | {_fmt(c['formation_free_mm'])} | {c['time_to_goal']} | "
                f"{_fmt(c['effort'])} | {_fmt(c['torque_ratio'], 2)} | {c['ideal_ok'][0]}/{c['ideal_ok'][1]} | "
                f"{mc[0]} | {mc[1]} | {us} |")
    lines.append("")
    lines += _per_edge_tables(plan, rows)
    lines += _monte_carlo_table(plan, rows)
    lines += _network_table(plan, rows)
    lines += _abnormal_list(rows)
    return "\n".join(lines)


def _per_edge_tables(plan, rows: list[dict]) -> list[str]:
    lines = []
    edges_of = {p.task.name: p.edges for p in plan.runs}
    for base in plan.scenarios:
        loaded = _select(rows, "ideal", base, scene="object")
        edges = edges_of[loaded[0]["name"]] if loaded else ()
        if len(edges) < 2:
            continue
        lines += [f"## {base}: internal force per rigid edge (sensors), RMS mean / peak max over the ICs [N]", "",
                  "| controller | " + " | ".join(f"edge {i + 1}–{j + 1}" for i, j in edges) + " |",
                  "|---|" + "---|" * len(edges)]
        for controller in plan.controllers:
            runs = [r for r in loaded if r["controller"] == controller]
            if not runs:
                continue
            cells = [f"{_fmt(_mean(runs, name_edge_column('rms_axial_force_per_edge', e)))} / "
                     f"{_fmt(_max(runs, name_edge_column('peak_axial_force_per_edge', e)))}" for e in edges]
            lines.append(f"| {controller} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


def _monte_carlo_table(plan, rows: list[dict]) -> list[str]:
    mc = _select(rows, "mc")
    if not mc:
        return []
    lines = [f"## Monte Carlo on {plan.mc_scenario}: {plan.samples} samples per controller", "",
             "Peak and RMS internal force (sensors, worst edge) over the runs that ended normally: median and 95th "
             "percentile.", "",
             "| controller | runs | ok % | at goal % | peak F p50 | peak F p95 | RMS F p50 | RMS F p95 | stop reasons |",
             "|---|---|---|---|---|---|---|---|---|"]
    for controller in plan.controllers:
        runs = [r for r in mc if r["controller"] == controller]
        if not runs:
            continue
        ok = [r for r in runs if r["status"] == "ok"]
        cells = []
        for key in ("peak_axial_force", "rms_axial_force"):
            v = _values(ok, key)
            cells += [_fmt(np.percentile(v, 50)), _fmt(np.percentile(v, 95))] if v.size else ["–", "–"]
        reasons = Counter(r.get("stop_reason") or r["status"] for r in runs)
        lines.append(f"| {controller} | {len(runs)} | {_share(runs, lambda r: r['status'] == 'ok')} | "
                     f"{_share(runs, _at_goal)} | " + " | ".join(cells) + " | "
                     + ", ".join(f"{k} {n}" for k, n in reasons.most_common()) + " |")
    lines.append("")
    return lines


def _network_table(plan, rows: list[dict]) -> list[str]:
    """The separate-bases block: per scenario × controller, the RMS internal force at the reference point (point 0:
    every axis at its first value) and, along each axis, at its last value as a multiple of the reference (the
    runs that stopped abnormally count as ``stopped``)."""
    net = _select(rows, "net")
    if not net:
        return []
    axes = [c for c in net[0] if c.startswith("axis:")]
    lines = ["## Separate bases over the network (the grid's axes one at a time through the reference)", "",
             "RMS internal force (sensors, worst edge) [N] at the reference, and at each axis's last value ÷ the "
             "reference (its full reading: `python -m experiments.tolerance` on a `coopsim sweep` of the same "
             "file, docs/challenge.md).", "",
             "| scenario | controller | ok % | RMS F at the reference | "
             + " | ".join(f"{a.removeprefix('axis:')} = {_fmt(max(r[a] for r in net))}" for a in axes) + " |",
             "|---|---|---|---|" + "---|" * len(axes)]
    for base in plan.network_scenarios:
        for controller in plan.controllers:
            runs = _select(net, "net", base, controller)
            if not runs:
                continue
            ref = [r for r in runs if r["point"] == 0]
            ref_ok = ref and ref[0]["status"] == "ok"
            reference = ref[0]["rms_axial_force"] if ref_ok else None
            cells = []
            for a in axes:
                top = max(r[a] for r in runs)
                end = [r for r in runs if r["point"] != 0 and r[a] == top]
                if not end or reference is None:
                    cells.append("–")
                elif end[0]["status"] != "ok":
                    cells.append("stopped")
                else:
                    cells.append(f"{end[0]['rms_axial_force'] / reference:.2g}×")
            lines.append(f"| {base} | {controller} | {_share(runs, lambda r: r['status'] == 'ok')} | "
                         f"{_fmt(reference) if reference is not None else 'stopped'} | " + " | ".join(cells) + " |")
    lines.append("")
    return lines


def _abnormal_list(rows: list[dict]) -> list[str]:
    bad = [r for r in rows if r["status"] != "ok" and r["block"] == "ideal"]
    if not bad:
        return []
    lines = ["## Ideal runs that stopped abnormally or raised", ""]
    for r in bad[:MAX_LISTED]:
        why = r.get("error") or f"{r.get('stop_reason')} at {r.get('sim_time', 0):.1f} s"
        lines.append(f"- {r['name']}: {r['status']} — {str(why).replace('|', '/')}")
    if len(bad) > MAX_LISTED:
        lines.append(f"- … and {len(bad) - MAX_LISTED} more (results.parquet)")
    lines.append("")
    return lines


FLOOR = {"rms": 1e-3, "formation_free_mm": 1e-2}
"""Log axes: values below these [N, mm] are drawn at them."""


def draw_leaderboard_figure(path: Path, rows: list[dict]) -> Path:
    """leaderboard.png: per scenario × controller, the mean RMS internal force with the object (sensors, worst edge)
    against the mean formation error without it, log axes; colour = controller, marker = scenario."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from experiments.figures import distinct_colours

    ideal = [r for r in rows if r["block"] == "ideal"]
    controllers, scenarios = _order(ideal, "controller"), _order(ideal, "bench_scenario")
    markers = "osD^vP*Xh<>"
    colours = distinct_colours(len(controllers))  # tab10 wraps at 10 controllers: two would share a colour
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    for ci, controller in enumerate(controllers):
        for si, base in enumerate(scenarios):
            c = summarize_cell(rows, base, controller)
            if c["rms"] is None or c["formation_free_mm"] is None:
                continue
            ax.plot(max(c["formation_free_mm"], FLOOR["formation_free_mm"]), max(c["rms"], FLOOR["rms"]),
                    markers[si % len(markers)], color=colours[ci], ms=8, alpha=0.85)
    for ci, controller in enumerate(controllers):
        ax.plot([], [], "-", lw=5, color=colours[ci], label=controller)  # colour swatches: markers mean scenarios
    for si, base in enumerate(scenarios):
        ax.plot([], [], markers[si % len(markers)], color="0.4", label=base)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("max formation error without the object [mm] (mean over the ICs)")
    ax.set_ylabel("RMS internal force with the object [N] (sensors, worst edge)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    ax.set_title("coopsim bench: squeeze vs formation keeping (lower left is better)")
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png")
    plt.close(fig)
    return path
