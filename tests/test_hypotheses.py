"""``coopsim hypotheses``, shortened: the base check on the fast design (3 s runs) writes its tables and figure, and
says what it measured: the fast relaxed design asks more of the base than a realistic one gives."""

from __future__ import annotations

import json

import matplotlib.colors as mcolors
import matplotlib.image as mimage
import numpy as np
from test_figures import _count_colour
from test_paper import figure_of, saving_figures, whole_figure_axes_pixels

from experiments import hypotheses


def test_bases_part_runs_and_flags_the_fast_design(tmp_path):
    with saving_figures() as saved:
        assert hypotheses.main(["--preset", "fast", "--only", "bases", "--duration", "3", "--jobs", "2",
                                "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "hypotheses.json").read_text())
    bases = result["bases"]
    # measured: the fast relaxed design drives the base at ≈ 1.5 m/s and ≈ 20 m/s² in its first seconds
    assert bases["relaxed"]["platform_peak_speed"] > hypotheses.REALISTIC_BASE["max_velocity"]
    assert bases["lqr"]["platform_peak_speed"] < 0.3
    md = (tmp_path / "hypotheses.md").read_text()
    assert "| relaxed |" in md and "| no |" in md
    b = result["b"]
    assert b["lag 400 ms"]["max_path_deviation_from_ideal_base"] > b["lag 50 ms"]["max_path_deviation_from_ideal_base"]
    _check_hypothesis_b_figure(tmp_path / "hypothesis_b.png", saved, b)


def _check_hypothesis_b_figure(path, saved, b: dict) -> None:
    """hypothesis_b.png draws (b)'s numbers: left, a deviation and a chattering bar per lagging base at the heights
    of ``hypotheses.json``; right, each lagging base's distance from the ideal base's run as a line, named in the
    legend; every bar series and line visible in its axes' pixels (before: the PNG's magic bytes only)."""
    fig, dpi, _ = figure_of(path, saved)
    image = mimage.imread(path)
    bars, lines = fig.axes
    shown = [k for k in b if k != "ideal (lqr)"]  # the relaxed runs; the lagging ones against the "ideal" one
    lagging = [k for k in shown if k != "ideal"]
    assert [text.get_text() for text in bars.get_xticklabels()] == shown
    deviation, chattering = bars.containers
    np.testing.assert_allclose([p.get_height() for p in deviation],
                               [1000 * (b[k]["max_path_deviation_from_ideal_base"] or 0.0) for k in shown])
    np.testing.assert_allclose([p.get_height() for p in chattering],
                               [1000 * b[k]["chattering_rms_above_1hz"] for k in shown])
    left = whole_figure_axes_pixels(image, fig, bars, dpi)
    for container in (deviation, chattering):
        assert _count_colour(left, container.patches[0].get_facecolor()) > 20
    drawn = [line for line in lines.get_lines() if len(line.get_xdata()) > 2]
    assert [line.get_label() for line in drawn] == lagging
    assert [text.get_text() for text in lines.get_legend().get_texts()] == lagging
    assert len({mcolors.to_hex(line.get_color()) for line in drawn}) == len(lagging)
    right = whole_figure_axes_pixels(image, fig, lines, dpi)
    for line in drawn:
        assert np.all(np.asarray(line.get_ydata()) > 0.0), line.get_label()  # drawn on the log axis
        assert _count_colour(right, line.get_color()) > 20, line.get_label()


def test_the_merged_candidates_hold_every_setting():
    """"all together" carries every candidate's every setting, none dropped, none added (and so no two candidates
    set one key differently)."""
    merged = hypotheses._merge(hypotheses.CANDIDATES.values())
    settings = [(table, key, value) for candidate in hypotheses.CANDIDATES.values()
                for table, values in candidate.items() for key, value in values.items()]
    assert {(table, key) for table, values in merged.items() for key in values} == {(t, k) for t, k, _ in settings}
    for table, key, value in settings:
        assert merged[table][key] == value, (table, key)
