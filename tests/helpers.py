"""Helpers shared by test modules (imported as ``helpers``: pytest puts ``tests/`` on the path)."""

from __future__ import annotations

import dataclasses
import signal
import subprocess
import time
import types
from pathlib import Path

import numpy as np


def interrupt_after_first_run(cmd: list[str], out: Path, timeout: float = 180.0) -> tuple[int, str, float, list[str]]:
    """Start ``cmd``, send SIGINT once a first run folder under ``out/runs`` is complete (its manifest written),
    and return (exit status, stderr, seconds from the signal to the exit, the complete run folders then present:
    those with a manifest; a run stopped mid-way leaves a folder with its streamed rows only)."""
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + timeout
    while not list(out.glob("runs/*/manifest.json")):
        assert proc.poll() is None and time.monotonic() < deadline, "no run finished"
        time.sleep(0.02)
    t0 = time.monotonic()
    proc.send_signal(signal.SIGINT)
    err = proc.communicate(timeout=30)[1]
    return proc.returncode, err, time.monotonic() - t0, sorted(p.parent.name for p in out.glob("runs/*/manifest.json"))


def make_zero_gain_design(design):
    """``design`` with both gains zero: u = 0, ξ_d stays where it starts (the impedances hold the team still)."""
    z = types.SimpleNamespace(**{f.name: getattr(design, f.name) for f in dataclasses.fields(design)})
    z.gains = {g: np.zeros_like(design.gains[g]) for g in ("relaxed", "lqr")}
    return z
