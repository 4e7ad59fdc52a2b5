"""The figures and summary.md a reader gets: every Markdown table parses into rows of equal length (a small parser of
GitHub-flavoured tables: cells split at unescaped ``|``), labels that fit any scenario, and the figures' PNGs."""

import re

import numpy as np

from experiments import figures, paper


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


def test_figures_write_pngs(tmp_path):
    t = np.linspace(0.0, 20.0, 201)
    s = (t / 20.0)[:, None, None]
    start = np.array([[1.0, 2.0, 1.0], [1.0, 1.44, 1.0]])
    goal = start + [-2.0, -2.5, 0.0]
    xi = start + s * (goal - start)
    trace = figures.Trace(t, xi, np.sin(t), np.sin(t) + 0.01)
    panels = {f"initial condition {k}": {"relaxed": trace, "lqr_linear": figures.Trace(t, xi + 0.01 * k)}
              for k in range(5)}
    figures.plot_top_view(tmp_path / "fig4.png", panels, goal, np.array([[0, 1]]), "test")
    figures.plot_axial_force(tmp_path / "fig5.png", {"relaxed": trace, "lqr": trace}, "test")
    figures.plot_distance(tmp_path / "distance.png", {"relaxed": trace}, 0.56, "test")
    for name in ("fig4.png", "fig5.png", "distance.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    slow_start = figures.Trace(t, start + s**2 * (goal - start))  # moves slowly at first, fast at the end
    rows = figures.choose_snapshot_rows(slow_start, 5)
    assert rows[0] == 0 and rows[-1] == t.size - 1
    assert np.diff(rows)[0] > 2 * np.diff(rows)[-1]  # evenly spaced along the route: sparse in time where it is slow
