"""A pytest plugin: guard a controller's internal forces against a stored baseline.

Installed with coopsim (entry point ``pytest11``: ``coopsim = experiments.force_regression``), it gives every test
the fixture ``internal_force_regression``. It sits in the top layer, beside the commands, because a check runs a
scenario with a design from the design cache (:mod:`experiments.design`, :mod:`sim.loop`); pytest loading it imports
only pytest and numpy. Built on pytest-regressions (``pip install 'coopsim[test]'``): the baseline is one ``.npz``
file in the test module's data folder (``test_<module>/<test name>.npz``, pytest-regressions' ``ndarrays_regression``
convention), written on the first run (which fails, saying so) and rewritten by ``pytest --force-regen``. A user's
test file that guards their controller::

    # tests/test_my_controller_forces.py
    def test_relaxed_squeezes_as_before(internal_force_regression):
        internal_force_regression.check("paper_bar", "relaxed", duration=2.0)

    def test_lqr_three_arms(internal_force_regression):
        run = internal_force_regression.check("three_arm_plate", "lqr", duration=2.0, ic=1)
        assert run.metrics["peak_axial_force"] < 40.0     # and any check of your own on the run

What is compared (see :meth:`InternalForceRegression.check`): the internal force along every rigid edge from the
wrist sensors (the record's ``f_axial``, + = stretch), resampled to :data:`TRACE_RATE_HZ` by linear interpolation
(keys ``t`` and ``f_axial_edge_<k>``), and the run's headline metrics (peak and RMS force along the edges over every
1 ms step, the formation error, the final distance to the goal). Default tolerances scale with the stored baseline
(:data:`DEFAULT_FRACTION` of each signal's size: a trace's largest |force|, a metric's own value, with a floor of
:data:`FLOOR_N` N or :data:`FLOOR_M` m), so that a small signal — a free formation's 0.2 mN — is guarded as tightly
as a large one; the same run on another CPU need not be bit-identical (MuJoCo is bit-exact only within one version
and machine type; a design from an iterative optimiser may stop a few iterations apart): pass your own to ``check``
where 3 % is too tight or too loose for your controller.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

TRACE_RATE_HZ = 50.0
"""The rate [1/s] the per-edge force trace is resampled to before it is compared."""
DEFAULT_FRACTION = 0.03
"""A default tolerance ÷ the stored signal's size (a trace's largest |value|, a metric's |value|)."""
FLOOR_N, FLOOR_M = 1e-6, 1e-9
"""The smallest default tolerances [N], [m]: what rounding moves in a signal that is zero."""
METRICS = {"peak_axial_force": FLOOR_N, "rms_axial_force": FLOOR_N, "max_formation_error": FLOOR_M,
           "final_goal_error": FLOOR_M}
"""The headline metrics compared (forces from the wrist sensors at every 1 ms step) → their tolerance's floor."""


def scale_tolerances(stored: dict[str, np.ndarray] | None) -> dict[str, dict]:
    """The default tolerances for a baseline ``stored`` (key → array; None: no baseline yet, nothing to compare):
    atol = :data:`DEFAULT_FRACTION` × the largest |value| of each trace (``f_axial_edge_*``, [N]) and of each metric,
    at least its floor; rtol 0; ``t`` to 1e-9 s."""
    out: dict[str, dict] = {"t": {"atol": 1e-9, "rtol": 0.0}}
    for key, values in (stored or {}).items():
        if key == "t":
            continue
        floor = METRICS.get(key, FLOOR_N)
        size = float(np.max(np.abs(values))) if np.size(values) else 0.0
        out[key] = {"atol": max(DEFAULT_FRACTION * size, floor), "rtol": 0.0}
    return out


@dataclass(frozen=True, eq=False)
class RegressionRun:
    """One run as the fixture sees it: the record's times ``t`` (T,) [s] and internal force along each edge
    ``f_axial`` (T, E) [N], the headline ``metrics`` (:data:`METRICS` keys) and the run's ``summary`` (sim.summary)."""

    t: np.ndarray
    f_axial: np.ndarray
    metrics: dict[str, float]
    summary: dict[str, Any]


def _run(scenario, controller, duration: float, ic: int) -> RegressionRun:
    """Run ``controller`` (a design gain's or a built-in's name, ``file.py:Class`` / ``module:Class``, a
    ``ControllerSpec`` or a TeamController object) in ``scenario`` (a name, a TOML path or a
    :class:`coopsim.scenario.Scenario`) for ``duration`` [s] from initial condition ``ic``, without stopping when
    settled; the scenario's design from the design cache (designed there if missing). The engine is imported here,
    when a test asks for a run, not when pytest loads the plugin."""
    from coopsim.scenario import Scenario, load_scenario
    from experiments.design import find_cached_design_dir, obtain_design
    from sim.loop import run_simulation

    scenario = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    design_config = scenario.design_config()
    design, _ = obtain_design(design_config, find_cached_design_dir(design_config))
    result = run_simulation(design, scenario, controller=controller, ic=ic, duration=duration,
                            stop_when_settled=False)
    if result.failed:
        pytest.fail(f"{scenario.name}/{result.controller}/ic{ic}: the run stopped abnormally ({result.stop_reason}) at "
                    f"t = {result.summary['sim_time']:.3f} s", pytrace=False)
    s = result.summary
    metrics = {
        "peak_axial_force": s["peak_axial_force"] if s["has_object"] else float(np.abs(result.record.f_axial).max()),
        "rms_axial_force": s["rms_axial_force"] if s["has_object"]
        else float(np.sqrt(np.mean(result.record.f_axial**2))),
        "max_formation_error": s["max_formation_error"],
        "final_goal_error": max(s["final_goal_error"]),
    }
    return RegressionRun(t=result.record.t, f_axial=result.record.f_axial, metrics=metrics, summary=s)


def resample_trace(t: np.ndarray, f: np.ndarray, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """``f`` (T, E) at times ``t`` (T,) [s] on the grid k / rate_hz, k = 0 … ⌊t_end · rate⌋ (linear
    interpolation per edge): (grid (K,), values (K, E))."""
    t = np.asarray(t, float)
    grid = np.arange(int(np.floor(t[-1] * rate_hz + 1e-9)) + 1) / rate_hz
    f = np.asarray(f, float).reshape(len(t), -1)
    return grid, np.stack([np.interp(grid, t, f[:, k]) for k in range(f.shape[1])], axis=1)


class InternalForceRegression:
    """The fixture's object: :meth:`check` runs and compares (through pytest-regressions' ``ndarrays_regression``)."""

    def __init__(self, ndarrays_regression) -> None:
        self._regression = ndarrays_regression

    def _stored(self, basename: str | None) -> dict[str, np.ndarray] | None:
        """The baseline this check compares with (the file pytest-regressions reads: the test's data folder,
        ``<basename>.npz``), or None before it is written."""
        from pytest_regressions.common import resolve_check_paths

        reg = self._regression
        paths = resolve_check_paths(datadir=reg.datadir, original_datadir=reg.original_datadir, request=reg.request,
                                    extension=".npz", basename=basename)
        stored = Path(paths.expected)
        if not stored.is_file():
            return None
        with np.load(stored) as data:
            return {k: data[k] for k in data.files}

    def check(self, scenario, controller: str = "relaxed", duration: float = 2.0, *, ic: int = 0,
              rate_hz: float = TRACE_RATE_HZ, basename: str | None = None, trace_tolerance: dict | None = None,
              metric_tolerances: dict[str, dict] | None = None) -> RegressionRun:
        """Run ``controller`` in ``scenario`` for ``duration`` [s] from ``ic`` and compare its force trace along
        every edge (resampled to ``rate_hz``) and its headline metrics with the stored baseline ``basename``
        (default: the test's name); return the run. Fails on a difference beyond the tolerances (trace:
        ``trace_tolerance``, metrics: ``metric_tolerances`` (key → np.isclose's atol, rtol); by default scaled to
        the stored baseline, :func:`scale_tolerances`), on a missing baseline (written now) and with
        ``--force-regen`` (rewritten)."""
        run = _run(scenario, controller, duration, ic)
        grid, trace = resample_trace(run.t, run.f_axial, rate_hz)
        data: dict[str, np.ndarray] = {"t": grid}
        for k in range(trace.shape[1]):
            data[f"f_axial_edge_{k}"] = trace[:, k]
        for key, value in run.metrics.items():
            data[key] = np.asarray(value, float)
        tolerances = scale_tolerances(self._stored(basename))
        for key in data:
            if trace_tolerance is not None and key.startswith("f_axial_edge_"):
                tolerances[key] = dict(trace_tolerance)
            elif metric_tolerances is not None and key in metric_tolerances:
                tolerances[key] = dict(metric_tolerances[key])
        self._regression.check(data, basename=basename, tolerances=tolerances)
        return run


@pytest.fixture
def internal_force_regression(request) -> InternalForceRegression:
    """Run a scenario with a controller and check its internal forces against a stored baseline (see
    :mod:`experiments.force_regression`)."""
    try:
        regression = request.getfixturevalue("ndarrays_regression")
    except pytest.FixtureLookupError as exc:
        raise pytest.UsageError("internal_force_regression needs pytest-regressions (its ndarrays_regression "
                                "fixture): pip install 'coopsim[test]' or pip install pytest-regressions") from exc
    return InternalForceRegression(regression)
