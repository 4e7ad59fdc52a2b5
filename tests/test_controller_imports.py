"""controller/ is pure numpy/scipy: importing every module loads neither mujoco nor pinocchio."""

import pkgutil
import subprocess
import sys
from pathlib import Path

import controller


def _forbidden_modules_after_importing(modules, extra=""):
    code = (
        "import importlib, sys\n"
        f"{extra}\n"
        f"for m in {modules!r}: importlib.import_module('controller.' + m)\n"
        "bad = sorted(n for n in sys.modules if n.split('.')[0] in ('mujoco', 'pinocchio'))\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=Path(controller.__file__).parent.parent,
    )
    return out.stdout.strip()


def test_controller_never_imports_mujoco_or_pinocchio():
    modules = sorted(m.name for m in pkgutil.iter_modules(controller.__path__))
    assert {"model", "rigidity", "cost", "design", "lqr", "config", "io", "linear"} <= set(modules)
    assert _forbidden_modules_after_importing(modules) == ""
    # the check can fail: a stray import is seen
    assert "mujoco" in _forbidden_modules_after_importing(["model"], extra="import mujoco").split(",")
