"""``coopsim simulate``: files and summary of a short run, the .rrd read back with rerun's reader against run.npz,
provenance, exit codes and messages for bad input (named by flag, before any long work), an abnormal stop, Ctrl-C and
an unwritable output."""

import dataclasses
import errno
import json
import os
import re
import tempfile

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

import experiments.simulate as command
from controller.config import hash_config, preset
from controller.io import save_design
from controller.pipeline import run_design
from experiments.design import find_cached_design_dir, obtain_design
from experiments.simulate import main
from sim.record.files import load_run_folder
from sim.record.npz import load_run_npz
from sim.record.rrd import read_rrd_scalars

SUMMARY_KEYS = {
    "real_time_factor", "peak_axial_force", "rms_axial_force", "peak_axial_force_true", "max_formation_error",
    "final_goal_error", "time_to_goal", "clip_count", "stop_reason", "sim_time", "wall_time", "failed",
}


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("design") / "design.npz"
    with threadpool_limits(1, user_api="blas"):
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
    assert summary["scenario"] == "paper_bar" and summary["controller"] == "lqr"
    assert not {"gain", "scene"} & set(summary)  # the names before 2026-12-24
    # a folder written before then reads with today's keys, the same values
    (out / "summary.json").write_text(json.dumps({{"scenario": "scene", "controller": "gain"}.get(k, k): v
                                                  for k, v in summary.items()}))
    assert load_run_folder(out).summary == summary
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
        (["--ic", "5"], "--ic 5: initial condition 5 out of range; the design has 5 (0..4)"),
        (["--gain", ""], ("--gain", "must be the name of one of the design's gains; received ''")),
    ],
)
def test_bad_arguments(design_file, args, message, capsys, monkeypatch):
    """Exit 2 before the run; the message (each of its parts) names the flag and what was wrong."""
    monkeypatch.setattr(command, "run_simulation", _refuse_run)
    assert main(["--design", str(design_file), "--quiet", *args]) == 2
    err = capsys.readouterr().err
    for part in (message,) if isinstance(message, str) else message:
        assert part in err


def _refuse_run(*_args, **_kwargs):
    raise AssertionError("the run started although the arguments were bad")


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--duration", "nan"], "argument --duration: expected a finite number but received 'nan'"),
        (["--duration", "inf"], "argument --duration: expected a finite number but received 'inf'"),
        (["--duration", "-1"], "argument --duration: expected a finite number > 0 but received '-1'"),
        (["--duration", "0"], "argument --duration: expected a finite number > 0 but received '0'"),
        (["--record-every", "0"], "argument --record-every: expected an integer >= 1 but received '0'"),
        (["--record-every", "2.5"], "argument --record-every: expected an integer >= 1 but received '2.5'"),
        (["--ic", "-1"], "argument --ic: expected an integer >= 0 but received '-1'"),
        (["--seed", "-3"], "argument --seed: expected an integer >= 0 but received '-3'"),
        (["--ramp", "-0.5"], "argument --ramp: expected a finite number >= 0 but received '-0.5'"),
        (["--max-tracking-error", "0"], "argument --max-tracking-error: expected a finite number > 0"),
    ],
)
def test_bad_values_name_the_flag(args, message, capsys, monkeypatch):
    """Checked by argparse (exit 2) before anything is loaded; no message names a RunSettings field (run.*)."""
    monkeypatch.setattr(command, "run_simulation", _refuse_run)
    with pytest.raises(SystemExit) as info:
        main(["--quiet", *args])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "SimConfig" not in err and not re.search(r"\brun\.[a-z_]+", err)


def test_a_bound_as_large_as_1e9_is_accepted_and_a_short_disk_is_said_up_front(design_file, tmp_path, capsys,
                                                                                  monkeypatch):
    """--duration need only be finite and > 0: the record streams to disk as the run goes (memory bounded), so a
    huge bound is no input error and nothing refuses it; when a run of the whole duration would need more disk than
    the output's file system has free, one line says so before the run, with the figures."""
    import shutil

    seen = {}

    def capture(design, scenario, **kwargs):
        seen["duration"], seen["stream"] = scenario.run.duration, kwargs["stream"]
        raise KeyboardInterrupt

    monkeypatch.setattr(command, "run_simulation", capture)
    monkeypatch.setattr(shutil, "disk_usage", lambda path: shutil._ntuple_diskusage(1 << 40, 1 << 39, 1 << 30))
    monkeypatch.setattr(command, "_available_memory", lambda: 16 << 30)  # 16 GiB, whatever this machine has
    args = ["--design", str(design_file), "--duration", "1e9", "--quiet", "--out", str(tmp_path / "o")]
    assert main(args) == 130
    assert seen["duration"] == 1e9 and seen["stream"] == tmp_path / "o" / "run.partial"
    err = capsys.readouterr().err
    assert "would write about" in err and "more than the 1.0 GiB free there" in err
    assert "of memory to write its files at the end, more than the 16.0 GiB available now" in err
    assert main([*args[:3], "1.0", *args[4:]]) == 130  # a 1 s run fits: nothing said
    assert "GiB" not in capsys.readouterr().err


def test_output_problems_are_found_before_the_run(design_file, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(command, "run_simulation", _refuse_run)
    existing = tmp_path / "a_file"
    existing.write_text("x")
    assert main(["--design", str(design_file), "--quiet", "--out", str(existing)]) == 2
    assert f"--out {existing}: exists and is not a directory" in capsys.readouterr().err
    # a read-only folder holding an earlier run (root ignores permission bits: creating a file fails with EROFS)
    earlier = tmp_path / "earlier"
    earlier.mkdir()
    (earlier / "summary.json").write_text('{"stop_reason": "settled"}')
    real = tempfile.mkstemp

    def mkstemp(*args, dir=None, **kwargs):
        if dir is not None and os.path.realpath(dir) == os.path.realpath(earlier):
            raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(earlier))
        return real(*args, dir=dir, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
    assert main(["--design", str(design_file), "--quiet", "--out", str(earlier)]) == 2
    assert f"--out {earlier}: cannot write into {earlier} (Read-only file system)" in capsys.readouterr().err
    assert [p.name for p in earlier.iterdir()] == ["summary.json"]
    assert (earlier / "summary.json").read_text() == '{"stop_reason": "settled"}'


def test_a_write_failure_after_the_run_is_a_clear_error(design_file, tmp_path, capsys, monkeypatch):
    def disk_full(out, result, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(out / "run.npz"))

    monkeypatch.setattr(command, "write_run_in_place", disk_full)
    out = tmp_path / "full"
    assert main(["--design", str(design_file), "--quiet", "--duration", "0.05", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert f"cannot write the run into {out}: No space left on device ({out / 'run.npz'})" in err
    assert f"its record so far stays readable in {out / 'run.partial'}" in err
    from sim.record.files import load_run_folder

    kept = load_run_folder(out)  # the streamed record: every step of the 0.05 s run
    assert kept.partial and len(kept.record.t) == 6 and kept.record.t[-1] == pytest.approx(0.05)


def _short_real_run(stop_reason):
    """run_simulation, but the run is 0.1 s and its result says ``stop_reason`` (as the loop returns on Ctrl-C)."""
    real = command.run_simulation

    def run(design, scenario, **kwargs):
        result = real(design, scenario, **{**kwargs, "duration": 0.1})
        return dataclasses.replace(result, stop_reason=stop_reason,
                                   summary={**result.summary, "stop_reason": stop_reason, "failed": True})

    return run


def test_ctrl_c_writes_the_partial_record_and_exits_130(design_file, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(command, "run_simulation", _short_real_run("interrupted"))
    out = tmp_path / "interrupted"
    assert main(["--design", str(design_file), "--quiet", "--duration", "60", "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert "interrupted; the files hold what was recorded up to t = 0.100 s" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_reason"] == "interrupted" and summary["provenance"]["seed"] == 0
    assert len(load_run_npz(out / "run.npz").t) == 11


def test_ctrl_c_before_the_loop_returns_exits_130_and_writes_nothing(design_file, tmp_path, capsys, monkeypatch):
    def interrupted(*_args, **_kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(command, "run_simulation", interrupted)
    out = tmp_path / "nothing"
    assert main(["--design", str(design_file), "--quiet", "--out", str(out)]) == 130
    assert f"interrupted (Ctrl-C) before a record was returned; nothing written to {out}" in capsys.readouterr().err
    assert not out.exists()


def test_provenance_is_in_the_summary_and_in_the_record(design_file, tmp_path):
    from sim.record.npz import load_run_metadata

    out = tmp_path / "run"
    assert main(["--design", str(design_file), "--quiet", "--duration", "0.05", "--seed", "7", "--out", str(out)]) == 0
    prov = json.loads((out / "summary.json").read_text())["provenance"]
    assert prov == load_run_metadata(out / "run.npz")
    assert prov["design"]["path"] == str(design_file.resolve())
    assert prov["design"]["config_hash"] == str(np.load(design_file)["config_hash"])
    assert len(prov["design"]["sha256"]) == 64
    assert prov["scenario"] == {"name": "paper_bar", "file": None} and prov["seed"] == 7
    assert prov["command"][:2] == ["coopsim", "simulate"] and "--seed" in prov["command"]
    assert {"python", "coopsim", "numpy", "mujoco", "pin"} <= set(prov["versions"])
    assert prov["git"] is None or (len(prov["git"]["commit"]) == 40 and isinstance(prov["git"]["dirty"], bool))


def test_a_previous_runs_files_are_replaced_and_the_users_files_kept(design_file, tmp_path):
    """--out DIR holding the user's files and an earlier run: the earlier run's own files go (an earlier version's
    provenance.json too), the user's files stay untouched, no temporary folder or stream is left."""
    out = tmp_path / "run"
    (out / "sub").mkdir(parents=True)
    (out / "thesis.txt").write_text("chapter 1")
    (out / "sub" / "data.csv").write_text("a,b\n1,2\n")
    (out / "provenance.json").write_text("{}")  # e.g. from an earlier version's run
    (out / "summary.json").write_text('{"stop_reason": "settled"}')
    assert main(["--design", str(design_file), "--quiet", "--duration", "0.05", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["run.npz", "run.rrd", "sub", "summary.json", "thesis.txt"]
    assert (out / "thesis.txt").read_text() == "chapter 1" and (out / "sub" / "data.csv").read_text() == "a,b\n1,2\n"
    assert json.loads((out / "summary.json").read_text())["stop_reason"] == "duration"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary folder left


def test_out_dot_writes_into_the_current_folder(design_file, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "notes.md").write_text("mine")
    assert main(["--design", str(design_file), "--quiet", "--duration", "0.05", "--out", "."]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.md", "run.npz", "run.rrd", "summary.json"]


_FAILING = """
import numpy as np

class Failing:
    def __init__(self, params=None):
        self.name, self.rate_hz, self.calls = "failing", None, 0

    def reset(self, team):
        self.n = team.n_robots

    def compute_input(self, obs):
        self.calls += 1
        if self.calls >= {at}:
            {what}
        return np.zeros((self.n, 6))
"""


@pytest.mark.parametrize(("at", "what", "says"), [
    (1, "raise RuntimeError(f'boom on call {self.calls}')", "RuntimeError at t = 0.000 s: boom on call 1"),
    (1, "return None", "u"),
    (1, "return np.full((self.n, 6), np.nan)", "u"),
    (1, "return np.zeros((self.n, 5))", "(2, 6)"),
    (1, "raise SystemExit(7)", "SystemExit at t = 0.000 s: 7"),
    (1, "raise GeneratorExit('gone')", "GeneratorExit at t = 0.000 s: gone"),
    (30, "raise RuntimeError(f'boom on call {self.calls}')", "boom on call 30"),
])
def test_a_failing_controller_stops_the_run_with_its_message(design_file, tmp_path, capsys, at, what, says):
    """A controller that raises (SystemExit included), returns None, NaN or a wrong shape — on its first call or a
    later one — ends the run as controller_error: exit 3, the controller's own message on the console, the record
    (empty when it failed at once) and the summary written."""
    module = tmp_path / "failing.py"
    module.write_text(_FAILING.format(at=at, what=what))
    out = tmp_path / "out"
    rc = main(["--design", str(design_file), "--quiet", "--duration", "0.1", "--controller", f"{module}:Failing",
               "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 3, err
    assert "stopped abnormally (controller_error): " in err and says in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stop_reason"] == "controller_error" and says in summary["stop_message"]
    rows = len(load_run_npz(out / "run.npz").t)
    assert rows == (0 if at == 1 else 3)  # rows at steps 0, 10, 20 before call 30 (step 29) failed


def test_without_design_the_cached_design_is_used(tmp_path, capsys, monkeypatch):
    """The defaults connect: a design made for another folder (as ``coopsim paper`` does into its design/) is found
    by ``coopsim simulate`` without ``--design``, through the design cache."""
    from coopsim.scenario import load_scenario

    monkeypatch.setenv("COOPSIM_DESIGN_CACHE", str(tmp_path / "cache"))  # empty: the design below is made here
    config = load_scenario("paper_free").design_config()
    with threadpool_limits(1, user_api="blas"):  # as the commands do: a threaded BLAS is several times slower here
        obtain_design(config, tmp_path / "paper" / "design")

    def refuse(*_args, **_kwargs):
        raise AssertionError("designed again although the cache holds the design")

    monkeypatch.setattr("experiments.design.run_design", refuse)
    out = tmp_path / "run"
    assert main(["--scenario", "paper_free", "--quiet", "--duration", "0.05", "--out", str(out)]) == 0
    assert "reusing the design" in capsys.readouterr().err
    prov = json.loads((out / "summary.json").read_text())["provenance"]
    assert prov["design"]["config_hash"] == hash_config(config)
    assert prov["design"]["path"] == str((find_cached_design_dir(config) / "design.npz").resolve())


def test_bad_design_files(design_file, tmp_path, capsys):
    assert main(["--design", str(tmp_path / "nothing.npz"), "--quiet"]) == 2
    assert "does not exist" in capsys.readouterr().err
    text = tmp_path / "notes.txt"
    text.write_text("hello\n")
    assert main(["--design", str(text), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"--design {text}: design file '{text}' is not a readable design.npz" in err
    assert "starts with b'hello\\n', not a zip header" in err and "pickle" not in err
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(design_file.read_bytes()[:1000])
    assert main(["--design", str(truncated), "--quiet"]) == 2
    assert "is not a readable design.npz (a NumPy .npz archive, a zip file): it is truncated or damaged" in \
        capsys.readouterr().err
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


def test_a_folder_another_command_writes_into_is_refused(design_file, tmp_path, capsys):
    """Two runs streaming into one run.partial/ would mix: while another command holds --out (its lock), simulate
    refuses it with exit 2 naming the holder, and touches nothing there."""
    from experiments.output_lock import hold_output_lock

    out = tmp_path / "busy"
    with hold_output_lock(out, "coopsim simulate (the other one)"):
        (out / "summary.json").write_text('{"stop_reason": "settled"}')
        assert main(["--design", str(design_file), "--quiet", "--duration", "0.05", "--out", str(out)]) == 2
        assert (out / "summary.json").read_text() == '{"stop_reason": "settled"}'
    err = capsys.readouterr().err
    assert "another coopsim command writes into this folder" in err and "(the other one)" in err
    assert main(["--design", str(design_file), "--quiet", "--duration", "0.05", "--out", str(out)]) == 0
    assert not (out / ".coopsim.lock").exists()


def test_a_huge_input_stops_the_run_as_non_finite(design_file, tmp_path, capsys):
    """u = 1e300 overflows inside the compiled step (a division by an infinite value): an abnormal stop with its
    summary, exit 3 — not a traceback."""
    module = tmp_path / "huge.py"
    module.write_text(_FAILING.format(at=1, what="return np.full((self.n, 6), 1e300)"))
    out = tmp_path / "out"
    assert main(["--design", str(design_file), "--quiet", "--duration", "0.1", "--controller", f"{module}:Failing",
                 "--out", str(out)]) == 3
    assert json.loads((out / "summary.json").read_text())["stop_reason"] in {"non_finite", "tracking_error"}
    assert "stopped abnormally" in capsys.readouterr().err


def test_a_controller_whose_constructor_raises_is_refused_before_the_run(tmp_path, design_file, capsys):
    module = tmp_path / "ctor.py"
    module.write_text("class Broken:\n    name, rate_hz = 'broken', None\n\n    def __init__(self, params=None):\n"
                      "        raise RuntimeError('no licence')\n\n    def reset(self, team):\n        pass\n\n"
                      "    def compute_input(self, obs):\n        return None\n")
    assert main(["--design", str(design_file), "--quiet", "--controller", f"{module}:Broken",
                 "--out", str(tmp_path / "o")]) == 2
    assert "building it raised RuntimeError: no licence" in capsys.readouterr().err


@pytest.mark.parametrize("kind", ["file", "link"])
def test_something_else_at_run_partial_is_refused_naming_it(design_file, tmp_path, capsys, kind):
    out = tmp_path / "o"
    out.mkdir()
    (tmp_path / "elsewhere").mkdir()
    if kind == "file":
        (out / "run.partial").write_text("mine")
    else:
        (out / "run.partial").symlink_to(tmp_path / "elsewhere")
    assert main(["--design", str(design_file), "--quiet", "--duration", "0.05", "--out", str(out)]) == 2
    assert "not a coopsim stream folder" in capsys.readouterr().err
    assert (out / "run.partial").is_symlink() if kind == "link" else (out / "run.partial").read_text() == "mine"


def test_the_progress_off_a_terminal_is_a_few_lines_and_says_a_long_run_goes(capsys, monkeypatch):
    """Off a terminal: a line per quarter, one at the end (not twice), and one at least every QUIET_SECONDS of wall
    time however slowly the fraction grows."""
    clock = [0.0]
    monkeypatch.setattr(command.time, "perf_counter", lambda: clock[0])
    progress = command._Progress("run", 100.0)
    for k in range(101):
        clock[0] = 0.1 * k
        progress(k / 100)
    progress(1.0)
    lines = capsys.readouterr().err.strip().splitlines()
    assert [line.split(":")[1].split("%")[0].strip() for line in lines] == ["0.0", "25.0", "50.0", "75.0", "100.0"]
    slow = command._Progress("slow", 1e5)
    for k in range(4):
        clock[0] = 40.0 * k
        slow(k * 1e-4)
    assert len(capsys.readouterr().err.strip().splitlines()) == 4  # every 40 s of wall time, below 1 % done
