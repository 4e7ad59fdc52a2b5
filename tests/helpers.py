"""Helpers shared by test modules (imported as ``helpers``: pytest puts ``tests/`` on the path)."""

from __future__ import annotations

import signal
import subprocess
import time
from pathlib import Path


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
