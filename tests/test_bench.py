"""coopsim bench: a two-run plan end to end, the leaderboard's columns, resuming, the plan's rules, bad input, run
folder names of file controllers."""

import dataclasses
import json
import os

import numpy as np
import pytest

from coopsim.scenario import load_scenario
from experiments import bench
from experiments.arguments import name_controller_folders
from experiments.design import design_cache_dir
from experiments.sweep import read_results, read_sweep

COLUMNS = ["scenario", "controller", "RMS F sensors", "RMS F truth", "peak F sensors", "peak F truth",
           "form. err. free [mm]", "t goal [s]", "effort [N²m²s]", "τ/limit", "ok", "MC ok %", "MC goal %", "µs/step"]


def _leaderboard_rows(text: str) -> list[dict]:
    """The main table of leaderboard.md as dicts (header → cell)."""
    lines = [ln for ln in text.splitlines() if ln.startswith("| scenario |")]
    assert len(lines) == 1, text
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    body = text.splitlines()[text.splitlines().index(lines[0]) + 2:]
    rows = []
    for ln in body:
        if not ln.startswith("|"):
            break
        rows.append(dict(zip(header, [c.strip() for c in ln.strip("|").split("|")], strict=True)))
    return rows


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """relaxed on paper_bar, IC 0, with and without the bar, 1.5 s each, no Monte Carlo."""
    base = tmp_path_factory.mktemp("bench")
    args = ["--scenarios", "paper_bar", "--controllers", "relaxed", "--ics", "0", "--samples", "0",
            "--max-duration", "1.5", "--network", "none", "--out", str(base / "out"), "--jobs", "1"]
    assert bench.main(args) == 0
    return base / "out", args


def test_two_runs_end_to_end_give_one_row_each_and_physical_numbers(two_runs):
    out, _ = two_runs
    rows = read_results(out / "results.parquet")
    assert sorted(r["name"] for r in rows) == ["ideal_paper_bar_bar_relaxed_ic0_s0", "ideal_paper_bar_free_relaxed_ic0_s0"]
    by_scene = {r["scene"]: r for r in rows}
    assert {r["block"] for r in rows} == {"ideal"} and {r["bench_scenario"] for r in rows} == {"paper_bar"}
    bar, free = by_scene["bar"], by_scene["free"]
    assert bar["status"] == free["status"] == "ok"
    assert bar["sim_time"] == pytest.approx(1.5, abs=0.002) and bar["duration"] == 1.5
    # the relaxed design barely squeezes the bar: ~0.2 N RMS, ~1 N peak in its first seconds (docs/sweeps.md)
    assert 0.01 < bar["rms_axial_force"] < 2.0 and bar["rms_axial_force"] <= bar["peak_axial_force"] < 5.0
    assert bar["rms_axial_force_edge_1_2"] == pytest.approx(bar["rms_axial_force"], rel=1e-12)  # one edge
    assert bar["rms_axial_force_true"] == pytest.approx(bar["rms_axial_force"], rel=0.5)
    assert free["rms_axial_force"] is None and free["rms_axial_force_true"] is None
    assert 0.0 < free["max_formation_error"] < 0.01  # [m]
    assert bar["effort"] > 0 and 0 < bar["peak_torque_ratio_max"] < 1
    assert bar["controller_us_per_step"] is None  # a linear gain is compiled into the impedance map


def test_the_leaderboard_has_its_columns_and_the_runs_numbers(two_runs):
    out, _ = two_runs
    text = (out / "leaderboard.md").read_text()
    table = _leaderboard_rows(text)
    assert list(table[0]) == COLUMNS
    assert [(r["scenario"], r["controller"]) for r in table] == [("paper_bar", "relaxed")]
    row, = table
    runs = {r["scene"]: r for r in read_results(out / "results.parquet")}
    assert float(row["RMS F sensors"]) == pytest.approx(runs["bar"]["rms_axial_force"], rel=2e-3)
    assert float(row["form. err. free [mm]"]) == pytest.approx(1000 * runs["free"]["max_formation_error"], rel=2e-3)
    assert row["t goal [s]"] == "> 1.5" and row["ok"] == "2/2" and row["µs/step"] == "compiled"
    assert row["MC ok %"] == "–"  # no Monte Carlo in this plan
    assert (out / "leaderboard.png").stat().st_size > 10_000
    assert json.loads((out / "bench.json").read_text())["runs"] == 2


def test_a_second_call_skips_the_finished_runs_and_redoes_a_broken_one(two_runs, capsys):
    out, args = two_runs
    before = {r["name"]: r["rms_axial_force"] for r in read_results(out / "results.parquet")}
    capsys.readouterr()
    assert bench.main(args) == 0
    assert "2 runs: 2 already complete (skipped), 0 to run" in capsys.readouterr().err
    (out / "runs" / "ideal_paper_bar_bar_relaxed_ic0_s0" / "summary.json").unlink()
    assert bench.main(args) == 0
    assert "2 runs: 1 already complete (skipped), 1 to run" in capsys.readouterr().err
    after = {r["name"]: r["rms_axial_force"] for r in read_results(out / "results.parquet")}
    assert after == before  # the redone run is the same run (seeded, deterministic)


def test_the_plan_crosses_scenes_controllers_ics_and_seeded_monte_carlo_samples(tmp_path):
    mc = dataclasses.replace(read_sweep(bench.MC_FILE), samples=3)
    designs = bench._Designs(None, design_cache_dir(), lambda _m: None)
    scenario = load_scenario("paper_bar")
    plans = [bench.plan_bench([scenario], ["relaxed", "lqr", "decentralised", "rigid"], [0, 2], mc, tmp_path,
                              designs, None, lambda _m: None) for _ in range(2)]
    plan = plans[0]
    ideal = [p for p, label in zip(plan.runs, plan.labels, strict=True) if label[0] == "ideal"]
    mc_runs = [p for p, label in zip(plan.runs, plan.labels, strict=True) if label[0] == "mc"]
    assert len(ideal) == 2 * 3 * 2 and len(mc_runs) == 3 * 3  # decentralised skipped: no structure
    assert any("decentralised skipped" in s for s in plan.skipped)
    assert {p.task.scenario.name for p in ideal} == {"paper_bar", "paper_free"}
    # the paper's rule: 1.25 × the linear model's time to the goal + 10 s; the LQR's bound for the others
    bounds = {p.task.gain: p.task.duration for p in ideal}
    assert 30 < bounds["relaxed"] < 60 and 150 < bounds["lqr"] < 220 and bounds["rigid"] == bounds["lqr"]
    # the Monte Carlo: robustness.toml's overrides and seeded draws, the same twice, within their ranges
    draws = [[dict(p.task.overrides) for p in pl.runs if p.task.name.startswith("mc_")] for pl in plans]
    assert draws[0] == draws[1]
    noise = np.array([d["imperfections.sensor.noise_force"] for d in draws[0]])
    assert np.all((noise >= 0) & (noise <= 1)) and len(set(noise)) == 3
    assert all(d["imperfections.random_pushes.count"] == 1 for d in draws[0])


def test_the_controllers_that_read_limits_are_told_each_samples_base_limit(tmp_path):
    """In the Monte Carlo a governed gain and ``mpc`` (its registry entry reads_limits) are told the sample's true
    base velocity limit and the bench's acceleration; a plain gain is told nothing; in the ideal block the told
    velocity is the realistic base's, 0.8 m/s."""
    mc = dataclasses.replace(read_sweep(bench.MC_FILE), samples=2)
    designs = bench._Designs(None, design_cache_dir(), lambda _m: None)
    plan = bench.plan_bench([load_scenario("paper_bar")], ["relaxed", "relaxed+governor", "mpc"], [0], mc, tmp_path,
                            designs, None, lambda _m: None)
    for p, label, controller in zip(plan.runs, plan.labels, plan.controller_labels, strict=True):
        told = dict(p.task.overrides)
        if controller == "relaxed":
            assert not any(k.startswith("limits.") for k in told)
            continue
        assert told.get("limits.governor", False) == (controller == "relaxed+governor")
        true = told.get("imperfections.platform.max_velocity", bench.GOVERNED_IDEAL_LIMITS)
        # exact: the plan copies the sample's drawn values into the told limit
        np.testing.assert_array_equal(told["limits.base_velocity"], np.broadcast_to(true, 3))
        assert told["limits.base_acceleration"] == list(bench.GOVERNED_ACCELERATION)
        assert (label[0] == "mc") == ("imperfections.platform.max_velocity" in told)


@pytest.mark.parametrize(("flag", "name"), [("--controllers", "no_such_controller"),
                                            ("--scenarios", "no_such_scenario")])
def test_an_unknown_controller_or_scenario_exits_2_naming_it(tmp_path, capsys, flag, name):
    code = bench.main([flag, name, "--samples", "0", "--out", str(tmp_path / "out"), "--dry-run"])
    assert code == 2
    err = capsys.readouterr().err
    assert name in err and ("built-in controllers" in err or "built-in scenarios" in err)
    assert not (tmp_path / "out" / "results.parquet").exists()


def test_a_file_controller_gets_a_folder_name_without_its_path(tmp_path):
    """Issue 26: ``--controllers examples/my_controller.py:CentroidPD`` put the path into the run folder's name
    (``runs/ideal_paper_bar_bar_examples/my_controller.py:CentroidPD_ic0_s0/``); the table keeps the full name."""
    target = "examples/my_controller.py:CentroidPD"
    designs = bench._Designs(None, design_cache_dir(), lambda _m: None)
    plan = bench.plan_bench([load_scenario("paper_bar")], ["relaxed", target], [0], None, tmp_path, designs, 1.0,
                            lambda _m: None)
    folders = {p.task.gain: p.task.folder for p in plan.runs if p.task.scenario.name == "paper_bar"}
    assert folders[target] == str(tmp_path / "runs" / "ideal_paper_bar_bar_my_controller-CentroidPD_ic0_s0")
    assert folders["relaxed"] == str(tmp_path / "runs" / "ideal_paper_bar_bar_relaxed_ic0_s0")  # as before
    assert all(os.path.dirname(p.task.folder) == str(tmp_path / "runs") for p in plan.runs)
    assert len({p.task.name for p in plan.runs}) == len(plan.runs) == 4
    assert {p.task.gain for p in plan.runs} == {"relaxed", target}  # what the leaderboard shows


def test_controller_folder_names_are_slugs_unique_and_stable():
    names = name_controller_folders(["relaxed", "lqr_force", "examples/my_controller.py:CentroidPD",
                                     "my_pkg.controllers:Mine", "a/x.py:C", "b/x.py:C"])
    assert names["relaxed"] == "relaxed" and names["lqr_force"] == "lqr_force"
    assert names["examples/my_controller.py:CentroidPD"] == "my_controller-CentroidPD"
    assert names["my_pkg.controllers:Mine"] == "my_pkg.controllers-Mine"
    assert names["a/x.py:C"].startswith("x-C-") and names["b/x.py:C"].startswith("x-C-")  # same slug: a hash each
    assert len(set(names.values())) == len(names) and not any("/" in n or ":" in n for n in names.values())
    assert name_controller_folders(["a/x.py:C", "b/x.py:C"]) == {k: names[k] for k in ("a/x.py:C", "b/x.py:C")}
    assert name_controller_folders(["/abs/examples/my_controller.py:CentroidPD"]) == {
        "/abs/examples/my_controller.py:CentroidPD": "my_controller-CentroidPD"}


def test_the_separate_bases_block_runs_the_axes_one_at_a_time_through_the_reference(tmp_path):
    """sweeps/challenge.toml's grid (4 × 4 × 3 values) as its three lines through the reference: 1 + 3 + 3 + 2 points
    (quick: 1 + 3, each axis's last value); a Monte Carlo file (random axes) is refused as --network, exit 2."""
    spec = read_sweep(bench.NETWORK_FILE)
    points = bench.list_axis_points(spec)
    ends = bench.list_axis_points(spec, ends_only=True)
    reference = points[0]
    assert len(points) == 9 and len(ends) == 4 and ends[0] == reference
    assert all(v == 0.0 for v in reference.values())  # exact: the file's literal zeros, read back
    for point in points[1:]:  # exactly one axis away from the reference
        assert sum(point[k] != reference[k] for k in reference) == 1
    assert {tuple(sorted(p.items())) for p in ends} <= {tuple(sorted(p.items())) for p in points}
    assert bench.main(["--network", "robustness", "--samples", "0", "--out", str(tmp_path / "x"), "--dry-run"]) == 2


def test_the_quick_bench_runs_the_separate_bases_block_and_tables_it(tmp_path):
    out = tmp_path / "out"
    args = ["--quick", "--scenarios", "paper_bar", "--controllers", "relaxed", "rigid", "--ics", "0", "--samples",
            "0", "--max-duration", "0.5", "--out", str(out), "--jobs", "1"]
    assert bench.main(args) == 0
    import pandas as pd

    table = pd.read_parquet(out / "results.parquet")
    net = table[table["block"] == "net"]
    assert len(net) == 4 * 2 and set(net["bench_scenario"]) == {"two_base_bar"}
    assert set(net["network_loss_share"].dropna()) and (net["status"] == "ok").all()
    text = (out / "leaderboard.md").read_text()
    section = text[text.index("## Separate bases over the network"):]
    rows = [ln for ln in section.splitlines() if ln.startswith("| two_base_bar |")]
    assert len(rows) == 2 and all(ln.count("×") == 3 for ln in rows), rows
