"""The paper's experiment end to end, shortened (fast preset, initial condition 0, 20 s per run), through the same
code path as ``coopsim paper``; and its regression values (tests/golden/paper_short.json)."""

from __future__ import annotations

import importlib.util
import json
from contextlib import contextmanager
from pathlib import Path
from typing import NamedTuple

import matplotlib.colors as mcolors
import matplotlib.image as mimage
import mujoco
import numpy as np
import pytest
from helpers import interrupt_after_first_run
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from test_figures import _axes_pixels, _count_colour

from controller.config import hash_config, preset
from experiments import figures, paper
from sim.record.npz import load_run_npz
from sim.record.rrd import read_rrd_scalars

_spec = importlib.util.spec_from_file_location("golden_regenerate", Path(__file__).parent / "golden" / "regenerate.py")
golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(golden)

SCENES, GAINS = ("free", "bar"), ("relaxed", "lqr")
RUNS = [f"{scene}_{gain}_ic0" for scene in SCENES for gain in GAINS]


class SavedFigure(NamedTuple):
    figure: Figure
    dpi: float
    png: bytes


@contextmanager
def saving_figures():
    """Every figure saved inside the block, with its dpi and the PNG it wrote (the figure functions close their
    figures and write to a temporary name first: a test finds a written file's figure by its bytes)."""
    found: list[SavedFigure] = []
    real = Figure.savefig

    def savefig(fig, fname, *args, **kwargs):
        real(fig, fname, *args, **kwargs)
        found.append(SavedFigure(fig, kwargs.get("dpi") or fig.dpi, Path(fname).read_bytes()))

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(Figure, "savefig", savefig)
        yield found


def figure_of(path: Path, saved: list[SavedFigure]) -> SavedFigure:
    """The figure whose PNG ``path`` is."""
    (entry,) = [s for s in saved if s.png == path.read_bytes()]
    return entry


def whole_figure_axes_pixels(image: np.ndarray, fig: Figure, ax, dpi: float) -> np.ndarray:
    """The pixels of ``image`` inside ``ax`` (an inner margin of 3 % left out: spines, ticks), for a figure saved
    whole at ``dpi`` (without ``bbox_inches="tight"``: for those, ``test_figures._axes_pixels``)."""
    fig.set_dpi(dpi)  # the renderer of the saved image (a closed figure has lost its own canvas)
    box = ax.get_window_extent(FigureCanvasAgg(fig).get_renderer())  # [pixels] from the bottom left
    height = image.shape[0]
    assert abs(height - fig.get_figheight() * dpi) < 2 and abs(image.shape[1] - fig.get_figwidth() * dpi) < 2
    mx, my = 0.03 * box.width, 0.03 * box.height
    return image[int(height - box.y1 + my):int(height - box.y0 - my), int(box.x0 + mx):int(box.x1 - mx), :3]


@pytest.fixture(scope="module")
def _short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    with saving_figures() as saved:
        assert paper.main([*golden.SHORT_ARGS, "--out", str(out)]) == 0
    return out, json.loads((out / "summary.json").read_text()), saved


@pytest.fixture(scope="module")
def short_experiment(_short_run):
    return _short_run[:2]


def test_outputs_are_complete(short_experiment):
    out, summary = short_experiment
    for name in ("fig4_paths_free.png", "fig4_paths_bar.png", "fig5_axial_force.png", "distance_free.png",
                 "distance_bar.png"):
        assert (out / name).is_file(), name
    for run in RUNS:
        assert (out / f"{run}.rrd").stat().st_size > 10_000
        assert (out / "runs" / run / "run.npz").is_file()
        assert summary["runs"][run]["stop_reason"] in ("duration", "settled")
    assert "| metric |" in (out / "summary.md").read_text()
    assert not list(out.rglob("*.tmp*")), "a temporary file was left behind"


def test_every_figure_draws_its_runs_into_its_axes(_short_run):
    """Each PNG is a figure the experiment drew, each drawn axes holds series with a run's samples, each coloured
    series shows in the PNG's pixels inside its axes, and the paths and forces drawn are the runs' records (before:
    the PNG's magic bytes only, which an empty plot has too)."""
    out, _, saved = _short_run
    records = {run: load_run_npz(out / "runs" / run / "run.npz") for run in RUNS}
    lengths = {rec.t.size for rec in records.values()}
    pngs = sorted(out.glob("*.png"))
    assert len(pngs) == len(saved)
    for path in pngs:
        fig, dpi, _ = figure_of(path, saved)
        image = mimage.imread(path)
        drawn = [ax for ax in fig.axes if ax.axison]
        assert drawn, path.name
        for ax in drawn:
            series = [line for line in ax.get_lines() if len(line.get_xdata()) in lengths]
            assert series, (path.name, ax.get_ylabel())
            pixels = _axes_pixels(image, fig, ax, dpi)
            for line in series:
                if mcolors.to_hex(line.get_color()) != "#000000":  # black: the truth, and the zero line and text
                    assert _count_colour(pixels, line.get_color()) > 20, (path.name, line.get_label())
    colour = {gain: mcolors.to_hex(figures.STYLES[gain]["color"]) for gain in GAINS}
    for scene in SCENES:  # Fig. 4: the grip points' recorded paths, every gain and its linear model in the legend
        fig = figure_of(out / f"fig4_paths_{scene}.png", saved).figure
        legend = [text.get_text() for text in fig.legends[0].get_texts()]
        assert [figures.STYLES[k]["label"] for g in GAINS for k in (g, f"{g}_linear")] == legend[:2 * len(GAINS)]
        for gain in GAINS:
            xi = records[f"{scene}_{gain}_ic0"].xi
            paths = [np.column_stack(line.get_data()) for line in fig.axes[0].get_lines()
                     if mcolors.to_hex(line.get_color()) == colour[gain] and len(line.get_xdata()) == len(xi)]
            assert len(paths) == xi.shape[1]
            for i, path in enumerate(paths):  # (exact: the figure plots the record's own values, copied, in
                np.testing.assert_array_equal(path, xi[:, i, :2])  # this process: nothing is recomputed)
    top = figure_of(out / "fig5_axial_force.png", saved).figure.axes[0]  # Fig. 5: the sensors' recorded force
    for gain in GAINS:
        (line,) = [line for line in top.get_lines() if mcolors.to_hex(line.get_color()) == colour[gain]]
        # (exact: the line's data is the record's array, read from the same run.npz in this process)
        np.testing.assert_array_equal(line.get_ydata(), records[f"bar_{gain}_ic0"].f_axial[:, 0])


def test_recording_replays_the_same_internal_force(short_experiment):
    out, _ = short_experiment
    record = load_run_npz(out / "runs" / "bar_lqr_ic0" / "run.npz")
    t, f = read_rrd_scalars(out / "bar_lqr_ic0.rrd", "plots/f_axial/edge_0")
    np.testing.assert_allclose(t, record.t, atol=1e-9)
    np.testing.assert_array_equal(f, record.f_axial[:, 0])


def test_the_papers_claims_hold_on_the_short_run(short_experiment):
    _, summary = short_experiment
    table = summary["table"]
    # with the bar, the relaxed design squeezes the bar far less than the LQR (Fig. 5)
    assert table["bar"]["lqr"]["peak_axial_force"]["worst"] > 3.0 * table["bar"]["relaxed"]["peak_axial_force"]["worst"]
    assert table["bar"]["lqr"]["rms_axial_force"]["worst"] > 20.0 * table["bar"]["relaxed"]["rms_axial_force"]["worst"]
    # without the bar, the LQR formation shrinks by ~0.16 m halfway (Fig. 4) while the relaxed one keeps its shape
    assert table["free"]["lqr"]["max_formation_error"]["worst"] > 0.10
    assert table["free"]["relaxed"]["max_formation_error"]["worst"] < 0.01
    assert summary["lqr_over_relaxed"]["free"]["max_formation_error"] > 10.0


def test_headline_metrics_match_the_golden_values(short_experiment):
    """Each value within its tolerance (``golden.TOLERANCE``: a fraction of the value by gain, from the changes
    measured between CPUs), and the check can fail: the value moved by 3x its tolerance is refused. Regenerate:
    ``python tests/golden/regenerate.py``."""
    _, summary = short_experiment
    stored = json.loads(golden.GOLDEN.read_text())
    measured = golden.extract_headline(summary)
    assert set(measured) == set(stored["values"])
    tolerance = golden.headline_tolerances(stored["values"])
    for key, want in stored["values"].items():
        assert measured[key] == pytest.approx(want, rel=0.0, abs=tolerance[key]), (key, stored["versions"])
        assert measured[key] != pytest.approx(want + 3.0 * tolerance[key], rel=0.0, abs=tolerance[key]), key
    assert stored["versions"]["mujoco"].split(".")[:2] == mujoco.__version__.split(".")[:2]


def test_cached_design_is_reused_only_for_the_same_configuration(short_experiment, monkeypatch):
    out, _ = short_experiment
    config = preset("fast")

    def refuse(*_):
        raise AssertionError("the cached design should have been reused")

    monkeypatch.setattr("experiments.design.run_design", refuse)
    design, meta = paper.obtain_design(config, out, log=lambda _: None)
    assert meta["config_hash"] == hash_config(config)
    assert design.gains["relaxed"].shape == (12, 18) and design.config_hash == meta["config_hash"]
    other = preset("paper")
    assert hash_config(other) != hash_config(config)
    with pytest.raises(AssertionError, match="should have been reused"):
        paper.obtain_design(other, out, log=lambda _: None)


def test_a_failed_run_is_reported_and_the_others_kept():
    runs = [paper.RunSpec("bar", "relaxed", 0, 1.0), paper.RunSpec("bar", "lqr", 0, 1.0)]
    ok = {"name": "bar_relaxed_ic0", "stop_reason": "duration", "peak_axial_force": 1.0, "rms_axial_force": 0.5,
          "max_formation_error": 0.001, "final_goal_error": [0.1, 0.2], "time_to_goal": None, "clip_count": 0,
          "linear_deviation": 0.002, "peak_axial_force_after_5s": None}
    results = {"bar_relaxed_ic0": ok, "bar_lqr_ic0": {"name": "bar_lqr_ic0", "error": "SimulationError: boom"}}
    runs.append(paper.RunSpec("bar", "relaxed", 1, 1.0))
    results["bar_relaxed_ic1"] = {**ok, "name": "bar_relaxed_ic1", "failed": True, "stop_reason": "joint_limit"}
    meta = {"cost_final": 1.0, "baseline_cost": 2.0, "iterations": 3, "stop_reason": "gradient_norm"}
    summary = paper.summarise(runs, results, meta, "fast", 1.0)
    assert summary["table"]["bar"]["lqr"]["failed"] == ["bar_lqr_ic0"]
    assert summary["table"]["bar"]["relaxed"]["final_goal_error"]["worst"] == 0.2
    assert summary["table"]["bar"]["relaxed"]["time_to_goal"]["worst"] == np.inf
    text = paper.format_summary_md(summary)
    assert "bar_lqr_ic0: SimulationError: boom" in text and "not reached" in text
    assert summary["table"]["bar"]["relaxed"]["abnormal_stop"] == ["bar_relaxed_ic1 (joint_limit)"]
    assert "- bar_relaxed_ic1 (joint_limit)" in text


def test_bad_arguments_are_refused(capsys):
    assert paper.main(["--preset", "nope"]) == 2
    assert "unknown preset 'nope'" in capsys.readouterr().err
    assert paper.main(["--scenes", "moon"]) == 2
    assert "unknown scene/gain ['moon']; scenes: free, bar" in capsys.readouterr().err


# --- issue 14: the paper's batch on the runner (resume, Ctrl-C, manifest, argument checks before the design) -----
SMALL = ["--preset", "fast", "--scenes", "free", "--gains", "lqr", "--max-duration", "1", "--jobs", "1"]


def test_bad_ics_and_durations_are_refused_before_the_design(tmp_path, monkeypatch, capsys):
    def refuse(*_):
        raise AssertionError("the design ran before the arguments were checked")

    monkeypatch.setattr("experiments.design.run_design", refuse)
    assert paper.main([*SMALL, "--ics", "9", "--out", str(tmp_path / "a")]) == 2
    assert "--ics [9] out of range: the scenario has 5 initial conditions, 0..4" in capsys.readouterr().err
    assert paper.main(["--preset", "fast", "--max-duration", "0", "--out", str(tmp_path / "b")]) == 2
    assert "--max-duration must be a finite number of seconds > 0; received 0.0" in capsys.readouterr().err
    assert paper.main([*SMALL, "--jobs", "0", "--out", str(tmp_path / "c")]) == 2
    (tmp_path / "file").write_text("x")
    assert paper.main([*SMALL, "--out", str(tmp_path / "file")]) == 2
    assert "is a file" in capsys.readouterr().err


def test_repeated_ics_are_merged_resumed_and_stale_outputs_marked(tmp_path, capsys):
    out = tmp_path / "p"
    assert paper.main([*SMALL, "--ics", "0", "0", "1", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["table"]["free"]["lqr"]["runs"] == 2 and sorted(summary["runs"]) == ["free_lqr_ic0", "free_lqr_ic1"]
    assert "repeated values merged" in capsys.readouterr().err
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["complete"] and manifest["runs"] == ["free_lqr_ic0", "free_lqr_ic1"] and manifest["stale"] == []
    assert {"summary.json", "summary.md", "free_lqr_ic0.rrd", "fig4_paths_free.png"} <= set(manifest["files"])
    # a smaller call into the same folder: the finished run is reused, the other is marked stale
    assert paper.main([*SMALL, "--ics", "0", "--out", str(out)]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["skipped"] == ["free_lqr_ic0"] and manifest["runs"] == ["free_lqr_ic0"]
    assert manifest["stale"] == ["free_lqr_ic1.rrd", "runs/free_lqr_ic1"]
    assert list(json.loads((out / "summary.json").read_text())["runs"]) == ["free_lqr_ic0"]


def test_sigint_stops_the_paper_keeps_finished_runs_and_the_next_call_resumes(tmp_path):
    import sys

    out = tmp_path / "p"
    # five LQR runs of 30 s (~1–2 s of wall time each) on one process
    args = ["--preset", "fast", "--scenes", "free", "--gains", "lqr", "--max-duration", "30", "--jobs", "1",
            "--out", str(out)]
    code, err, elapsed, finished = interrupt_after_first_run(
        [sys.executable, "-m", "experiments.cli", "paper", *args], out)
    assert code == 130, err
    assert elapsed < 5.0
    assert 1 <= len(finished) < 5 and not list(out.rglob("*.tmp*")), finished
    assert not (out / "summary.json").exists()
    assert json.loads((out / "manifest.json").read_text())["complete"] is False
    assert paper.main(args) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["skipped"] == finished and len(manifest["runs"]) == 5


def _flip_a_bit(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x04
    path.write_bytes(bytes(data))


def test_a_bit_flipped_run_file_is_redone_and_one_read_anyway_is_named(tmp_path, capsys):
    """Issue 26: a same-size bit-flipped ``runs/*/run.npz``, then ``coopsim paper`` again — before: exit 1 with a
    ``zipfile.BadZipFile: Bad CRC-32`` traceback naming no file, on every rerun."""
    out = tmp_path / "p"
    args = [*SMALL, "--ics", "0", "--out", str(out)]
    assert paper.main(args) == 0
    npz = out / "runs" / "free_lqr_ic0" / "run.npz"
    _flip_a_bit(npz)
    capsys.readouterr()
    assert paper.main(args) == 0  # its checksum does not match: the run is redone, once said
    err = capsys.readouterr().err
    assert err.count("runs/free_lqr_ic0: run.npz does not match its checksum; running it again") == 1, err
    assert json.loads((out / "manifest.json").read_text())["skipped"] == []
    # a folder of an older coopsim (a manifest without checksums) lets the damage through: the reader names it
    _flip_a_bit(npz)
    manifest_path = npz.parent / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    manifest_path.write_text(json.dumps({k: v for k, v in manifest.items() if k != "sha256"}))
    assert paper.main(args) == 2
    err = capsys.readouterr().err
    assert f"coopsim paper: {npz} cannot be read (BadZipFile: " in err and "the next call runs it again" in err
    assert paper.main(args) == 0  # and the next call does
    assert json.loads((out / "manifest.json").read_text())["skipped"] == []
