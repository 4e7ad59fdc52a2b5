"""``coopsim simulate``: files and summary of a short run, the .rrd read back with rerun's reader against run.npz,
exit codes and messages for bad input and for an abnormal stop."""

import json

import numpy as np
import pytest

from controller.config import preset
from controller.io import save_design
from controller.pipeline import run_design
from experiments.simulate import main
from sim.record import load_run_npz, read_rrd_scalars

SUMMARY_KEYS = {
    "real_time_factor", "peak_axial_force", "rms_axial_force", "peak_axial_force_true", "max_formation_error",
    "final_goal_error", "time_to_goal", "clip_count", "stop_reason", "sim_time", "wall_time", "failed",
}


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("design") / "design.npz"
    save_design(path, run_design(preset("fast")).to_design())
    return path


def test_run_writes_files_and_summary(design_file, tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["--design", str(design_file), "--gain", "lqr", "--scene", "bar", "--duration", "1.0",
               "--out", str(out)])
    assert rc == 0
    assert sorted(p.name for p in out.iterdir()) == ["run.npz", "run.rrd", "summary.json"]
    summary = json.loads((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary)
    assert summary["stop_reason"] == "duration" and summary["sim_time"] == pytest.approx(1.0)
    record = load_run_npz(out / "run.npz")
    assert record.xi.shape == (101, 2, 3) and record.tau.shape == (101, 2, 7)
    # the internal-force series read back from the .rrd with rerun's own reader equals run.npz's
    t, f = read_rrd_scalars(out / "run.rrd", "plots/f_axial/edge_0")
    np.testing.assert_allclose(t, record.t, atol=1e-9)
    np.testing.assert_allclose(f, record.f_axial[:, 0], rtol=0, atol=0)
    _, f_true = read_rrd_scalars(out / "run.rrd", "plots/f_axial_true/edge_0")
    np.testing.assert_allclose(f_true, record.f_axial_true[:, 0], rtol=0, atol=0)
    assert "duration after 1.00 s" in capsys.readouterr().out


def test_abnormal_stop_writes_files_and_exits_3(design_file, tmp_path, capsys):
    out = tmp_path / "stopped"
    rc = main(["--design", str(design_file), "--duration", "2", "--max-tracking-error", "0.002", "--out", str(out),
               "--quiet"])
    assert rc == 3
    assert "stopped abnormally (tracking_error)" in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failed"] and summary["stop_reason"] == "tracking_error"
    assert len(load_run_npz(out / "run.npz").t) > 0


def _write_npz(path, **arrays):
    np.savez(path, **arrays)
    return path


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--gain", "optimal"], "unknown gain 'optimal': this design holds relaxed, lqr"),
        (["--scenario", "plate"], "unknown scenario 'plate'; built-in scenarios: paper_bar"),
        (["--scenario", "paper_bar", "--scene", "bar"], "give one of them"),
        (["--ic", "5"], "initial condition 5 out of range; the design has 5 (0..4)"),
        (["--ic", "-1"], "ic must be a row index >= 0"),
    ],
)
def test_bad_arguments(design_file, args, message, capsys):
    assert main(["--design", str(design_file), "--quiet", *args]) == 2
    assert message in capsys.readouterr().err


def test_bad_design_files(design_file, tmp_path, capsys):
    assert main(["--design", str(tmp_path / "nothing.npz"), "--quiet"]) == 2
    assert "does not exist" in capsys.readouterr().err
    with np.load(design_file) as data:
        arrays = {k: data[k] for k in data.files}
    missing = _write_npz(tmp_path / "missing.npz", **{k: v for k, v in arrays.items() if k != "x_e"})
    assert main(["--design", str(missing), "--quiet"]) == 2
    assert "lacks key(s) x_e; expected keys: A, B, x_e," in capsys.readouterr().err
    wrong = _write_npz(tmp_path / "wrong.npz", **{**arrays, "K_relaxed": arrays["K_relaxed"][:, :-1]})
    assert main(["--design", str(wrong), "--quiet"]) == 2
    assert "gain 'relaxed' (K_relaxed): expected shape (12, 18) but received (12, 17)" in capsys.readouterr().err
    assert main(["--design", str(design_file), "--gain", "lqr", "--quiet", "--duration", "0.05"] +
                ["--out", str(tmp_path / "ok")]) == 0
    # a consistent design for three robots: loads, then the two-arm scene rejects it
    rng = np.random.default_rng(0)
    n = 3
    three = {**arrays, "K_relaxed": rng.normal(size=(6 * n, 9 * n)), "K_lqr": rng.normal(size=(6 * n, 9 * n)),
             "A": np.zeros((9 * n, 9 * n)), "B": np.zeros((9 * n, 6 * n)), "x_e": np.zeros(9 * n),
             "x0": np.zeros((5, 9 * n)), "edges": np.array([[0, 1], [1, 2], [0, 2]]), "n_robots": np.int64(3)}
    assert main(["--design", str(_write_npz(tmp_path / "three.npz", **three)), "--quiet"]) == 2
    assert "the design is for 3 robots; the scene has 2 arms" in capsys.readouterr().err
