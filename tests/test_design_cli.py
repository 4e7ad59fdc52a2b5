"""``coopsim design``: runs small through main(argv), writes design.npz/json with the documented keys."""

import json

import numpy as np
import pytest

from controller.io import DESIGN_KEYS, load_design
from experiments.design import main


def test_design_command_writes_both_files(tmp_path, capsys):
    cfg = tmp_path / "short.toml"
    cfg.write_text("max_iterations = 4\n")
    out = tmp_path / "out"
    assert main(["--preset", "fast", "--config", str(cfg), "--out", str(out), "--every", "1"]) == 0
    err = capsys.readouterr().err
    assert "iter    4  J " in err and "|grad|" in err and "stop: max_iterations" in err
    with np.load(out / "design.npz") as raw:
        assert sorted(raw.files) == sorted([*DESIGN_KEYS, "K_relaxed", "K_lqr", "config_hash"])
        assert str(raw["config_hash"]) == json.loads((out / "design.json").read_text())["config_hash"]
    d = load_design(out / "design.npz")
    assert d.gains["relaxed"].shape == (12, 18) and d.gains["lqr"].shape == (12, 18) and d.x0.shape == (5, 18)
    assert d.edges.tolist() == [[0, 1]] and d.T == 20.0 and d.n_robots == 2 and d.cost_history.size == 5
    info = json.loads((out / "design.json").read_text())
    assert info["stop_reason"] == "max_iterations" and info["iterations"] == 4
    assert info["config"]["T"] == 20.0 and info["config"]["max_iterations"] == 4
    assert info["cost_final"] == pytest.approx(d.cost_history[-1])
    assert info["baseline_cost"] > info["cost_final"]
    for key in ("relaxed", "lqr_baseline"):
        assert info["slowest_eigenvalue_real"][key] < 0
    assert {"numpy", "scipy", "python"} <= set(info["versions"])
    assert info["wall_time_s"] > 0 and info["grad_norm_final"] > 0
    assert info["history"]["cost"] == pytest.approx(d.cost_history.tolist(), rel=0, abs=0)
    assert len(info["history"]["grad_norm"]) == len(info["history"]["time_s"]) == 5


def test_bad_arguments_exit_with_status_2(tmp_path, capsys):
    assert main(["--preset", "slow", "--out", str(tmp_path)]) == 2
    assert "unknown preset 'slow'; available presets: paper, fast" in capsys.readouterr().err
    cfg = tmp_path / "bad.toml"
    cfg.write_text("T = -1.0\n")
    assert main(["--config", str(cfg), "--out", str(tmp_path)]) == 2
    assert "T must be > 0" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_info:
        main(["--every", "0", "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    assert "--every: expected an integer >= 1 but received '0'" in capsys.readouterr().err
    assert not (tmp_path / "design.npz").exists()


def test_a_failed_design_exits_with_status_1_and_writes_nothing(tmp_path, capsys, monkeypatch):
    import experiments.design as command
    from coopsim.errors import DesignError

    def fail(config, progress=None):
        raise DesignError("the CARE has no stabilising solution")

    monkeypatch.setattr(command, "run_design", fail)
    assert main(["--out", str(tmp_path)]) == 1
    assert "design failed: the CARE has no stabilising solution" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
