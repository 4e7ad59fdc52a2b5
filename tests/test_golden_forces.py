"""Golden internal forces of every built-in scenario under the designed gains, on the project's own pytest plugin
(the ``internal_force_regression`` fixture users guard their controllers with).

Each case runs 2 s from initial condition 0 (the squeeze builds up from the start: the LQR's reaches ~5 N on the
paper's bar by then) and compares the force along every rigid edge, resampled to 50 Hz, and the headline metrics
with ``tests/test_golden_forces/<case>.npz``, each within a tolerance scaled to the stored signal
(:func:`golden_tolerances`). Regenerate on purpose only: ``pytest tests/test_golden_forces.py --force-regen``, then
say why in the commit message.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coopsim.scenario import SCENARIOS

GOLDEN = Path(__file__).with_suffix("")
CASES = [(name, gain) for name in SCENARIOS for gain in ("relaxed", "lqr")]
EDGE = "f_axial_edge_"
"""The prefix of the per-edge force traces' keys in a golden file (the others: ``t`` and the headline metrics)."""

# Each signal may move by a fraction of its size: the forces along the edges (each trace, and their RMS) by a fraction
# of the case's force scale F, the stored traces' largest |value| (an RMS moves by at most its samples' largest
# change), the peak force and the lengths by a fraction of their own value. Measured (every case, 2 s): the stored
# goldens and this machine (AMD EPYC: numpy's AVX-512 loops, OpenBLAS's Haswell kernels) against the same runs under
# NPY_DISABLE_CPU_FEATURES="X86_V4 AVX512_ICL" OPENBLAS_CORETYPE=Sandybridge and under
# NPY_DISABLE_CPU_FEATURES="X86_V3 X86_V4 AVX512_ICL" OPENBLAS_CORETYPE=Prescott (numba's kernels gave the same bits
# under NUMBA_CPU_NAME=generic: numpy and OpenBLAS move the numbers).
# - The relaxed gain is a BFGS optimum: a rounding difference changes its iterations (three_arm_plate: 371 against
#   346 between the Haswell and Sandybridge kernels) and its entries by up to 7e-4. Its largest changes, trace / RMS
#   (of F), peak, formation error, goal error: 0.66 %, 0.14 %, 0.084 %, 0.031 %, 0.023 % (four_arm_plate and
#   three_arm_plate). Between CPUs alone: 0.22 %, 0.016 %, 0.049 %, 0.029 %, 0.006 %; the stored goldens sit further
#   away, made by an earlier design code: another rounding change, as a CPU could make. The fractions: 10x the largest.
# - The LQR gain is a Riccati solution: it moves by 3e-12, its signals by at most 4e-10 of their size. 1e-6 leaves
#   2500x that (a change of the physics, the impedance layer or the controller moves them by far more).
FRACTION = {
    "relaxed": {"trace": 0.07, "rms_axial_force": 0.015, "peak_axial_force": 0.01, "max_formation_error": 0.004,
                "final_goal_error": 0.003},
    "lqr": dict.fromkeys(("trace", "rms_axial_force", "peak_axial_force", "max_formation_error",
                          "final_goal_error"), 1e-6),
}
OF_FORCE_SCALE = ("trace", "rms_axial_force")
"""The signals whose size is the case's force scale F, not their own value."""
FLOOR = 1e-12
"""The absolute tolerance every signal has at least [N or m]: a signal that is exactly zero would otherwise have to
be bit-identical; rounding moves the smallest stored signals (the free scene's ~1e-5 N) by at most 9e-15."""


def golden_tolerances(stored: dict[str, np.ndarray], gain: str) -> tuple[dict, dict[str, dict]]:
    """The plugin's ``trace_tolerance`` and ``metric_tolerances`` for a golden file's arrays ``stored`` of the gain
    ``gain``: an absolute tolerance of :data:`FRACTION` x the signal's size (:data:`OF_FORCE_SCALE`) +
    :data:`FLOOR`, none relative."""
    fraction = FRACTION[gain]
    force_scale = max(float(np.abs(v).max()) for k, v in stored.items() if k.startswith(EDGE))

    def tolerance(kind: str, size: float) -> dict:
        return {"atol": fraction[kind] * size + FLOOR, "rtol": 0.0}

    metrics = {k: tolerance(k, force_scale if k in OF_FORCE_SCALE else abs(float(v)))
               for k, v in stored.items() if k != "t" and not k.startswith(EDGE)}
    return tolerance("trace", force_scale), metrics


def _stored(case: str) -> dict[str, np.ndarray] | None:
    path = GOLDEN / f"{case}.npz"
    if not path.is_file():
        return None  # a new case: the plugin writes its golden file and fails, saying so
    with np.load(path) as data:
        return dict(data)


@pytest.mark.parametrize(("scenario", "gain"), CASES, ids=[f"{s}-{g}" for s, g in CASES])
def test_internal_forces_are_the_golden_ones(internal_force_regression, scenario, gain):
    case = f"{scenario}_{gain}"
    stored = _stored(case)
    trace, metrics = golden_tolerances(stored, gain) if stored is not None else (None, None)
    run = internal_force_regression.check(scenario, gain, duration=2.0, basename=case, trace_tolerance=trace,
                                          metric_tolerances=metrics)
    assert run.summary["stop_reason"] == "duration"


@pytest.mark.parametrize(("scenario", "gain"), [("paper_free", "relaxed"), ("paper_bar", "lqr")])
def test_a_golden_moved_by_three_tolerances_fails(internal_force_regression, lazy_datadir, request, scenario, gain):
    """Each tolerance above can fail: every stored signal but the time moved by 3x its tolerance, in this test's
    temporary copy of the golden file, is named in the failure (a free scene's traces of 0.2 mN under the relaxed
    gain, and a bar's 19 μm formation error under the LQR)."""
    if request.config.getoption("force_regen"):
        # under regeneration the fixture writes what it is given into the real golden file: this test's moved
        # copy would replace the golden, so it does not run then (regeneration compares nothing anyway)
        pytest.skip("--force-regen rewrites the golden files: nothing is compared, and the moved copy must not be "
                    "written over the real golden")
    case = f"{scenario}_{gain}"
    stored = _stored(case)
    trace, metrics = golden_tolerances(stored, gain)
    moved = {k: v + 3.0 * (trace if k.startswith(EDGE) else metrics[k])["atol"] for k, v in stored.items() if k != "t"}
    np.savez(lazy_datadir / f"{case}.npz", t=stored["t"], **moved)  # the copy the comparison reads
    with pytest.raises(AssertionError) as failure:
        internal_force_regression.check(scenario, gain, duration=2.0, basename=case, trace_tolerance=trace,
                                        metric_tolerances=metrics)
    assert [k for k in moved if f"\n{k}:\n" not in str(failure.value)] == []  # each its own section
