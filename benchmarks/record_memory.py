"""Memory of a run that never ends: ``coopsim simulate`` (or ``coopsim sweep``) of a 1e5 s run that does not settle,
its resident memory sampled every second for ``--seconds`` of wall time, then stopped with SIGTERM.

    python benchmarks/record_memory.py [--command simulate|sweep] [--seconds 60] [--scenario paper_bar]

Prints the RSS [MB] of the process that runs the loop (simulate: the command; sweep: its worker, the largest child)
after 5 s (set-up done, the loop running) and at the end, their difference (the record's growth: the target is
≤ +50 MB over the first minute), the simulated time reached (read from the streamed record on disk), the bytes on
disk, and how the stop went (exit status, what was kept). The record streams into ``run.partial/`` as the run goes
(sim.record.stream), so memory holds one chunk per table whatever the duration.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_HERE = str(Path(__file__).resolve().parent)
sys.path[:] = [str(ROOT)] + [x for x in sys.path if str(Path(x or ".").resolve()) != _HERE]  # benchmarks/sim.py
# would shadow the sim package


def _rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return 0.0
    return 0.0


def _children(pid: int) -> list[int]:
    try:
        return [int(c) for c in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def _loop_pid(command: str, pid: int) -> int:
    """The process that runs the loop: the command itself, or the sweep's largest worker."""
    if command == "simulate":
        return pid
    kids = [c for c in _children(pid) for c in (c, *_children(c))]
    return max(kids, key=_rss_mb) if kids else pid


def _disk_bytes(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def _reached(folder: Path) -> float:
    """Simulated time [s] of the last row streamed into any run.partial/ under ``folder``."""
    from sim.record.stream import read_stream

    best = 0.0
    for partial in folder.rglob("run.partial"):
        try:
            back = read_stream(partial)
        except Exception:  # being written
            continue
        if len(back.rows["k"]):
            best = max(best, float(back.rows["k"][-1]) * float(back.meta["dt"]))
    return best


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--command", choices=("simulate", "sweep"), default="simulate")
    p.add_argument("--seconds", type=float, default=60.0, help="wall seconds to let it run (default 60)")
    p.add_argument("--scenario", default="paper_bar")
    args = p.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="coopsim_memory_"))
    out = tmp / "out"
    if args.command == "simulate":
        cmd = ["simulate", "--scenario", args.scenario, "--duration", "1e5", "--no-settle-stop", "--quiet",
               "--out", str(out)]
    else:
        sweep = tmp / "long.toml"
        sweep.write_text(f'name = "long"\nscenario = "{args.scenario}"\npreset = "fast"\ngains = ["relaxed"]\n'
                         'ics = [0, 1]\nduration = 1e5\n\n[overrides]\n"run.stop_when_settled" = false\n')
        cmd = ["sweep", str(sweep), "--out", str(out), "--jobs", "2"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    t0 = time.monotonic()
    process = subprocess.Popen([sys.executable, "-m", "experiments.cli", *cmd], cwd=tmp, env=env,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    samples: list[tuple[float, float]] = []
    while time.monotonic() - t0 < args.seconds and process.poll() is None:
        time.sleep(1.0)
        samples.append((time.monotonic() - t0, _rss_mb(_loop_pid(args.command, process.pid))))
    reached, disk = _reached(out), _disk_bytes(out) if out.exists() else 0
    stop0 = time.monotonic()
    process.send_signal(signal.SIGTERM)
    try:
        _, err = process.communicate(timeout=600)
    except subprocess.TimeoutExpired:
        process.kill()
        _, err = process.communicate()
    stopped = time.monotonic() - stop0
    at5 = next((rss for t, rss in samples if t >= 5.0), samples[0][1] if samples else 0.0)
    end = samples[-1][1] if samples else 0.0
    print(f"coopsim {args.command}, {args.scenario}, duration 1e5 s, no settle stop; {os.cpu_count()} cores, 1-min "
          f"load {os.getloadavg()[0]:.2f}")
    print(f"RSS of the loop's process: {at5:.0f} MB after 5 s, {end:.0f} MB after {samples[-1][0] if samples else 0:.0f} "
          f"s, growth {end - at5:+.1f} MB (peak {max(r for _, r in samples) if samples else 0:.0f} MB)")
    print("RSS every 10 s [MB]: " + ", ".join(f"{rss:.0f}" for t, rss in samples[9::10]))
    print(f"simulated when stopped: {reached:.0f} s; streamed to disk: {disk / 1e6:.1f} MB "
          f"({disk / max(reached, 1e-9) / 1e3:.1f} kB per simulated second)")
    print(f"SIGTERM: exit {process.returncode} after {stopped:.1f} s; last lines: "
          f"{' | '.join(err.strip().splitlines()[-2:])}")
    shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
