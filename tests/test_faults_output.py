"""Issue 26: output folders and the design cache that cannot be written.

A read-only ``--out`` of ``coopsim sweep``, ``paper`` and ``bench`` is refused with exit 2 naming the folder (it was an
OSError traceback in the output lock, exit 1); a read-only working folder no longer loses the design made for a run
(the design cache falls back to the user's cache folder, and says so), and with no writable cache at all the command
stops before any work. Read-only is made real for the command (see ``tests/read_only.py``)."""

import errno
import os

import pytest
from read_only import SIMULATE_EROFS, read_only_mechanism, run_read_only

from controller.config import hash_config, preset
from experiments import output_lock
from experiments.design import (
    DESIGN_CACHE,
    design_cache_dir,
    find_cached_design_dir,
    obtain_design,
    read_design_pair,
)
from experiments.output_lock import OutputLocked, OutputNotWritable, hold_output_lock

ONE_RUN = 'name = "one"\nscenario = "paper_bar"\ngains = ["relaxed"]\nics = [0]\nduration = 0.05\n'
"""A sweep of one 0.05 s run."""
FALLBACK_NOTE = "coopsim: the design cache is "


def _check_refused(proc, out, ro):
    assert proc.returncode == 2, proc.stderr
    assert f"--out {out}: cannot write into {ro} (" in proc.stderr, proc.stderr
    assert "choose a writable directory" in proc.stderr and "Traceback" not in proc.stderr, proc.stderr


@pytest.mark.parametrize(("command", "inside"), [("sweep", False), ("paper", True), ("bench", True)])
def test_a_read_only_out_is_refused_with_exit_2_naming_the_folder(tmp_path, command, inside):
    """The folder itself read-only, or its parent when the folder is still to be made."""
    ro = tmp_path / "ro"
    ro.mkdir()
    out = ro / "out" if inside else ro
    (tmp_path / "one.toml").write_text(ONE_RUN)
    args = {"sweep": [str(tmp_path / "one.toml")], "paper": ["--ics", "0", "--gains", "relaxed"],
            "bench": ["--scenarios", "paper_bar", "--controllers", "relaxed", "--ics", "0", "--samples", "0"]}
    proc = run_read_only(ro, "experiments.cli", [command, *args[command], "--out", str(out)], timeout=120)
    _check_refused(proc, out, ro)
    assert list(ro.iterdir()) == []


def test_a_lock_that_cannot_be_created_is_refused_naming_the_folder(tmp_path, monkeypatch):
    """The folder passes the write check but the lock file cannot be made (a file system refusing it, or one turned
    read-only in between): OutputNotWritable, a kind of OutputLocked (what ``coopsim paper`` catches), no folder left."""
    def refuse(path, me):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(path))

    monkeypatch.setattr(output_lock, "_create_whole", refuse)
    out = tmp_path / "new"
    with pytest.raises(OutputNotWritable, match=f"--out {out}: cannot create the lock file .*Read-only file system"):
        with hold_output_lock(out, "test"):
            pass
    assert issubclass(OutputNotWritable, OutputLocked) and not out.exists()


@pytest.fixture
def read_only_cwd(tmp_path):
    """(read-only working folder, the environment: no COOPSIM_DESIGN_CACHE, XDG_CACHE_HOME in tmp_path, its design
    cache folder)."""
    ro = tmp_path / "cwd"
    ro.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "COOPSIM_DESIGN_CACHE"}
    env["XDG_CACHE_HOME"] = str(tmp_path / "xdg")
    return ro, env, tmp_path / "xdg" / "coopsim" / "designs"


def _check_fallback(proc, ro, cache):
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    notes = [line for line in proc.stderr.splitlines() if FALLBACK_NOTE in line]
    assert len(notes) == 1 and notes[0].startswith(f"{FALLBACK_NOTE}{cache} ({ro / 'results' / 'designs'}: "), \
        proc.stderr
    assert list(ro.iterdir()) == []  # no results/ folder appears in the working folder
    config = preset("fast")  # paper_bar's design problem
    assert read_design_pair(cache / hash_config(config)[:12], hash_config(config)) is not None


def test_simulate_in_a_read_only_folder_designs_into_the_user_cache(tmp_path, read_only_cwd):
    """Was: the design made, then lost in three chained tracebacks (exit 1)."""
    ro, env, cache = read_only_cwd
    proc = run_read_only(ro, "experiments.cli", ["simulate", "--scenario", "paper_bar", "--gain", "relaxed",
                                                 "--duration", "0.05", "--quiet", "--out", str(tmp_path / "out")],
                         cwd=ro, env=env)
    _check_fallback(proc, ro, cache)
    assert "designing the relaxed gain" in proc.stderr and (tmp_path / "out" / "run.npz").is_file()


@pytest.mark.parametrize("command", ["sweep", "bench"])
def test_sweep_and_bench_in_a_read_only_folder_use_the_user_cache(tmp_path, read_only_cwd, command):
    ro, env, cache = read_only_cwd
    config = preset("fast")
    obtain_design(config, cache / hash_config(config)[:12])  # from the session's cache: no design made here
    (tmp_path / "one.toml").write_text(ONE_RUN)
    args = {"sweep": [str(tmp_path / "one.toml"), "--jobs", "1"],
            "bench": ["--scenarios", "paper_bar", "--controllers", "relaxed", "--ics", "0", "--samples", "0",
                      "--max-duration", "0.05", "--dry-run"]}
    proc = run_read_only(ro, "experiments.cli", [command, *args[command], "--out", str(tmp_path / "out")], cwd=ro,
                         env=env)
    _check_fallback(proc, ro, cache)
    assert f"reusing the design {cache / hash_config(config)[:12] / 'design.npz'}" in proc.stderr


def test_no_writable_design_cache_is_a_clear_error_before_any_work(tmp_path, read_only_cwd):
    ro, env, _ = read_only_cwd
    (tmp_path / "a_file").write_text("x")
    env["XDG_CACHE_HOME"] = str(tmp_path / "a_file" / "cache")  # under a regular file: cannot be made, even by root
    proc = run_read_only(ro, "experiments.cli", ["simulate", "--scenario", "paper_bar", "--quiet", "--out",
                                                 str(tmp_path / "out")], cwd=ro, env=env)
    assert proc.returncode == 2, proc.stderr
    assert f"no writable design cache: {ro / 'results' / 'designs'}: cannot write into {ro} (" in proc.stderr
    assert f"{tmp_path / 'a_file'} is a file" in proc.stderr and "COOPSIM_DESIGN_CACHE" in proc.stderr
    assert "designing" not in proc.stderr and "Traceback" not in proc.stderr
    assert list(ro.iterdir()) == [] and not (tmp_path / "out").exists()


def test_the_design_cache_folder_and_its_default(tmp_path, monkeypatch):
    monkeypatch.setenv("COOPSIM_DESIGN_CACHE", str(tmp_path / "mine"))
    assert design_cache_dir() == tmp_path / "mine"
    config = preset("fast")
    # DESIGN_CACHE itself means "the default" (coopsim sweep passes it); another path is taken as it is
    assert find_cached_design_dir(config, DESIGN_CACHE) == tmp_path / "mine" / hash_config(config)[:12]
    assert find_cached_design_dir(config, tmp_path / "other").parent == tmp_path / "other"
    monkeypatch.delenv("COOPSIM_DESIGN_CACHE")
    (tmp_path / "wd").mkdir()
    monkeypatch.chdir(tmp_path / "wd")
    assert design_cache_dir() is DESIGN_CACHE  # a writable working folder: results/designs, as before
    assert list((tmp_path / "wd").iterdir()) == []  # the check leaves nothing behind


def test_a_design_folder_that_cannot_be_written_is_refused_before_designing(tmp_path, monkeypatch):
    import experiments.design as design_module

    def no_design(*_a, **_k):
        raise AssertionError("designed although the result could not be kept")

    monkeypatch.setattr(design_module, "run_design", no_design)
    (tmp_path / "a_file").write_text("x")
    with pytest.raises(ValueError, match="the design folder .*a_file is a file, so the directory cannot be created"):
        obtain_design(preset("fast"), tmp_path / "a_file" / "design")


def test_the_simulated_read_only_folder_refuses_writes_and_allows_reads(tmp_path):
    """The fallback of tests/read_only.py (root without the right to mount) refuses what a read-only mount does."""
    import subprocess
    import sys

    ro = tmp_path / "ro"
    ro.mkdir()
    (ro / "kept").write_text("x")
    probe = ("import os, pathlib, tempfile\nfor f in (lambda: tempfile.mkstemp(dir='ro'), lambda: open('ro/n', 'w'),"
             " lambda: os.mkdir('ro/d'), lambda: os.replace('ro/kept', 'ro/moved'), lambda: os.unlink('ro/kept')):\n"
             "    try:\n        f()\n        print('WROTE')\n    except OSError as e:\n        print(e.errno)\n"
             "print(pathlib.Path('ro/kept').read_text())\n")
    (tmp_path / "probe.py").write_text(probe)
    proc = subprocess.run([sys.executable, "-c", SIMULATE_EROFS, str(ro), "probe"], cwd=tmp_path, text=True,
                          capture_output=True, env={**os.environ, "PYTHONPATH": str(tmp_path)}, timeout=60)
    assert proc.stdout.split() == [str(errno.EROFS)] * 5 + ["x"], proc.stderr
    assert read_only_mechanism() in ("chmod", "mount", "simulated")
