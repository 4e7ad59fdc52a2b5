"""A plate of any valid mass builds: a thin plate's C = A + B sits on MuJoCo's A + B >= C check, which rounding used
to tip over (issue 22: 5.0 and 7.5 kg of the three-arm plate were refused)."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from coopsim.errors import ConfigError
from models import build
from models import inertia as inertia_lib
from models.inertia import is_accepted_by_mujoco
from models.layout import BUILT_IN_LAYOUTS, ObjectSpec

MASSES = np.round(np.arange(0.2, 12.01, 0.2), 1)
"""[kg]; before the fix 18 of these 60 failed for the three-arm plate and 40 for the four-arm one."""


def _corners_in_object_frame(layout) -> np.ndarray:
    """The grip points in the plate's frame (origin at grip 1, x towards grip 2), as the builder places them."""
    grips = np.asarray(layout.grips)
    delta = grips[1] - grips[0]
    return (grips - grips[0]) @ build.rotation_z(np.arctan2(delta[1], delta[0]))


def _thin_plate_moments(layout, mass: float) -> np.ndarray:
    return np.sort(np.linalg.eigvalsh(inertia_lib.compute_polygon_inertia(_corners_in_object_frame(layout), mass)[1]))


@pytest.mark.parametrize("scenario", ["three_arm_plate", "four_arm_plate"])
def test_every_plate_mass_builds_a_scene_mujoco_loads(scenario: str) -> None:
    refused = []
    for mass in MASSES:
        layout = dataclasses.replace(BUILT_IN_LAYOUTS[scenario], obj=ObjectSpec("plate", float(mass)))
        try:
            model = mujoco.MjModel.from_xml_string(build.build_scene_xml(layout))
        except ValueError as exc:
            refused.append((float(mass), str(exc).splitlines()[0]))
            continue
        body = model.body("plate").id
        assert model.body_mass[body] == pytest.approx(mass, rel=1e-12)
        # what MuJoCo holds is the thin plate's principal moments to the file's six digits (and the added δ)
        np.testing.assert_allclose(np.sort(model.body_inertia[body]), _thin_plate_moments(layout, mass),
                                   rtol=2e-5)
        moments = np.sort(model.body_inertia[body])
        assert moments[0] + moments[1] >= moments[2]
    assert not refused, f"{len(refused)} of {len(MASSES)} masses refused: {refused[:4]}"


def _rotated(moments) -> np.ndarray:
    """The tensor with principal ``moments`` (3,) [kg·m²] about axes turned off the body's: its six entries are all
    set, so MuJoCo's eigen-decomposition (and its rounding) is part of every check."""
    rotation = build.rotation_z(0.3) @ np.array([[1.0, 0.0, 0.0], [0.0, np.cos(0.5), -np.sin(0.5)],
                                                   [0.0, np.sin(0.5), np.cos(0.5)]])
    return rotation @ np.diag(moments) @ rotation.T


def test_an_accepted_inertia_is_returned_unchanged() -> None:
    # A + B - C = 0.2 of moments near 0.4: no rounding of the rotation, MuJoCo's eigen-decomposition or its 6-digit
    # writer comes near the edge, on any CPU
    inertia = _rotated([0.3, 0.4, 0.5])
    assert is_accepted_by_mujoco(2.0, np.zeros(3), inertia)
    # the library promises bit-identity for a tensor that builds (the committed scenes stay byte-identical)
    np.testing.assert_array_equal(inertia_lib.make_inertia_acceptable(2.0, np.zeros(3), inertia), inertia)


def test_a_refused_inertia_gets_the_smallest_delta_of_the_series_that_builds() -> None:
    # C - A - B = 6e-5 = 1.8e-4 of the mean moment tr/3, between the series' tr/3 · 2⁻¹³ (too small by 2e-5) and
    # tr/3 · 2⁻¹² (a margin of 2e-5): both far from the rounding of the rotation (1e-16) and of the 6-digit MJCF
    # writer (5e-7 per moment), so the expected step does not depend on the CPU
    moments = np.array([0.25, 0.25, 0.50006])
    inertia = _rotated(moments)
    assert not is_accepted_by_mujoco(2.0, np.zeros(3), inertia)
    balanced = inertia_lib.make_inertia_acceptable(2.0, np.zeros(3), inertia)
    assert is_accepted_by_mujoco(2.0, np.zeros(3), balanced)
    delta = moments.sum() / 3.0 * 2.0**-12
    # δ·I added to a tensor of entries <= 0.5: a few roundings of 0.5 (1e-16 each), far below δ (8e-5)
    np.testing.assert_allclose(balanced, inertia + delta * np.eye(3), rtol=0, atol=1e-15)
    assert not is_accepted_by_mujoco(2.0, np.zeros(3), inertia + 0.5 * delta * np.eye(3))  # the step before is refused


def test_an_unphysical_inertia_is_refused_with_the_check_it_fails() -> None:
    # C - A - B = 1 of a mean moment 5/3: the series' largest δ (tr/3 · 2⁻¹⁰) cannot close it
    with pytest.raises(ConfigError, match=r"A \+ B >= C"):
        inertia_lib.make_inertia_acceptable(2.0, np.zeros(3), _rotated([1.0, 1.0, 3.0]))


@pytest.mark.parametrize("mass", [3.0, 5.0])
def test_a_thin_plate_inertia_builds_within_1e_9_of_its_moments(mass: float) -> None:
    """Issue 22's case: C = A + B exactly in theory, so whether MuJoCo takes the computed tensor as it is depends on
    rounding (5 kg was refused on one CPU and accepted on another); either way the result builds and differs from it
    by δ·I at most 1e-9 of the trace."""
    com, inertia = inertia_lib.compute_polygon_inertia(_corners_in_object_frame(BUILT_IN_LAYOUTS["three_arm_plate"]),
                                                       mass)
    balanced = inertia_lib.make_inertia_acceptable(mass, com, inertia)
    assert is_accepted_by_mujoco(mass, com, balanced)
    delta = np.trace(balanced - inertia) / 3.0
    assert 0.0 <= delta <= 1e-9 * np.trace(inertia)
    # only δ·I is added: the rest is the input to its last bit but for the rounding of adding δ (entries <= 0.5)
    np.testing.assert_allclose(balanced - delta * np.eye(3), inertia, rtol=0, atol=1e-15)


def test_simulate_runs_a_scenario_file_with_a_5_kg_plate(tmp_path, capsys, monkeypatch) -> None:
    """The CLI case of issue 22 (``base = "three_arm_plate"``, ``object.mass = 5.0``: exit 1 with a traceback)."""
    import tempfile

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))  # a fresh scene cache: this scene is built here
    from controller.io import save_design
    from controller.pipeline import run_design
    from coopsim.scenario import load_scenario
    from experiments.simulate import main as simulate
    from sim.record.npz import load_run_npz

    path = tmp_path / "plate5.toml"
    path.write_text('base = "three_arm_plate"\n[object]\nmass = 5.0\n')
    # a short design is enough here (any stabilising gain runs); the full one is the README test's
    config = dataclasses.replace(load_scenario(path).design_config("fast"), max_iterations=3)
    save_design(tmp_path / "design.npz", run_design(config).to_design())
    out = tmp_path / "run"
    rc = simulate(["--scenario", str(path), "--design", str(tmp_path / "design.npz"), "--gain", "relaxed",
                   "--duration", "0.5", "--out", str(out), "--quiet"])
    assert rc == 0, capsys.readouterr().err
    record = load_run_npz(out / "run.npz")
    assert record.f_int.shape == (51, 3, 3) and np.isfinite(record.f_axial).all()
