"""The figures and summary.md a reader gets: every Markdown table parses into rows of equal length (a small parser of
GitHub-flavoured tables: cells split at unescaped ``|``), labels that fit any scenario, and the figures' content —
read through matplotlib's objects (lines with data, legend entries, colours) and in the saved PNG (the series'
colours inside the axes)."""

import re
from types import SimpleNamespace

import matplotlib
import matplotlib.colors as mcolors
import matplotlib.image as mimage
import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from experiments import figures, hypotheses, paper, sweep, sweep_report


def parse_markdown_tables(text: str) -> list[list[list[str]]]:
    """The tables of a Markdown text, each a list of rows of cells (the delimiter row dropped); a ``\\|`` is text."""
    tables, current = [], []
    for line in text.splitlines() + [""]:
        if line.lstrip().startswith("|"):
            body = line.strip()[1:-1] if line.strip().endswith("|") else line.strip()[1:]
            cells = [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", body)]
            if not all(re.fullmatch(r":?-+:?", c) for c in cells):
                current.append(cells)
        elif current:
            tables.append(current)
            current = []
    return tables


def _summary():
    runs = [paper.RunSpec(scene, gain, ic, 1.0) for scene in ("free", "plate") for gain in ("relaxed", "lqr")
            for ic in (0, 1)]
    row = {"stop_reason": "settled", "peak_axial_force": 1.0, "rms_axial_force": 0.5, "max_formation_error": 0.001,
           "final_goal_error": [0.001, 0.002], "time_to_goal": 12.0, "clip_count": 0, "linear_deviation": 0.002,
           "peak_axial_force_after_5s": 0.1, "max_desired_formation_error": 0.003}
    results = {r.name: {**row, "name": r.name} for r in runs}
    meta = {"cost_final": 1.0, "baseline_cost": 2.0, "iterations": 3, "stop_reason": "gradient_norm"}
    return paper.summarise(runs, results, meta, "fast", 1.0)


def test_every_table_of_summary_md_parses_into_rows_of_equal_length():
    text = paper.format_summary_md(_summary())
    tables = parse_markdown_tables(text)
    assert tables, text
    for table in tables:
        assert len({len(row) for row in table}) == 1, table
        assert len(table) == 1 + len(paper.METRICS)
    labels = [row[0] for row in tables[0][1:]]
    assert any("|d − d₀|" in label for label in labels)  # the escaped bar came back as text, in its own cell
    assert not any("0.56" in label or "bar" in label for label in labels)  # no paper-only wording for a plate


def test_the_parser_catches_an_unescaped_bar():
    broken = "| metric | a |\n|---|---|\n| max |d − d₀| [mm] | 1 |\n"
    (table,) = parse_markdown_tables(broken)
    assert len(table[0]) != len(table[1])


@pytest.fixture
def saved(monkeypatch):
    """Every figure saved while the test runs, as (figure, dpi), in order: the figure functions save and close
    their figures, so the test reads them here (and their PNGs where they were written: a temporary name first)."""
    found: list[tuple[Figure, float]] = []
    real = Figure.savefig

    def savefig(fig, fname, *args, **kwargs):
        real(fig, fname, *args, **kwargs)
        found.append((fig, kwargs.get("dpi") or fig.dpi))

    monkeypatch.setattr(Figure, "savefig", savefig)
    return found


def _lines_with(ax, points: int) -> list:
    return [line for line in ax.get_lines() if len(line.get_xdata()) == points]


def _axes_pixels(png: np.ndarray, fig: Figure, ax, dpi: float) -> np.ndarray:
    """The saved image's pixels inside ``ax`` (an inner margin of 3 % left out: spines, ticks), for a figure saved
    with ``bbox_inches="tight"``: the image is the figure's tight box, padded by ``savefig.pad_inches``."""
    fig.set_dpi(dpi)  # the renderer of the saved image (a closed figure has lost its own canvas)
    renderer = FigureCanvasAgg(fig).get_renderer()
    tight = fig.get_tightbbox(renderer).padded(matplotlib.rcParams["savefig.pad_inches"])
    assert abs(png.shape[1] - tight.width * dpi) < 3 and abs(png.shape[0] - tight.height * dpi) < 3
    box = ax.get_window_extent(renderer).transformed(fig.dpi_scale_trans.inverted())
    mx, my = 0.03 * box.width, 0.03 * box.height
    left, right = int((box.x0 + mx - tight.x0) * dpi), int((box.x1 - mx - tight.x0) * dpi)
    top, bottom = int((tight.y1 - box.y1 + my) * dpi), int((tight.y1 - box.y0 - my) * dpi)
    return png[top:bottom, left:right, :3]


def _count_colour(pixels: np.ndarray, colour) -> int:
    """The pixels within 0.12 (of 1) of ``colour`` in each channel (a thin antialiased line has few exact ones)."""
    rgb = np.array(mcolors.to_rgb(colour))
    return int(np.all(np.abs(pixels - rgb) < 0.12, axis=-1).sum())


def test_figures_draw_every_series_into_their_axes(tmp_path, saved):
    t = np.linspace(0.0, 20.0, 201)
    s = (t / 20.0)[:, None, None]
    start = np.array([[1.0, 2.0, 1.0], [1.0, 1.44, 1.0]])
    goal = start + [-2.0, -2.5, 0.0]
    xi = start + s * (goal - start)
    trace = figures.Trace(t, xi, np.sin(t), np.sin(t) + 0.01)
    panels = {f"initial condition {k}": {"relaxed": trace, "lqr_linear": figures.Trace(t, xi + 0.01 * k)}
              for k in range(5)}
    figures.plot_top_view(tmp_path / "fig4.png", panels, goal, np.array([[0, 1]]), "test")
    lqr = figures.Trace(t, xi, np.cos(t), np.cos(t) + 0.03)
    figures.plot_axial_force(tmp_path / "fig5.png", {"relaxed": trace, "lqr": lqr}, "test")
    squeezed = xi.copy()
    squeezed[:, 1, 1] += 0.02 * np.sin(t / 3.0)  # the edge's length varies: |d − d₀| has something to show
    figures.plot_distance(tmp_path / "distance.png", {"relaxed": figures.Trace(t, squeezed)}, 0.56, "test")
    assert len(saved) == 3
    (fig4, dpi4), (fig5, dpi5), (dist, dpi_d) = saved
    path4, path5, path_d = (tmp_path / name for name in ("fig4.png", "fig5.png", "distance.png"))
    blue, pink, red = "tab:blue", "tab:pink", "tab:red"
    # Fig. 4: per panel, two robots' paths for each of the two traces, in their colours; the legend names both
    for ax in fig4.axes[:5]:
        paths = _lines_with(ax, t.size)
        assert sorted(mcolors.to_hex(line.get_color()) for line in paths) == sorted(
            [mcolors.to_hex(blue)] * 2 + [mcolors.to_hex(pink)] * 2)
    legend = [text.get_text() for text in fig4.legends[0].get_texts()]
    assert legend == ["relaxed design (physics)", "standard LQR (linear model)", "start", "goal"]
    png = mimage.imread(path4)
    first = _axes_pixels(png, fig4, fig4.axes[0], dpi4)
    assert _count_colour(first, blue) > 50 and _count_colour(first, pink) > 50
    assert _count_colour(_axes_pixels(png, fig4, fig4.axes[5], dpi4), blue) == 0  # the sixth panel is empty
    # Fig. 5: the sensors' force of both gains and the truth (top), the sensors' error of both (bottom)
    top, bottom = fig5.axes
    assert len(_lines_with(top, t.size)) == 4 and len(_lines_with(bottom, t.size)) == 2
    assert [text.get_text() for text in top.get_legend().get_texts()] == [
        "relaxed design — wrist-sensor estimate", "simulator's ground truth", "standard LQR — wrist-sensor estimate"]
    png = mimage.imread(path5)
    for ax in (top, bottom):
        pixels = _axes_pixels(png, fig5, ax, dpi5)
        assert _count_colour(pixels, blue) > 50 and _count_colour(pixels, red) > 50, ax.get_ylabel()
    # the distance: one line in each axes, in the relaxed design's colour
    for ax in dist.axes:
        (line,) = _lines_with(ax, t.size)
        assert mcolors.to_hex(line.get_color()) == mcolors.to_hex(blue)
        assert _count_colour(_axes_pixels(mimage.imread(path_d), dist, ax, dpi_d), blue) > 50
    slow_start = figures.Trace(t, start + s**2 * (goal - start))  # moves slowly at first, fast at the end
    rows = figures.choose_snapshot_rows(slow_start, 5)
    assert rows[0] == 0 and rows[-1] == t.size - 1
    assert np.diff(rows)[0] > 2 * np.diff(rows)[-1]  # evenly spaced along the route: sparse in time where it is slow


def _legend_entries(fig: Figure) -> list[str]:
    legends = list(fig.legends) + [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    return [text.get_text() for legend in legends for text in legend.get_texts()]


def _series_colours(fig: Figure) -> dict[str, set[str]]:
    """Label → the colours of its lines with data (in any axes)."""
    found: dict[str, set[str]] = {}
    for ax in fig.axes:
        for line in ax.get_lines():
            if len(line.get_xdata()) and not line.get_label().startswith("_"):
                found.setdefault(line.get_label(), set()).add(mcolors.to_hex(line.get_color()))
    return found


def _sweep_rows(scenarios: dict[str, bool], gains, values) -> list[dict]:
    rows = []
    for j, (scenario, has_object) in enumerate(scenarios.items()):
        for k, gain in enumerate(gains):  # each series its own values: no line hides another
            for q in values:
                rows.append({"name": f"{scenario}_{gain}_{q}", "scenario": scenario, "controller": gain,
                             "status": "ok", "axis:design.q_bar": q, "has_object": has_object,
                             "peak_axial_force": 1.0 + k if has_object else None,
                             "rms_axial_force": 0.5 + k if has_object else None, "max_formation_error": 1e-3 * q * (1 + k + 2 * j),
                             "max_tracking_error": 0.002, "final_goal_error_max": 0.003, "time_to_goal": 10.0 + k})
    return rows


def test_the_sweep_axis_figure_names_every_series_once_in_distinct_colours(tmp_path, saved):
    """Issue 26: ``axis_design_q_bar.png`` of ``sweeps/qbar.toml`` had no legend entry for paper_free's series
    (the legend was the first panel's, the internal force, which a scene without an object does not have)."""
    spec = SimpleNamespace(name="qbar", samples=0, axes=(sweep.Axis("design.q_bar", values=(10.0, 1000.0)),))
    rows = _sweep_rows({"paper_bar": True, "paper_free": False}, ["relaxed", "lqr"], (10.0, 1000.0))
    written = sweep_report.draw_sweep_figures(tmp_path, spec, rows)
    assert [p.name for p in written] == ["axis_design_q_bar.png"]
    (fig, dpi), = saved
    path = written[0]
    series = ["paper_bar / relaxed", "paper_bar / lqr", "paper_free / relaxed", "paper_free / lqr"]
    assert _legend_entries(fig) == series
    colours = _series_colours(fig)
    assert sorted(colours) == sorted(series) and all(len(c) == 1 for c in colours.values())
    assert len({c for cs in colours.values() for c in cs}) == len(series)
    png = mimage.imread(path)
    formation = fig.axes[2]  # max formation error: every series has it
    assert formation.get_ylabel().startswith("max formation error")
    for line in formation.get_lines():
        assert _count_colour(_axes_pixels(png, fig, formation, dpi), line.get_color()) > 20, line.get_label()


def test_more_than_ten_sweep_series_keep_distinct_colours(tmp_path, saved):
    spec = SimpleNamespace(name="many", samples=0, axes=(sweep.Axis("design.q_bar", values=(10.0, 1000.0)),))
    gains = [f"g{k}" for k in range(12)]
    sweep_report.draw_sweep_figures(tmp_path, spec, _sweep_rows({"s": True}, gains, (10.0, 1000.0)))
    (fig, _), = saved
    assert _legend_entries(fig) == gains
    colours = _series_colours(fig)
    assert len({c for cs in colours.values() for c in cs}) == 12 and all(len(c) == 1 for c in colours.values())


def test_a_sweep_whose_runs_all_failed_draws_without_a_matplotlib_warning(tmp_path, saved, recwarn):
    spec = SimpleNamespace(name="failed", samples=0, axes=(sweep.Axis("design.q_bar", values=(10.0,)),))
    rows = [{"name": "r", "scenario": "s", "controller": "lqr", "status": "failed", "axis:design.q_bar": 10.0}]
    sweep_report.draw_sweep_figures(tmp_path, spec, rows)
    # matplotlib's "No artists with labels found to put in legend" names the caller's file, not matplotlib's
    assert not [w for w in recwarn if issubclass(w.category, UserWarning)], [str(w.message) for w in recwarn]


def test_hypothesis_a_gives_each_candidate_its_own_colour_and_legend_entry(tmp_path, saved):
    """Issue 26: ``hypothesis_a.png`` drew "ideal" and "all together" in the same blue (11 series, 10 colours)."""
    labels = [*hypotheses.CANDIDATES, "all together"]
    t = np.linspace(0.0, 5.0, 51)
    rows = [{"label": f"a:{label}", "gain": gain, "t": t, "f_axial": np.full(t.size, k + 0.5 * (gain == "lqr")),
             "goal_error": np.full(t.size, 0.01 * (k + 1))}
            for k, label in enumerate(labels) for gain in ("relaxed", "lqr")]
    hypotheses.plot(tmp_path, rows, {"b": {}, "hw": {}})
    (fig, _), = saved
    assert (tmp_path / "hypothesis_a.png").is_file()
    force = fig.axes[0]
    assert [text.get_text() for text in force.get_legend().get_texts()] == labels
    lines = _lines_with(force, t.size)
    assert len(lines) == 2 * len(labels)
    pairs = {(mcolors.to_hex(line.get_color()), line.get_linestyle()) for line in lines}
    assert len(pairs) == len(lines)  # every (colour, style) pair once: candidate by colour, gain by style
    relaxed = [mcolors.to_hex(line.get_color()) for line in lines if line.get_linestyle() == "-"]
    assert len(set(relaxed)) == len(labels)
