"""The two example scripts run (short) and say what they should: the relaxed gain squeezes less."""

from __future__ import annotations

import importlib.util
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_design_and_simulate_writes_its_figure(tmp_path):
    out = tmp_path / "force.png"
    summaries = _load("design_and_simulate").main(["--scenario", "three_arm_plate", "--duration", "4",
                                                   "--out", str(out)])
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert set(summaries) == {"relaxed", "lqr"}
    assert summaries["lqr"]["rms_axial_force"] > 5 * summaries["relaxed"]["rms_axial_force"]


def test_custom_scenario_compares_the_gains():
    out = _load("custom_scenario").main(["--mass", "4.0", "--duration", "5"])
    assert out["lqr"]["rms_axial_force"] > 3 * out["relaxed"]["rms_axial_force"]
    assert out["relaxed"]["peak_axial_force_true"] is not None
