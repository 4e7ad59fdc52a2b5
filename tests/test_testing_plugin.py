"""experiments.force_regression, the pytest plugin: a user's test file guarding a controller's internal forces, run
by pytest in pytest (pytester): the first run writes the baseline, the second passes, a perturbed baseline fails,
--force-regen rewrites it."""

from __future__ import annotations

import importlib
import tomllib
from importlib import metadata
from pathlib import Path

import numpy as np

import experiments.design  # noqa: F401  (imported here, before pytester's in-process runs: they drop the modules
import sim.loop  # noqa: F401              a run imports, and numpy's C extensions cannot be loaded twice)
from experiments.force_regression import resample_trace

pytest_plugins = ["pytester"]
PLUGIN = "experiments.force_regression"

USER_TEST = """
def test_relaxed_forces(internal_force_regression):
    run = internal_force_regression.check("paper_bar", "relaxed", duration=1.0)
    assert run.f_axial.shape[1] == 1
"""


def _plugin_args() -> list[str]:
    """``-p experiments.force_regression`` unless the installed package already registers it (entry point
    ``pytest11``)."""
    installed = any(ep.value == PLUGIN for ep in metadata.entry_points(group="pytest11"))
    return [] if installed else ["-p", PLUGIN]


def test_the_entry_point_names_the_plugin():
    """pyproject's ``pytest11`` entry point is this module, and it holds the fixture (a stale entry point would
    break every pytest session where coopsim is installed)."""
    pyproject = tomllib.loads((Path(__file__).resolve().parents[1] / "pyproject.toml").read_text())
    assert pyproject["project"]["entry-points"]["pytest11"] == {"coopsim": PLUGIN}
    assert callable(getattr(importlib.import_module(PLUGIN), "internal_force_regression", None))


def test_a_users_baseline_is_written_checked_and_regenerated(pytester):
    pytester.makepyfile(test_user=USER_TEST)
    args = [*_plugin_args(), "-p", "no:cacheprovider", "-q", "-W", "ignore::pytest.PytestAssertRewriteWarning"]
    first = pytester.runpytest(*args)
    first.assert_outcomes(failed=1)  # pytest-regressions: no baseline yet, it writes one and fails
    stored = pytester.path / "test_user" / "test_relaxed_forces.npz"
    assert stored.is_file()
    with np.load(stored) as data:
        values = dict(data)
    from experiments.force_regression import METRICS

    assert set(values) == {"t", "f_axial_edge_0", *METRICS}  # the trace of the bar's one edge and every metric
    np.testing.assert_allclose(values["t"], np.arange(51) / 50.0)
    assert values["peak_axial_force"] > 0.1  # the start-up spike of the relaxed gain's first second

    pytester.runpytest(*args).assert_outcomes(passed=1)  # same run, same numbers

    # a trace 0.2 N off in one sample (4× the absolute tolerance) fails, naming the key
    values["f_axial_edge_0"][25] += 0.2
    np.savez_compressed(stored, **values)
    perturbed = pytester.runpytest(*args)
    perturbed.assert_outcomes(failed=1)
    perturbed.stdout.fnmatch_lines(["*f_axial_edge_0*"])

    # a metric off by 10 % fails too
    values["f_axial_edge_0"][25] -= 0.2
    values["peak_axial_force"] = values["peak_axial_force"] * 1.1
    np.savez_compressed(stored, **values)
    pytester.runpytest(*args).assert_outcomes(failed=1)

    # --force-regen rewrites it (and fails once, as pytest-regressions does); then it passes again
    pytester.runpytest(*args, "--force-regen").assert_outcomes(failed=1)
    pytester.runpytest(*args).assert_outcomes(passed=1)


def test_resampling_interpolates_each_edge():
    t = np.array([0.0, 0.01, 0.02, 0.03, 0.045])
    f = np.stack([10 * t, -t], axis=1)
    grid, values = resample_trace(t, f, 50.0)
    np.testing.assert_allclose(grid, [0.0, 0.02, 0.04])
    np.testing.assert_allclose(values, np.stack([10 * grid, -grid], axis=1), atol=1e-12)


def test_the_fixture_says_what_it_needs_without_pytest_regressions(pytester):
    pytester.makepyfile(test_user=USER_TEST)
    result = pytester.runpytest(*_plugin_args(), "-p", "no:regressions", "-p", "no:cacheprovider", "-q")
    result.stdout.fnmatch_lines(["*internal_force_regression needs pytest-regressions*"])
    assert result.ret != 0


def test_default_tolerances_scale_with_the_stored_signal():
    """3 % of each stored signal's size (a free formation's 0.2 mN trace is guarded to 6 µN, not to 0.05 N), with a
    floor for a signal that is zero; nothing stored yet: only the times' tolerance."""
    from experiments.force_regression import DEFAULT_FRACTION, FLOOR_M, scale_tolerances

    tol = scale_tolerances({"t": np.arange(3.0), "f_axial_edge_0": np.array([0.0, -2e-4, 1e-4]),
                            "peak_axial_force": np.array(2.0), "max_formation_error": np.array(0.0)})
    assert tol["f_axial_edge_0"] == {"atol": DEFAULT_FRACTION * 2e-4, "rtol": 0.0}
    assert tol["peak_axial_force"]["atol"] == DEFAULT_FRACTION * 2.0
    assert tol["max_formation_error"]["atol"] == FLOOR_M and tol["t"]["atol"] == 1e-9
    assert set(scale_tolerances(None)) == {"t"}
