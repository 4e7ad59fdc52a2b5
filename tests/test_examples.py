"""The two example scripts run (short) and say what they should: the relaxed gain squeezes less."""

from __future__ import annotations

import dataclasses
import importlib.util
import tempfile
from pathlib import Path

import matplotlib.colors as mcolors
import matplotlib.image as mimage
import numpy as np
import pytest
from test_figures import _count_colour
from test_paper import figure_of, saving_figures, whole_figure_axes_pixels

from coopsim.scenario import load_scenario

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_design_and_simulate_writes_its_figure(tmp_path):
    """force.png draws every gain's force along every rigid edge, one colour per gain named once in the legend,
    each visible inside the axes (before: the PNG's magic bytes only, which an empty plot has too)."""
    out = tmp_path / "figures"
    with saving_figures() as saved:
        summaries = _load("design_and_simulate").main(["--scenario", "three_arm_plate", "--duration", "4",
                                                       "--out", str(out)])
    fig, dpi, _ = figure_of(out / "force.png", saved)
    (ax,) = fig.axes
    assert [text.get_text() for text in ax.get_legend().get_texts()] == list(summaries)
    lines = [line for line in ax.get_lines() if len(line.get_xdata()) > 2]
    by_colour = {mcolors.to_hex(line.get_color()) for line in lines}
    assert len(by_colour) == len(summaries)
    assert len(lines) == len(summaries) * len(load_scenario("three_arm_plate").rigid_edges)
    pixels = whole_figure_axes_pixels(mimage.imread(out / "force.png"), fig, ax, dpi)
    assert all(_count_colour(pixels, colour) > 20 for colour in by_colour)
    assert summaries["lqr"]["rms_axial_force"] > 5 * summaries["relaxed"]["rms_axial_force"]


def test_design_and_simulate_writes_into_its_own_folder_not_the_working_directory(tmp_path, monkeypatch):
    """Issue 22: it wrote force.png into the working directory."""
    monkeypatch.chdir(tmp_path)
    module = _load("design_and_simulate")
    module.main(["--scenario", "paper_bar", "--duration", "0.5"])
    assert [p.name for p in tmp_path.iterdir()] == ["results"]
    figure = tmp_path / module.DEFAULT_OUT / "force.png"
    assert module.DEFAULT_OUT.parts[0] == "results" and figure.is_file()  # its content: the test above


def test_custom_scenario_compares_the_gains():
    out = _load("custom_scenario").main(["--mass", "4.0", "--duration", "5"])
    assert out["lqr"]["rms_axial_force"] > 3 * out["relaxed"]["rms_axial_force"]
    assert out["relaxed"]["peak_axial_force_true"] is not None


def _readme_python_snippet() -> str:
    """The README's one ``python`` block (its quickstart), as written."""
    text = (EXAMPLES.parent / "README.md").read_text(encoding="utf-8")
    blocks = text.split("```python\n")[1:]
    assert len(blocks) == 1, "expected one python block in the README (its quickstart)"
    return blocks[0].split("\n```", 1)[0]


def test_readme_python_snippet_runs_as_written(capsys, monkeypatch, tmp_path):
    """The snippet's every line as the README has it; only the design's BFGS budget is capped (25 iterations:
    the full design of the 5 kg plate takes 350 iterations, 20 s to minutes on a loaded machine; designing is
    tested in tests/test_design.py). Issue 22: the snippet failed with MuJoCo's "inertia must satisfy A + B >= C"."""
    import controller.pipeline

    full_design = controller.pipeline.run_design
    monkeypatch.setattr(controller.pipeline, "run_design",
                        lambda config, *a, **k: full_design(dataclasses.replace(config, max_iterations=25), *a, **k))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # a fresh scene cache: the 5 kg plate is built here
    namespace: dict = {}
    exec(compile(_readme_python_snippet(), "README.md (From Python)", "exec"), namespace)  # noqa: S102
    result, scenario = namespace["result"], namespace["scenario"]
    assert scenario.team.obj.mass == 5.0 and scenario.run.seed == 3
    plate = result.summary  # the run went the whole 20 s or settled, with finite forces
    assert result.record.f_int.shape[1:] == (3, 3) and result.record.t.size > 100
    assert np.isfinite(result.record.f_int).all() and not plate["failed"]
    printed = capsys.readouterr().out.split()
    assert float(printed[0]) == pytest.approx(plate["rms_axial_force"]) and plate["rms_axial_force"] > 0


def test_my_compiled_controller_is_its_python_twin_to_round_off():
    """examples/my_compiled_controller.py: the kernel's u is compute_input's to round-off (its loops sum in another
    order than numpy: < 1e-12 m/s on inputs of ~0.1 m/s), so the runs squeeze the bar alike (1e-6 relative); and the
    loop ran the kernel (numba compiled it for the stage's workspace)."""
    import sys

    spec = importlib.util.spec_from_file_location("my_compiled_controller", EXAMPLES / "my_compiled_controller.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks its module up there
    spec.loader.exec_module(module)
    out = module.main(["--scenario", "paper_bar", "--duration", "1.5"])
    assert out["max_u_difference"] < 1e-12
    rms = out["rms_axial_force"]
    assert rms["compiled"] == pytest.approx(rms["python"], rel=1e-6)
    assert rms["compiled"] > 0.0
    assert module.centroid_pd_update.signatures
