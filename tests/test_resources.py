"""The files that ship with coopsim (coopsim/resources.py): found by path or by name, with clear errors; the
package-data configuration covers every file the docs and the commands name; a wheel holds them, and once installed
outside the clone finds them by name (issue 26)."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import sysconfig
import time
import tomllib
import zipfile
from fnmatch import fnmatch
from pathlib import Path

import pytest

from coopsim.errors import ConfigError
from coopsim.resources import (
    KINDS,
    ResourceNotFoundError,
    find_builtin_folder,
    find_example,
    find_scenario_file,
    find_sweep_file,
    list_builtin_names,
)
from coopsim.scenario import load_scenario, locate_scenario_file

ROOT = Path(__file__).resolve().parents[1]
#: a clone's path of a shipped file, as the README, the docs and the commands' help write it
REFERENCE = re.compile(r"(?<![\w/.])(scenarios|sweeps|examples)/(\w+)\.(toml|py)\b")


def _referenced_files() -> set[str]:
    """Every ``scenarios/*.toml``, ``sweeps/*.toml``, ``examples/*.py`` the README, the docs or the code name."""
    texts = [ROOT / "README.md", *(ROOT / "docs").glob("*.md")]
    for package in ("experiments", "controller", "coopsim", "sim"):
        texts += (ROOT / package).rglob("*.py")
    return {m.group(0) for path in texts for m in REFERENCE.finditer(path.read_text(encoding="utf-8"))}


def _shipped_files() -> set[str]:
    """The clone's paths of every file of :data:`KINDS` in its folder."""
    return {f"{k.folder}/{p.name}" for k in KINDS.values() for p in (ROOT / k.folder).glob(f"*{k.suffix}")}


# --- resolution ---------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("find", "name", "folder", "suffix"), [
    (find_sweep_file, "qbar", "sweeps", ".toml"),
    (find_scenario_file, "heavy_bar", "scenarios", ".toml"),
    (find_example, "my_controller", "examples", ".py"),
])
def test_a_name_with_or_without_its_suffix_finds_the_shipped_file(find, name, folder, suffix, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # outside the clone: no relative path of that name exists
    expected = find_builtin_folder(next(k for k, v in KINDS.items() if v.folder == folder)) / f"{name}{suffix}"
    assert expected.is_file() and expected.parent.name == folder
    assert find(name) == find(f"{name}{suffix}") == find(f"{folder}/{name}{suffix}") == expected


def test_an_existing_path_wins_over_a_built_in_name(tmp_path, monkeypatch):
    own = tmp_path / "qbar.toml"
    own.write_text('scenario = "paper_bar"\n')
    assert find_sweep_file(own) == own
    monkeypatch.chdir(tmp_path)
    assert find_sweep_file("qbar.toml") == Path("qbar.toml")  # the cwd's file, not the built-in
    assert find_sweep_file("qbar") == find_builtin_folder("sweep") / "qbar.toml"  # a bare name is the built-in's


@pytest.mark.parametrize("text", ["qbarr", "qbar.json", "other/qbar.toml", "/nowhere/qbar.toml", ""])
def test_an_unknown_name_lists_the_built_ins_and_their_folder(text, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ResourceNotFoundError) as exc:
        find_sweep_file(text)
    message = str(exc.value)
    assert f"built-in sweeps: challenge, qbar, robustness (in {find_builtin_folder('sweep')})" in message
    assert isinstance(exc.value, ConfigError) and isinstance(exc.value, ValueError)


def test_a_directory_is_not_a_file(tmp_path):
    (tmp_path / "qbarr").mkdir()
    with pytest.raises(ResourceNotFoundError, match=r"sweep file '.*qbarr' is a directory, and is not the name"):
        find_sweep_file(tmp_path / "qbarr")


def test_an_unknown_kind_lists_the_kinds():
    from coopsim.resources import find_builtin_file

    with pytest.raises(ConfigError, match="unknown kind of built-in file 'sweeps'; expected one of scenario, sweep, "
                                          "example"):
        find_builtin_file("sweeps", "qbar")


def test_the_listed_names_are_the_folders_files():
    for kind, spec in KINDS.items():
        names = list_builtin_names(kind)
        assert names == tuple(sorted(p.stem for p in (ROOT / spec.folder).glob(f"*{spec.suffix}")))
        assert names, kind


# --- scenarios: by name, through load_scenario --------------------------------------------------------------------
def test_a_shipped_scenario_loads_by_name_from_anywhere(tmp_path, monkeypatch):
    by_path = load_scenario(ROOT / "scenarios" / "heavy_bar.toml")
    monkeypatch.chdir(tmp_path)
    for text in ("heavy_bar", "heavy_bar.toml", "scenarios/heavy_bar.toml"):
        assert load_scenario(text) == by_path
    assert locate_scenario_file("heavy_bar") == find_builtin_folder("scenario") / "heavy_bar.toml"
    assert locate_scenario_file("paper_bar") is None and locate_scenario_file("bar") is None  # built-ins in code


def test_an_unknown_scenario_names_the_built_ins_and_the_shipped_files(tmp_path):
    with pytest.raises(ConfigError, match=r"unknown scenario 'plate'; built-in scenarios: paper_bar, .*\(aliases: "
                                          r"bar = paper_bar, free = paper_free\); scenario files shipped with "
                                          r"coopsim: heavy_bar, robustness, .*; or the path of a .toml file"):
        load_scenario("plate")
    with pytest.raises(ConfigError, match=r"scenario file '.*none.toml' does not exist; expected the path of a "
                                          r".toml file, or a name: built-in scenarios: .*heavy_bar"):
        load_scenario(tmp_path / "none.toml")


def test_coopsim_scenarios_prints_where_the_shipped_files_are(capsys):
    from experiments import scenarios as scenarios_cli

    assert scenarios_cli.main([]) == 0
    out = capsys.readouterr().out
    assert f"heavy_bar, robustness, three_panda_plate, urdf_arm (in {find_builtin_folder('scenario')})" in out
    assert f"qbar, robustness (in {find_builtin_folder('sweep')})" in out
    assert "scenarios/*.toml" not in out


# --- packaging ----------------------------------------------------------------------------------------------------
def test_every_file_the_docs_and_commands_name_is_shipped():
    """Every clone path the README, docs/ or the code name exists and is one of the shipped files."""
    referenced = _referenced_files()
    assert {"sweeps/robustness.toml", "sweeps/qbar.toml", "examples/my_controller.py"} <= referenced
    assert referenced <= _shipped_files(), sorted(referenced - _shipped_files())


def test_the_package_data_configuration_covers_every_shipped_file():
    """pyproject.toml maps each folder onto ``coopsim.data.<folder>`` and its globs take every file of the folder
    (a .py file is a module of its package: no glob needed)."""
    setuptools = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    for spec in KINDS.values():
        package = f"coopsim.data.{spec.folder}"
        assert package in setuptools["packages"]
        assert setuptools["package-dir"][package] == spec.folder
        globs = setuptools.get("package-data", {}).get(package, ["*.py"] if spec.suffix == ".py" else [])
        for path in (ROOT / spec.folder).glob(f"*{spec.suffix}"):
            assert any(fnmatch(path.name, g) for g in globs), (package, path.name, globs)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel built from a copy of the clone (the build writes build/ and *.egg-info/ into its source tree: not
    into the shared working tree). Measured: ~2 s on 2 cores (pip's isolated build, setuptools from the package
    index configured for pip)."""
    tmp = tmp_path_factory.mktemp("wheel")
    source = tmp / "src"
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(
        ".git", ".venv", "results", "build", "*.egg-info", "__pycache__", ".pytest_cache", ".ruff_cache", "*.rrd"))
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", str(tmp / "dist"),
                           str(source)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    print(f"wheel built in {time.perf_counter() - t0:.1f} s")
    (path,) = (tmp / "dist").glob("coopsim-*.whl")
    return path


def test_the_wheel_holds_every_shipped_file(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    expected = {f"coopsim/data/{p}" for p in _shipped_files()}
    assert expected <= names, sorted(expected - names)
    assert "coopsim/resources.py" in names
    assert not any(n.startswith(("scenarios/", "sweeps/", "examples/")) for n in names)  # no top-level folder


def test_an_installed_wheel_finds_the_shipped_files_by_name_outside_the_clone(wheel, tmp_path):
    """The wheel installed into a venv of its own, run from a folder that is not the clone. Its dependencies are
    this interpreter's site-packages, added as a plain path with that folder's .pth files but the editable
    install's (so this clone is not seen; ``--system-site-packages`` would give the base interpreter's instead)."""
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    purelib = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                             capture_output=True, text=True, check=True).stdout.strip()
    parent = Path(sysconfig.get_paths()["purelib"])
    Path(purelib, "_coopsim_test_parent.pth").write_text(f"{parent}\n")
    for pth in parent.glob("*.pth"):  # e.g. cmeel.pth, which puts pinocchio on the path
        if not pth.name.startswith("__editable__"):
            shutil.copy(pth, purelib)
    subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet", "--no-deps",
                    "--no-index", str(wheel)], check=True, timeout=300)
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    probe = ("from coopsim.resources import find_example, find_scenario_file, find_sweep_file\n"
             "for p in (find_sweep_file('qbar'), find_sweep_file('sweeps/robustness.toml'),\n"
             "          find_scenario_file('heavy_bar'), find_example('my_controller.py')):\n"
             "    print(p.resolve())\n")
    out = subprocess.run([str(python), "-c", probe], cwd=cwd, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    site = Path(purelib).resolve() / "coopsim" / "data"
    assert [Path(line) for line in out.stdout.split()] == [
        site / "sweeps" / "qbar.toml", site / "sweeps" / "robustness.toml", site / "scenarios" / "heavy_bar.toml",
        site / "examples" / "my_controller.py"]
    shown = subprocess.run([str(venv / "bin" / "coopsim"), "scenarios", "--show", "heavy_bar"], cwd=cwd,
                           capture_output=True, text=True, timeout=300)
    assert shown.returncode == 0, shown.stderr
    assert shown.stdout.startswith("heavy_bar: 2 × lwr, bar 4 kg")
    listed = subprocess.run([str(venv / "bin" / "coopsim"), "scenarios"], cwd=cwd, capture_output=True, text=True,
                            timeout=300)
    assert f"(in {site / 'sweeps'})" in listed.stdout


def test_every_python_package_of_the_project_is_installed():
    """pyproject's explicit package list names every folder with an __init__.py under the project's top-level
    packages: a wheel (a non-editable install) would otherwise lack the code (sim/pieces/ once did)."""
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(init.parent.relative_to(ROOT).parts)
             for top in ("coopsim", "controller", "models", "sim", "experiments")
             for init in (ROOT / top).rglob("__init__.py") if "__pycache__" not in init.parts}
    assert found <= listed, f"packages missing from pyproject.toml's [tool.setuptools] packages: {sorted(found - listed)}"
