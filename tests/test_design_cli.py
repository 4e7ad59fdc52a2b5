"""``coopsim design``: runs small through main(argv), writes design.npz/json with the documented keys, as one unit;
an unconverged design, bad inputs and unwritable outputs; the design cache that connects design, simulate and paper;
a design refused for a scenario of another problem."""

import dataclasses
import errno
import json
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from controller.config import hash_config, load_config, preset
from controller.io import DESIGN_KEYS, Design, load_design, save_design
from experiments import design as command
from experiments.design import find_cached_design_dir, main, obtain_design, read_design_pair


def test_design_command_writes_both_files(tmp_path, capsys):
    cfg = tmp_path / "short.toml"
    cfg.write_text("max_iterations = 4\n")
    out = tmp_path / "out"
    assert main(["--preset", "fast", "--config", str(cfg), "--out", str(out), "--every", "1",
                 "--accept-unconverged"]) == 0
    captured = capsys.readouterr()
    err = captured.err
    assert "iter    4  J " in err and "|grad|" in err and "stop: max_iterations (NOT CONVERGED)" in err
    assert "not converged: the relaxed design stopped on max_iterations after 4 iterations" in err
    assert "(NOT CONVERGED)" in captured.out
    with np.load(out / "design.npz") as raw:
        assert sorted(raw.files) == sorted([*DESIGN_KEYS, "K_relaxed", "K_lqr", "config_hash"])
        assert str(raw["config_hash"]) == json.loads((out / "design.json").read_text())["config_hash"]
    d = load_design(out / "design.npz")
    assert d.gains["relaxed"].shape == (12, 18) and d.gains["lqr"].shape == (12, 18) and d.x0.shape == (5, 18)
    assert d.edges.tolist() == [[0, 1]] and d.T == 20.0 and d.n_robots == 2 and d.cost_history.size == 5
    info = json.loads((out / "design.json").read_text())
    assert info["stop_reason"] == "max_iterations" and info["iterations"] == 4 and info["converged"] is False
    assert info["config"]["T"] == 20.0 and info["config"]["max_iterations"] == 4
    assert info["cost_final"] == pytest.approx(d.cost_history[-1])
    assert info["baseline_cost"] > info["cost_final"]
    for key in ("relaxed", "lqr_baseline"):
        assert info["slowest_eigenvalue_real"][key] < 0
    prov = info["provenance"]
    assert {"numpy", "scipy", "python", "mujoco", "pin", "coopsim"} <= set(prov["versions"])
    assert prov["command"][:2] == ["coopsim", "design"] and "--accept-unconverged" in prov["command"]
    assert prov["git"] is None or len(prov["git"]["commit"]) == 40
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


def _short_config(tmp_path, iterations: int, name: str = "short.toml"):
    cfg = tmp_path / name
    cfg.write_text(f"max_iterations = {iterations}\n")
    return cfg


def test_an_unconverged_design_exits_1_and_writes_nothing_unless_accepted(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--config", str(_short_config(tmp_path, 1)), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "not converged: the relaxed design stopped on max_iterations after 1 iterations" in err
    assert "nothing written" in err and "--accept-unconverged" in err
    assert not out.exists()


def test_a_converged_design_says_so(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["--out", str(out)]) == 0
    assert "NOT CONVERGED" not in capsys.readouterr().err
    info = json.loads((out / "design.json").read_text())
    assert info["converged"] is True and info["stop_reason"] == "gradient_norm"


def _refuse_design(monkeypatch):
    def refuse(*_args, **_kwargs):
        raise AssertionError("the design ran although the arguments were bad")

    monkeypatch.setattr(command, "run_design", refuse)


def test_bad_inputs_are_named_before_the_design_runs(tmp_path, capsys, monkeypatch):
    _refuse_design(monkeypatch)
    existing = tmp_path / "a_file"
    existing.write_text("not a folder")
    assert main(["--out", str(existing)]) == 2
    assert f"--out {existing}: exists and is not a directory" in capsys.readouterr().err
    assert main(["--config", str(tmp_path), "--out", str(tmp_path / "o")]) == 2
    assert f"--config {tmp_path}: configuration file '{tmp_path}' is a directory; expected a TOML file" in \
        capsys.readouterr().err
    three = tmp_path / "three.toml"
    three.write_text("n_robots = 3\n")
    assert main(["--config", str(three), "--out", str(tmp_path / "o")]) == 2
    assert "goal: expected shape (27,) (9 values [ξ_d, ξ, ξ̇] per robot, n_robots = 3) but received (18,)" in \
        capsys.readouterr().err
    assert main(["--structure", "ring", "--out", str(tmp_path / "o")]) == 2
    assert "--structure ring: " in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def _read_only(monkeypatch, folder):
    """Make ``folder`` behave as on a read-only file system (root ignores permission bits): creating a file in it
    fails with EROFS."""
    real = tempfile.mkstemp

    def mkstemp(*args, dir=None, **kwargs):
        if dir is not None and os.path.realpath(dir) == os.path.realpath(folder):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(folder))
        return real(*args, dir=dir, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)


def test_a_read_only_output_is_refused_before_the_design_and_earlier_files_stay(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    assert main(["--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    _refuse_design(monkeypatch)
    _read_only(monkeypatch, out)
    assert main(["--out", str(out), "--preset", "paper"]) == 2
    assert f"--out {out}: cannot write into {out} (Read-only file system)" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_design_npz_and_json_are_one_unit(tmp_path, capsys, monkeypatch):
    """A failure while the second design is written leaves the first pair (or an npz alone), never a json beside an
    npz of another design; and a folder holding no trusted pair is designed again."""
    out = tmp_path / "out"
    first = _short_config(tmp_path, 3, "first.toml")
    assert main(["--config", str(first), "--out", str(out), "--accept-unconverged"]) == 0
    first_hash = hash_config(load_config(first, base=preset("fast")))

    def pair_hashes():
        names = sorted(p.name for p in out.iterdir())
        npz_hash = str(load_design(out / "design.npz").config_hash) if "design.npz" in names else None
        json_hash = json.loads((out / "design.json").read_text())["config_hash"] if "design.json" in names else None
        return names, npz_hash, json_hash

    # 1. the disk fills while the new npz is written: the old pair stays, whole and trusted
    def disk_full(path, design):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(command, "save_design", disk_full)
    second = _short_config(tmp_path, 4, "second.toml")
    assert main(["--config", str(second), "--out", str(out), "--accept-unconverged"]) == 1
    err = capsys.readouterr().err
    assert f"cannot write the design into {out}: No space left on device" in err
    assert pair_hashes() == (["design.json", "design.npz"], first_hash, first_hash)
    assert read_design_pair(out, first_hash) is not None
    monkeypatch.undo()

    # 2. the process dies after the new npz is in place, before its json is: an npz alone, trusted by nobody
    import coopsim.atomic

    real_replace = os.replace

    def die_before_the_json(src, dst):
        if os.path.basename(dst) == "design.json":
            raise KeyboardInterrupt
        real_replace(src, dst)

    monkeypatch.setattr(coopsim.atomic.os, "replace", die_before_the_json)
    assert main(["--config", str(second), "--out", str(out), "--accept-unconverged"]) == 130
    monkeypatch.undo()
    second_hash = hash_config(load_config(second, base=preset("fast")))
    names, npz_hash, json_hash = pair_hashes()
    assert names == ["design.npz"] and npz_hash == second_hash and json_hash is None
    assert read_design_pair(out, second_hash) is None and read_design_pair(out, first_hash) is None

    # 3. a json beside an npz it was not written with is not trusted, even when both carry the same hash
    assert main(["--config", str(first), "--out", str(out), "--accept-unconverged"]) == 0
    assert read_design_pair(out, first_hash) is not None
    d = load_design(out / "design.npz")
    gains = {name: np.array(K) for name, K in d.gains.items()}
    gains["relaxed"][0, 0] += 1e-9
    save_design(out / "design.npz", dataclasses.replace(d, gains=gains))
    assert load_design(out / "design.npz").config_hash == first_hash
    assert read_design_pair(out, first_hash) is None


def test_the_cache_connects_the_commands(tmp_path, capsys, monkeypatch):
    """A design made for one folder (as ``coopsim paper`` does) lands in the cache, where ``coopsim simulate``
    without ``--design`` looks, and a second folder is filled from the cache without designing again."""
    monkeypatch.setenv("COOPSIM_DESIGN_CACHE", str(tmp_path / "cache"))  # empty: the design below is made here
    config = preset("fast")
    paper_dir = tmp_path / "paper" / "design"
    with threadpool_limits(1, user_api="blas"):  # as the commands do: a threaded BLAS is several times slower here
        design, meta = obtain_design(config, paper_dir)
    cache_dir = find_cached_design_dir(config)
    assert read_design_pair(cache_dir, hash_config(config)) is not None
    _refuse_design(monkeypatch)
    again, meta_again = obtain_design(config, tmp_path / "elsewhere")
    assert meta_again["config_hash"] == meta["config_hash"] and meta_again["design_npz_sha256"] == \
        meta["design_npz_sha256"]
    assert (again.gains["relaxed"] == design.gains["relaxed"]).all()
    assert read_design_pair(tmp_path / "elsewhere", hash_config(config)) is not None
    # coopsim design fills the cache too
    monkeypatch.undo()
    cfg = _short_config(tmp_path, 2)
    assert main(["--config", str(cfg), "--out", str(tmp_path / "d"), "--accept-unconverged"]) == 0
    short = load_config(cfg, base=preset("fast"))
    assert read_design_pair(find_cached_design_dir(short), hash_config(short)) is not None


# --- issue 26: a design given to a scenario of another problem --------------------------------------------------
def _design_of(config, fmap=None):
    """A design (zero gains: nothing designed) of ``config``'s problem, its start and goal carried by ``fmap``."""
    from sim.frame_map import FrameMap

    fmap = fmap or FrameMap(R=np.eye(3), t=np.zeros(3))
    N = config.n_robots
    return Design(gains={"relaxed": np.zeros((6 * N, 9 * N))}, A=np.zeros((9 * N, 9 * N)), B=np.zeros((9 * N, 6 * N)),
                  x_e=fmap.state_to_sim(config.goal), x0=fmap.state_to_sim(config.initial_conditions()),
                  edges=np.asarray(config.edges), cost_history=np.zeros(1), imp_M=np.eye(3), imp_D=np.eye(3),
                  imp_K=np.eye(3), T=1.0, n_robots=N)


HEAVY_BAR = str(Path(__file__).resolve().parents[1] / "scenarios" / "heavy_bar.toml")


def test_a_design_of_another_goal_is_refused_naming_both(tmp_path):
    """Issue 26: paper_bar's design given to scenarios/heavy_bar.toml drove the team to paper_bar's goal (exit 0)."""
    from coopsim.scenario import load_scenario

    path = tmp_path / "paper" / "design.npz"
    path.parent.mkdir()
    paper_design = _design_of(load_scenario("paper_bar").design_config())
    (path.parent / "design.json").write_text(json.dumps({"scenario": "paper_bar", "config_hash": ""}))
    with pytest.raises(ValueError) as refused:
        command.check_design_matches(paper_design, load_scenario(HEAVY_BAR), path, scenario_arg=HEAVY_BAR)
    message = str(refused.value)
    assert message.startswith(f"--design {path}: a design for another problem than scenario heavy_bar's (its "
                              "design.json says it was made for scenario paper_bar): it drives the grip points to "
                              "[[-1.08, -0.95, 1.0], [-0.52, -0.95, 1.0]] m")
    assert "the scenario's goal is [[0.571, 1.498, 1.0], [0.967, 1.102, 1.0]] m" in message
    assert f"`coopsim design --scenario {HEAVY_BAR} --out DIR`" in message and "Run without --design" in message
    # the same problem is accepted: its own scenario, its free scene, and a design stated in another frame
    command.check_design_matches(paper_design, load_scenario("paper_bar"), path)
    command.check_design_matches(paper_design, load_scenario("paper_free"), path)
    from sim.frame_map import FrameMap

    c, s = np.cos(0.7), np.sin(0.7)
    moved = FrameMap(R=np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]), t=np.array([3.0, -2.0, 0.5]))
    heavy = load_scenario(HEAVY_BAR)
    command.check_design_matches(_design_of(heavy.design_config(), moved), heavy, path)


def test_a_design_of_another_team_or_edges_is_refused(tmp_path):
    from coopsim.scenario import load_scenario

    paper = _design_of(load_scenario("paper_bar").design_config())
    with pytest.raises(ValueError, match="three_arm_plate's: the design is for 2 robots; the scene has 3 arms"):
        command.check_design_matches(paper, load_scenario("three_arm_plate"), tmp_path / "d.npz")
    plate = load_scenario("three_arm_plate").design_config()
    chain = _design_of(dataclasses.replace(plate, edges=((0, 1), (1, 2))))
    with pytest.raises(ValueError, match=r"its rigid edges are \[\(0, 1\), \(1, 2\)\], the scenario's \[\(0, 1\), "
                                         r"\(0, 2\), \(1, 2\)\]"):
        command.check_design_matches(chain, load_scenario("three_arm_plate"), tmp_path / "d.npz")
    wide = dataclasses.replace(plate, start=tuple(2.0 * np.asarray(plate.start)))  # another start formation
    with pytest.raises(ValueError, match="its start formation .* is not the scenario's .* under any yaw and"):
        command.check_design_matches(_design_of(wide), load_scenario("three_arm_plate"), tmp_path / "d.npz")


def test_a_design_without_goal_or_start_is_run_with_a_loud_warning(tmp_path):
    from types import SimpleNamespace

    from coopsim.scenario import load_scenario

    said = []
    bare = SimpleNamespace(gains={}, x_e=None, x0=None, edges=None, n_robots=2)
    command.check_design_matches(bare, load_scenario("paper_bar"), tmp_path / "old.npz", warn=said.append)
    assert said == [f"WARNING: --design {tmp_path / 'old.npz'}: the design carries no goal, start or edges to "
                    "compare with scenario paper_bar's; it is run as it is, and drives the team to its own goal"]


def test_simulate_refuses_a_design_of_another_goal(tmp_path, capsys):
    from experiments import simulate

    config = preset("fast")
    with threadpool_limits(1, user_api="blas"):
        obtain_design(config, find_cached_design_dir(config))
    path = find_cached_design_dir(config) / "design.npz"
    code = simulate.main(["--scenario", HEAVY_BAR, "--design", str(path), "--gain", "relaxed", "--duration", "0.05",
                          "--quiet", "--out", str(tmp_path / "out")])
    assert code == 2
    assert f"--design {path}: a design for another problem than scenario heavy_bar's" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
