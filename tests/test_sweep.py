"""``coopsim sweep`` end to end (6 runs of 2 s on the local pool and on a Dask LocalCluster: the same rows but for
wall times), resume (complete runs skipped, a corrupted one redone), Ctrl-C to the process (finished runs kept, no
temporary files, the next call finishes), and the sweep file's errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import matplotlib.image as mimage
import numpy as np
import pytest
from helpers import interrupt_after_first_run
from test_figures import _axes_pixels, _count_colour, _legend_entries
from test_paper import figure_of, saving_figures

from controller.registry import BUILT_IN
from coopsim.errors import ConfigError
from coopsim.scenario import list_scenario_fields
from experiments import sweep, sweep_report
from experiments.sweep_report import format_sweep_md

SIX_RUNS = """
scenario = "paper_free"
preset = "fast"
gains = ["relaxed", "lqr"]
ics = [0]
duration = 2.0

[[axes]]
path = "design.q_bar"
values = [100.0, 1000.0, 10000.0]
"""
WALL = {"wall_time", "real_time_factor"}


def _strip(rows):
    return [{k: v for k, v in r.items() if k not in WALL} for r in rows]


@pytest.fixture(scope="module")
def _six_runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("sweep")
    (base / "six.toml").write_text(SIX_RUNS)
    cache = base / "designs"
    pool = base / "pool"
    with saving_figures() as saved:
        assert sweep.main([str(base / "six.toml"), "--out", str(pool), "--design-cache", str(cache),
                           "--jobs", "2"]) == 0
    return base, cache, pool, saved


@pytest.fixture(scope="module")
def six_runs(_six_runs):
    return _six_runs[:3]


def test_six_runs_on_the_pool_and_on_dask_give_the_same_rows(_six_runs):
    base, cache, pool, saved = _six_runs
    dask = base / "dask"
    assert sweep.main([str(base / "six.toml"), "--out", str(dask), "--design-cache", str(cache), "--jobs", "2",
                       "--dask-local"]) == 0
    rows_pool, rows_dask = sweep.read_results(pool / "results.parquet"), sweep.read_results(dask / "results.parquet")
    assert len(rows_pool) == 6 and {r["status"] for r in rows_pool} == {"ok"}
    assert {r["controller"] for r in rows_pool} == {"relaxed", "lqr"} and {r["scenario"] for r in rows_pool} == \
        {"paper_free"} and not {"gain", "scene"} & {k for r in rows_pool for k in r}
    for a, b in zip(_strip(rows_pool), _strip(rows_dask), strict=True):
        assert a == b, {k: (a.get(k), b.get(k)) for k in set(a) | set(b) if a.get(k) != b.get(k)}
    # a q̄ sweep designs once per value; the LQR baseline does not depend on q̄, the relaxed gain does
    assert len(list(cache.glob("*/design.npz"))) == 3
    by = {(r["controller"], r["axis:design.q_bar"]): r for r in rows_pool}
    assert by[("lqr", 100.0)]["max_formation_error"] == by[("lqr", 10000.0)]["max_formation_error"]
    assert by[("relaxed", 100.0)]["max_formation_error"] != by[("relaxed", 10000.0)]["max_formation_error"]
    text = (pool / "summary.md").read_text()
    assert "| controller | design.q_bar | runs | ok % |" in text and "| relaxed | 10000.0 | 1 | 100 |" in text
    _check_axis_figure(pool / "axis_design_q_bar.png", saved, rows_pool)
    assert not list(pool.rglob("run.rrd")), "sweeps write no recordings by default"
    assert not list(pool.rglob("*.tmp*"))


def _check_axis_figure(path: Path, saved, rows: list[dict]) -> None:
    """The q̄ figure draws the results: in each metric's panel one line per gain through that gain's rows (x: q̄,
    y: the metric in the panel's unit), visible in the panel's pixels; the legend names each gain once (before: the
    PNG's magic bytes only, which an empty plot has too)."""
    fig, dpi, _ = figure_of(path, saved)
    image = mimage.imread(path)
    gains = list(dict.fromkeys(r["controller"] for r in rows))
    assert sorted(_legend_entries(fig)) == sorted(gains)
    metrics = sweep_report.list_figure_metrics(rows)
    for ax, key in zip(fig.axes, metrics, strict=False):
        scale = sweep_report.HEADLINE[key][2]
        series = {gain: sorted((r["axis:design.q_bar"], r[key] * scale) for r in rows
                               if r["controller"] == gain and r.get(key) is not None) for gain in gains}
        lines = {line.get_label(): line for line in ax.get_lines()}
        assert sorted(lines) == sorted(g for g, points in series.items() if points), key
        pixels = _axes_pixels(image, fig, ax, dpi)
        for gain, line in lines.items():
            np.testing.assert_allclose(np.column_stack(line.get_data()), series[gain], err_msg=f"{key}: {gain}")
            assert _count_colour(pixels, line.get_color()) > 20, (key, gain)
    assert any(ax.get_lines() for ax in fig.axes), "no panel drew a line"


def test_resume_skips_complete_runs_and_redoes_a_corrupted_one(six_runs, capsys):
    base, cache, pool = six_runs
    args = [str(base / "six.toml"), "--out", str(pool), "--design-cache", str(cache), "--jobs", "1"]
    before = sweep.read_results(pool / "results.parquet")
    capsys.readouterr()
    assert sweep.main(args) == 0
    assert "6 runs: 6 already complete (skipped), 0 to run" in capsys.readouterr().err
    runs = sorted((pool / "runs").iterdir())
    npz = runs[0] / "run.npz"
    npz.write_bytes(npz.read_bytes()[: npz.stat().st_size // 2])  # truncated
    (runs[1] / "summary.json").unlink()  # missing
    assert sweep.main(args) == 0
    assert "6 runs: 4 already complete (skipped), 2 to run" in capsys.readouterr().err
    assert _strip(sweep.read_results(pool / "results.parquet")) == _strip(before)
    assert np.load(npz)["t"].size > 0


def test_sigint_keeps_finished_runs_and_the_next_call_finishes(tmp_path, six_runs):
    _, cache, _ = six_runs
    toml = tmp_path / "five.toml"
    # five LQR runs of 30 s (~1–2 s of wall time each) on one process: the signal comes while runs are left
    toml.write_text('scenario = "paper_free"\npreset = "fast"\ngains = ["lqr"]\nics = [0, 1, 2, 3, 4]\n'
                    'duration = 30.0\n')
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "experiments.cli", "sweep", str(toml), "--out", str(out), "--design-cache",
           str(cache), "--jobs", "1"]
    code, err, elapsed, finished = interrupt_after_first_run(cmd, out, timeout=120)
    assert code == 130, err
    assert elapsed < 5.0
    assert 1 <= len(finished) < 5, finished
    assert not list(out.rglob("*.tmp*")) and not [p for p in (out / "runs").iterdir() if p.name.startswith(".")]
    assert "interrupted" in err
    done = subprocess.run(cmd, stderr=subprocess.PIPE, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f"5 runs: {len(finished)} already complete (skipped), {5 - len(finished)} to run" in done.stderr
    assert len(sweep.read_results(out / "results.parquet")) == 5


def test_an_unknown_axis_path_lists_the_valid_fields():
    with pytest.raises(ConfigError, match=r"unknown scenario field 'object.mas'; valid fields: .*object\.mass") as e:
        sweep.build_sweep({"axes": [{"path": "object.mas", "values": [1.0]}]})
    assert all(f in str(e.value) for f in list_scenario_fields())
    with pytest.raises(ConfigError, match="overrides.imperfections.sensor_noise: unknown scenario field"):
        sweep.build_sweep({"overrides": {"imperfections.sensor_noise": 0.1}})


def test_an_axis_with_grid_values_and_a_distribution_is_refused():
    with pytest.raises(ConfigError, match="either grid values or a distribution, not both"):
        sweep.build_sweep({"axes": [{"path": "object.mass", "values": [1.0, 2.0], "distribution": "uniform",
                                     "low": 1.0, "high": 2.0}], "random": {"samples": 3}})
    with pytest.raises(ConfigError, match="a normal distribution takes mean and std; received high, low"):
        sweep.build_sweep({"axes": [{"path": "object.mass", "distribution": "normal", "low": 1, "high": 2}],
                           "random": {"samples": 3}})
    with pytest.raises(ConfigError, match="random axes need samples >= 1"):
        sweep.build_sweep({"axes": [{"path": "object.mass", "distribution": "uniform", "low": 1, "high": 2}]})


def test_random_samples_are_seeded_and_inside_their_distribution():
    raw = {"axes": [{"path": "object.mass", "distribution": "uniform", "low": 1.5, "high": 2.5},
                    {"path": "design.q_bar", "distribution": "log-uniform", "low": 10.0, "high": 1e5},
                    {"path": "run.platform_gain", "distribution": "normal", "mean": 8.0, "std": 0.5},
                    {"path": "impedance.rot_stiffness", "values": [300.0, 400.0]}],
           "random": {"samples": 400, "seed": 3}}
    points = sweep.plan_points(sweep.build_sweep(raw))
    assert len(points) == 800 and points == sweep.plan_points(sweep.build_sweep(raw))
    assert points != sweep.plan_points(sweep.build_sweep({**raw, "random": {"samples": 400, "seed": 4}}))
    mass = np.array([p["object.mass"] for p in points])
    qbar = np.log10([p["design.q_bar"] for p in points])
    gain = np.array([p["run.platform_gain"] for p in points])
    assert mass.min() >= 1.5 and mass.max() < 2.5 and qbar.min() >= 1 and qbar.max() < 5
    assert abs(np.median(qbar) - 3.0) < 0.3 and abs(gain.mean() - 8.0) < 0.1 and abs(gain.std() - 0.5) < 0.1
    # the grid axis crosses every sample
    assert [p["impedance.rot_stiffness"] for p in points[:2]] == [300.0, 300.0]


def test_summary_escapes_pipes_in_labels():
    spec = sweep.build_sweep({"name": "a|b", "axes": [{"path": "design.q_bar", "values": [1.0]}]})
    row = {"name": "r", "scenario": "paper_bar", "controller": "relaxed", "status": "ok", "axis:design.q_bar": 1.0,
           "has_object": True, "peak_axial_force": 1.0, "time_to_goal": None}
    failed = {**row, "name": "r|2", "status": "failed", "error": "ValueError: x | y"}
    text = format_sweep_md(spec, [row, failed], 1.0, 0)
    assert "`a\\|b`" in text and "- r|2: failed — ValueError: x \\| y" in text
    table = [line for line in text.splitlines() if line.startswith("| relaxed")]
    assert table and all(line.count("|") - line.count("\\|") == 10 for line in table)


def test_an_old_results_table_reads_with_todays_columns(tmp_path):
    """A results.parquet written before 2026-12-24 names the controller column ``gain``: read as ``controller``, in
    its place; a bench table's own ``scene`` column (free | the object's kind) stays beside ``scenario``."""
    from experiments.sweep_report import write_results_parquet

    old = [{"name": "r", "scenario": "paper_bar", "point": 0, "gain": "lqr", "ic": 0, "status": "ok",
            "peak_axial_force": 1.5},
           {"name": "s", "scenario": "paper_bar", "point": 0, "gain": "relaxed", "ic": 0, "status": "ok",
            "peak_axial_force": None, "block": "ideal", "bench_scenario": "paper_bar", "scene": "free"}]
    write_results_parquet(tmp_path / "results.parquet", old)
    rows = sweep.read_results(tmp_path / "results.parquet")
    assert [r["controller"] for r in rows] == ["lqr", "relaxed"] and not any("gain" in r for r in rows)
    assert list(rows[0])[:5] == ["name", "scenario", "point", "controller", "ic"]
    assert [r["scene"] for r in rows] == [None, "free"] and rows[0]["peak_axial_force"] == 1.5


def test_shipped_sweep_files_are_valid():
    root = Path(__file__).parents[1] / "sweeps"
    qbar = sweep.read_sweep(root / "qbar.toml")
    values = next(a.values for a in qbar.axes if a.path == "design.q_bar")
    assert max(values) / min(values) >= 1e4 and min(values) < 1000 < max(values)
    # q̄ weighs the relaxed design: the sweep sets it against at least one other built-in controller
    assert "relaxed" in qbar.gains and len(qbar.gains) > 1 and set(qbar.gains) <= set(BUILT_IN)
    robust = sweep.read_sweep(root / "robustness.toml")
    n = len(sweep.plan_points(robust)) * len(robust.gains) * len(robust.ics) * len(robust.seeds or (0,))
    assert n >= 200 and len(robust.gains) > 1 and set(robust.gains) <= set(BUILT_IN)


def test_an_unreachable_scheduler_is_a_clear_error(six_runs, capsys):
    base, cache, pool = six_runs
    (base / "one.toml").write_text('scenario = "paper_free"\npreset = "fast"\ngains = ["lqr"]\nduration = 0.5\n')
    code = sweep.main([str(base / "one.toml"), "--out", str(base / "unreachable"), "--design-cache", str(cache),
                       "--scheduler", "tcp://127.0.0.1:9"])
    assert code == 2
    assert "--scheduler tcp://127.0.0.1:9: cannot reach a Dask scheduler there" in capsys.readouterr().err


def test_a_run_stopped_mid_way_keeps_its_rows_and_is_run_again(tmp_path, six_runs):
    """SIGINT while a long run is going: the batch stops (130), the run's folder keeps its rows so far in
    run.partial/ (read back by the loader, marked partial), the log says so, and the next call runs it again."""
    import signal
    import time

    from sim.record.files import load_run_folder
    from sim.record.stream import read_stream

    _, cache, _ = six_runs
    toml = tmp_path / "long.toml"
    toml.write_text('scenario = "paper_free"\npreset = "fast"\ngains = ["lqr"]\nics = [0]\nduration = 200.0\n')
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "experiments.cli", "sweep", str(toml), "--out", str(out), "--design-cache",
           str(cache), "--jobs", "1"]
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while True:
        assert proc.poll() is None and time.monotonic() < deadline, "no rows streamed"
        partial = list(out.glob("runs/*/run.partial"))
        try:
            if partial and len(read_stream(partial[0]).rows["k"]) >= 200:  # 2 s simulated on disk
                break
        except ConfigError:  # its stream.json not there yet
            pass
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == 130, err
    assert "0 of 1 runs complete and kept" in err and "1 stopped mid-way keeps its rows so far in " \
        "runs/<name>/run.partial/" in err
    kept = load_run_folder(partial[0].parent)
    assert kept.partial and kept.summary["stop_reason"] == "killed" and kept.record.t[-1] >= 1.99  # row 199+
    toml.write_text(toml.read_text().replace("duration = 200.0", "duration = 0.5"))  # the next call: run again
    done = subprocess.run(cmd, stderr=subprocess.PIPE, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert not (partial[0]).exists() and len(sweep.read_results(out / "results.parquet")) == 1
