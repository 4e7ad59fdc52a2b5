"""The files that ship with coopsim, found by name: the example scenarios (``scenarios/*.toml``), the sweeps
(``sweeps/*.toml``) and the example scripts and controllers (``examples/*.py``).

    find_sweep_file("qbar")                  # -> .../sweeps/qbar.toml, in a clone or an installed wheel
    find_scenario_file("heavy_bar.toml")     # a name with or without its suffix
    find_example("my_controller")            # -> .../examples/my_controller.py
    find_sweep_file("my/own.toml")           # a file that exists wins

Where they are: in a clone (or an editable install of one) the project's own folders ``scenarios/``, ``sweeps/``,
``examples/`` beside the ``coopsim`` package; in an installed wheel ``coopsim/data/<folder>/``, where
``pyproject.toml`` maps the same folders (``[tool.setuptools.package-dir]``, no folder moved). Both are read from
the ``coopsim`` package's own location rather than by importing ``coopsim.data.<folder>``: setuptools' editable
finder cannot import a namespace package mapped under a regular one (measured with setuptools 84: ``No module
named 'coopsim.data'``).

A name is resolved in this order: an existing file of that path; a built-in's name, with or without its suffix
(``qbar``, ``qbar.toml``), also written as the clone's path ``sweeps/qbar.toml`` (as the README and the files'
own comments write it) so that those commands work outside the clone; else :class:`ResourceNotFoundError` listing
the built-in names and their folder.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path

from coopsim.errors import ConfigError


class ResourceNotFoundError(ConfigError):
    """Neither an existing file nor the name of a file shipped with coopsim."""


@dataclass(frozen=True)
class _Kind:
    what: str  # how a message names one ("sweep file")
    folder: str  # the clone's folder, and the installed one under coopsim/data/
    suffix: str


KINDS = {"scenario": _Kind("scenario file", "scenarios", ".toml"), "sweep": _Kind("sweep file", "sweeps", ".toml"),
         "example": _Kind("example", "examples", ".py")}
"""The kinds of shipped file: ``scenario``, ``sweep``, ``example``."""


def find_builtin_folder(kind: str) -> Path:
    """The folder holding the built-in files of ``kind`` (:data:`KINDS`): ``coopsim/data/<folder>`` in an installed
    wheel, else ``<folder>`` beside the ``coopsim`` package and its ``pyproject.toml`` (a clone). ResourceNotFoundError when neither exists
    (a wheel built without the package data)."""
    spec = _get_kind(kind)
    package = Path(str(files("coopsim")))
    installed, clone = package / "data" / spec.folder, package.parent / spec.folder
    if installed.is_dir():
        return installed
    if clone.is_dir() and (package.parent / "pyproject.toml").is_file():  # not another project's folder
        return clone
    candidates = (installed, clone)
    raise ResourceNotFoundError(f"the built-in {spec.folder} are not installed: expected the folder "
                                f"{str(candidates[0])!r} (an installed wheel) or {str(candidates[1])!r} (a clone); "
                                "reinstall coopsim (pyproject.toml's package-data ships them)")


def list_builtin_names(kind: str) -> tuple[str, ...]:
    """The names (file stems, sorted) of the built-in files of ``kind``; empty when they are not installed."""
    spec = _get_kind(kind)
    try:
        folder = find_builtin_folder(kind)
    except ResourceNotFoundError:
        return ()
    return tuple(sorted(p.stem for p in folder.iterdir()
                        if p.is_file() and p.suffix == spec.suffix and not p.name.startswith(("_", "."))))


def describe_builtins(kind: str) -> str:
    """``"a, b, c (in FOLDER)"``: the built-in names of ``kind`` and where they are, for messages and listings."""
    names = list_builtin_names(kind)
    if not names:
        return f"none installed (no {_get_kind(kind).folder} folder found)"
    return f"{', '.join(names)} (in {find_builtin_folder(kind)})"


def find_builtin_file(kind: str, name_or_path: str | Path) -> Path:
    """An existing file ``name_or_path``, else the built-in file of ``kind`` it names (see the module docstring);
    ResourceNotFoundError listing the built-in names otherwise."""
    spec = _get_kind(kind)
    text = str(name_or_path)
    path = Path(text)
    if not text:
        raise ResourceNotFoundError(f"expected a {spec.what}'s name or path; received an empty string; built-in "
                                    f"{spec.folder}: {describe_builtins(kind)}")
    if path.is_file():
        return path
    name = _as_builtin_name(path, spec)
    if name is not None and name in list_builtin_names(kind):
        return find_builtin_folder(kind) / f"{name}{spec.suffix}"
    problem = "is a directory" if path.is_dir() else "does not exist"
    raise ResourceNotFoundError(f"{spec.what} {text!r} {problem}, and is not the name of a built-in one; built-in "
                                f"{spec.folder}: {describe_builtins(kind)}; or the path of a {spec.suffix} file")


def find_scenario_file(name_or_path: str | Path) -> Path:
    """A scenario TOML file: an existing path, or a shipped one's name (``heavy_bar``, ``heavy_bar.toml``)."""
    return find_builtin_file("scenario", name_or_path)


def find_sweep_file(name_or_path: str | Path) -> Path:
    """A sweep TOML file: an existing path, or a shipped one's name (``qbar``, ``robustness.toml``)."""
    return find_builtin_file("sweep", name_or_path)


def find_example(name_or_path: str | Path) -> Path:
    """An example Python file: an existing path, or a shipped one's name (``my_controller``,
    ``my_controller.py``)."""
    return find_builtin_file("example", name_or_path)


def _get_kind(kind: str) -> _Kind:
    if kind not in KINDS:
        raise ConfigError(f"unknown kind of built-in file {kind!r}; expected one of {', '.join(KINDS)}")
    return KINDS[kind]


def _as_builtin_name(path: Path, spec: _Kind) -> str | None:
    """The built-in name ``path`` can stand for: ``name``, ``name<suffix>`` or ``<folder>/name<suffix>``; None for
    any other path (another folder, another suffix)."""
    if path.is_absolute() or len(path.parts) > 2 or (len(path.parts) == 2 and path.parts[0] != spec.folder):
        return None
    if path.suffix and path.suffix != spec.suffix:
        return None
    return path.stem if path.suffix else path.name


__all__ = ["KINDS", "ResourceNotFoundError", "describe_builtins", "find_builtin_file", "find_builtin_folder",
           "find_example", "find_scenario_file", "find_sweep_file", "list_builtin_names"]
