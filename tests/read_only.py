"""Run a coopsim command with one folder read-only, as a real file system makes it, whoever runs the tests.

A normal user gets the folder ``chmod 555``. Root ignores permission bits, so for root the folder is bind-mounted
read-only onto itself inside a private mount namespace (``unshare --mount``) that lives only as long as the command:
its writes fail with EROFS in the kernel, and nothing outside the command sees the mount. Where neither works (root in
a container without the right to mount), the command runs under :data:`SIMULATE_EROFS`, which makes Python's own file
creation calls (``os.open`` with a write flag, ``open`` for writing, ``os.mkdir``, ``os.link``, ``os.rename``,
``os.replace``, ``os.unlink``) fail with EROFS inside the folder: the same errors at the same places, raised one level
higher. :func:`read_only_mechanism` says which one is in use (``COOPSIM_TEST_READ_ONLY=simulated`` forces the last).
"""

from __future__ import annotations

import functools
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

SIMULATE_EROFS = r'''
import builtins, errno, io, os, runpy, sys

root = os.path.realpath(sys.argv[1])
sys.argv = sys.argv[2:]


def inside(path, strictly=False):
    try:
        real = os.path.realpath(os.fsdecode(path))
    except TypeError:  # a file descriptor
        return False
    return real.startswith(root + os.sep) or (not strictly and real == root)


def refuse(path):
    raise OSError(errno.EROFS, os.strerror(errno.EROFS), os.fsdecode(path))


def guard(real, strictly=False):
    def call(path, *args, **kwargs):
        if inside(path, strictly):
            refuse(path)
        return real(path, *args, **kwargs)
    return call


real_open = os.open
writing = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_TRUNC | os.O_APPEND


def os_open(path, flags, *args, **kwargs):
    if flags & writing and inside(path, strictly=True):
        refuse(path)
    return real_open(path, flags, *args, **kwargs)


real_io_open = io.open


def io_open(file, mode="r", *args, **kwargs):
    if any(c in mode for c in "wax+") and inside(file, strictly=True):
        refuse(file)
    return real_io_open(file, mode, *args, **kwargs)


os.open, builtins.open, io.open = os_open, io_open, io_open
os.mkdir = guard(os.mkdir, strictly=True)
os.unlink = os.remove = guard(os.unlink, strictly=True)
for name in ("link", "rename", "replace"):
    real = getattr(os, name)
    setattr(os, name, lambda src, dst, *a, _real=real, **k: refuse(dst) if inside(src, True) or inside(dst, True)
            else _real(src, dst, *a, **k))
runpy.run_module(sys.argv[0], run_name="__main__", alter_sys=True)
'''
"""A Python prelude: ``python -c SIMULATE_EROFS FOLDER MODULE ARGS...`` runs ``python -m MODULE ARGS...`` with
FOLDER's content read-only (see the module docstring)."""


@functools.cache
def read_only_mechanism() -> str:
    """``chmod`` (not root), ``mount`` (root, with a private mount namespace) or ``simulated`` (neither); the
    environment variable ``COOPSIM_TEST_READ_ONLY`` chooses one."""
    forced = os.environ.get("COOPSIM_TEST_READ_ONLY")
    if forced:
        return forced
    if os.geteuid() != 0:
        return "chmod"
    if shutil.which("unshare") and shutil.which("mount"):
        probe = Path(tempfile.mkdtemp(prefix="coopsim-ro-probe-"))
        try:
            proc = subprocess.run(["unshare", "--mount", "sh", "-c",
                                   'mount --bind -o ro "$1" "$1" && ! touch "$1/x" 2>/dev/null', "sh", str(probe)],
                                  capture_output=True, timeout=30)
            if proc.returncode == 0 and not (probe / "x").exists():
                return "mount"
        except (OSError, subprocess.SubprocessError):
            pass
        finally:
            shutil.rmtree(probe, ignore_errors=True)
    return "simulated"


def run_read_only(folder: Path, module: str, args: list[str], *, cwd: Path | None = None,
                  env: dict | None = None, timeout: float = 300) -> subprocess.CompletedProcess:
    """``python -m module *args`` with ``folder`` (which must exist) read-only for it; its output as text."""
    folder = Path(folder)
    assert folder.is_dir(), folder
    command = [sys.executable, "-m", module, *args]
    how = read_only_mechanism()
    run = functools.partial(subprocess.run, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    if how == "chmod":
        mode = folder.stat().st_mode
        folder.chmod(0o555)
        try:
            return run(command)
        finally:
            folder.chmod(mode)
    if how == "mount":
        # cd again after the mount: a process started inside the folder still holds the writable directory beneath
        return run(["unshare", "--mount", "sh", "-c", 'mount --bind -o ro "$1" "$1" && cd "$2" && shift 2 && '
                    'exec "$@"', "sh", str(folder), str(cwd or os.getcwd()), *command])
    return run([sys.executable, "-c", SIMULATE_EROFS, str(folder), module, *args])
