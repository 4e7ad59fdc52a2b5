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
1 ms step, the formation error, the final distance to the goal). Tolerances (:data:`TRACE_TOLERANCE`,
:data:`FORCE_TOLERANCE`, :data:`LENGTH_TOLERANCE`): 3 % relative plus 0.05 N or 1 mm absolute — the same run on
another CPU need not be bit-identical (MuJoCo is bit-exact only within one version and machine type); pass your own
to ``check``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

TRACE_RATE_HZ = 50.0
"""The rate [1/s] the per-edge force trace is resampled to before it is compared."""
TRACE_TOLERANCE = {"atol": 0.05, "rtol": 0.03}
"""np.isclose tolerances of every trace sample [N]."""
FORCE_TOLERANCE = {"atol": 0.05, "rtol": 0.03}
"""np.isclose tolerances of the force metrics [N]."""
LENGTH_TOLERANCE = {"atol": 1e-3, "rtol": 0.03}
"""np.isclose tolerances of the length metrics [m]."""
METRICS = {
    "peak_axial_force": FORCE_TOLERANCE,
    "rms_axial_force": FORCE_TOLERANCE,
    "max_formation_error": LENGTH_TOLERANCE,
    "final_goal_error": LENGTH_TOLERANCE,
}
"""The headline metrics compared, with their tolerances (forces from the wrist sensors at every 1 ms step)."""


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

    def check(self, scenario, controller: str = "relaxed", duration: float = 2.0, *, ic: int = 0,
              rate_hz: float = TRACE_RATE_HZ, basename: str | None = None, trace_tolerance: dict | None = None,
              metric_tolerances: dict[str, dict] | None = None) -> RegressionRun:
        """Run ``controller`` in ``scenario`` for ``duration`` [s] from ``ic`` and compare its force trace along
        every edge (resampled to ``rate_hz``) and its headline metrics with the stored baseline ``basename``
        (default: the test's name); return the run. Fails on a difference beyond the tolerances (trace:
        ``trace_tolerance``, default :data:`TRACE_TOLERANCE`; metrics: ``metric_tolerances``, default
        :data:`METRICS`), on a missing baseline (written now) and with ``--force-regen`` (rewritten)."""
        run = _run(scenario, controller, duration, ic)
        grid, trace = resample_trace(run.t, run.f_axial, rate_hz)
        data: dict[str, np.ndarray] = {"t": grid}
        tolerances: dict[str, dict] = {"t": {"atol": 1e-9, "rtol": 0.0}}
        for k in range(trace.shape[1]):
            data[f"f_axial_edge_{k}"] = trace[:, k]
            tolerances[f"f_axial_edge_{k}"] = dict(trace_tolerance or TRACE_TOLERANCE)
        metric_tolerances = {**METRICS, **(metric_tolerances or {})}
        for key, value in run.metrics.items():
            data[key] = np.asarray(value, float)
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
