"""What every command's argument handling shares: plain-text help, typed flags, errors that name the flag, and the
output folder checked before any long work.

A value that argparse can check alone (a number's range) is checked by a ``type=`` below, so the error names the
flag and comes before anything runs; a value checked later by a library (an unknown preset, a bad TOML file) is
re-raised by :func:`naming_flag` with the flag in front of the library's message.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import math
import os
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path

from coopsim.errors import ConfigError

_RST_LITERAL = re.compile(r"``(.+?)``")
_RST_ROLE = re.compile(r":(?:mod|func|class|meth|data|attr|obj):`~?([^`]+)`")


def plain_text(doc: str) -> str:
    """A docstring as plain text for ``--help``: ````x```` → ``x``, ``:mod:`x``` → ``x``."""
    return _RST_ROLE.sub(r"\1", _RST_LITERAL.sub(r"\1", doc))


def describe(doc: str | None) -> str:
    """A command's ``--help`` description: the first paragraph of its module docstring, in plain text."""
    return plain_text((doc or "").split("\n\n")[0])


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number but received {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number but received {text!r}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    value = _number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected a finite number > 0 but received {text!r}")
    return value


def non_negative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    value = _number(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0 but received {text!r}")
    return value


def _integer(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or value < minimum:
        raise argparse.ArgumentTypeError(f"expected an integer >= {minimum} but received {text!r}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    return _integer(text, 1)


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    return _integer(text, 0)


@contextlib.contextmanager
def naming_flag(flag: str) -> Iterator[None]:
    """Re-raise a ConfigError raised inside the block with ``flag`` (e.g. ``--config FILE``) in front."""
    try:
        yield
    except ConfigError as exc:
        raise ConfigError(f"{flag}: {exc}") from exc


def find_write_problem(path: str | os.PathLike[str]) -> str | None:
    """Why this process cannot make ``path`` a folder and write into it (one phrase), or None if it can.

    Nothing is left behind: the check writes and removes one empty file in ``path``, or in its nearest existing
    parent when ``path`` does not exist yet (what permission bits, a read-only mount and root all agree on).
    """
    out = Path(path)
    if out.exists() and not out.is_dir():
        return "exists and is not a directory; expected a directory (created if missing)"
    probe_dir = out
    while not probe_dir.exists():
        probe_dir = probe_dir.parent
    if not probe_dir.is_dir():
        return f"{probe_dir} is a file, so the directory cannot be created"
    try:
        fd, name = tempfile.mkstemp(prefix=".coopsim-write-check.", dir=probe_dir)
    except OSError as exc:
        return f"cannot write into {probe_dir} ({exc.strerror or exc})"
    os.close(fd)
    os.unlink(name)
    return None


def check_output_dir(path: str | os.PathLike[str], flag: str = "--out") -> Path:
    """Check that ``path`` is, or can be made, a folder this process can write into (:func:`find_write_problem`);
    ConfigError naming ``flag``. Nothing is created."""
    problem = find_write_problem(path)
    if problem is not None:
        advice = "; choose a writable directory" if problem.startswith("cannot write into") else ""
        raise ConfigError(f"{flag} {Path(path)}: {problem}{advice}")
    return Path(path)


def check_output_file(path: str | os.PathLike[str], flag: str = "--out") -> Path:
    """Check that the file ``path`` can be written (atomically, :mod:`coopsim.atomic`: a temporary file beside it
    renamed onto it): it is not a folder and its folder is, or can be made, writable; ConfigError naming ``flag``
    and the file. Nothing is created."""
    target = Path(path)
    if target.is_dir():
        raise ConfigError(f"{flag} {target}: is a directory; expected a file name")
    problem = find_write_problem(target.parent)
    if problem is not None:
        if problem.startswith("cannot write into"):
            raise ConfigError(f"{flag} {target}: {problem}; choose a writable folder for the file")
        raise ConfigError(f"{flag} {target}: its folder {target.parent} {problem}")
    return target


_FOLDER_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def name_controller_folders(controllers: list[str]) -> dict[str, str]:
    """Each controller's name → a name for its run folders: the name itself when it is one word (the built-ins,
    ``relaxed``), else a slug of it (``examples/my_controller.py:CentroidPD`` → ``my_controller-CentroidPD``,
    ``pkg.mod:Class`` → ``pkg.mod-Class``), never holding a ``/``. Stable: it depends on the name alone, except that
    two controllers of one list whose slugs coincide (two files ``a/x.py:C``, ``b/x.py:C``) each get 8 hex digits of
    the SHA-256 of their full name appended. Reports keep the full name; only folders use these."""
    def slug(name: str) -> str:
        target, _, cls = name.rpartition(":")
        if target:
            stem = Path(target).stem if target.endswith(".py") or "/" in target or os.sep in target else target
            name = f"{stem}-{cls}"
        return _FOLDER_UNSAFE.sub("-", name).strip("-.") or "controller"

    slugs = {c: slug(c) for c in controllers}
    counts: dict[str, int] = {}
    for s in slugs.values():
        counts[s] = counts.get(s, 0) + 1
    return {c: s if counts[s] == 1 and (s == c or s not in controllers)
            else f"{s}-{hashlib.sha256(c.encode()).hexdigest()[:8]}" for c, s in slugs.items()}


def describe_os_error(exc: OSError) -> str:
    """``exc`` in one line: its message and the file it concerns."""
    where = f" ({exc.filename})" if exc.filename else ""
    return f"{exc.strerror or exc}{where}"
