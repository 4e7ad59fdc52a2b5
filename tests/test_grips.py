"""Grip points that coincide are refused where the team is described, naming ``team.grips`` (issue 22: a scenario
file with two equal grips ended in a MuJoCo traceback, or in a run that hit a joint limit)."""

from __future__ import annotations

import pytest

from coopsim.errors import ConfigError
from coopsim.scenario import apply_overrides, load_scenario
from experiments.simulate import main as simulate
from models.layout import SCENE_BAR, SceneLayout, make_triangle_layout


def test_coinciding_grips_are_refused_naming_both() -> None:
    grip = SCENE_BAR.grips[0]
    with pytest.raises(ConfigError, match=r"team.grips\[0\] = \[1.769, 2.08, 1.0\] and team.grips\[1\] = "
                                          r"\[1.769, 2.08, 1.0\] are 0 m apart; expected .* at least 0.05 m"):
        SceneLayout("x", SCENE_BAR.mounts, (grip, grip), SCENE_BAR.platform_home)
    three = make_triangle_layout()
    near = (three.grips[0], three.grips[1], (three.grips[1][0] + 0.03, three.grips[1][1], three.grips[1][2]))
    with pytest.raises(ConfigError, match=r"team.grips\[1\] = .* and team.grips\[2\] = .* are 0.03 m apart"):
        SceneLayout("y", three.mounts, near, three.platform_home, three.obj)


def test_grips_just_far_enough_apart_are_accepted() -> None:
    from models.layout import MIN_GRIP_SPACING

    g = SCENE_BAR.grips[0]
    apart = (g[0], g[1] - 1.001 * MIN_GRIP_SPACING, g[2])
    layout = SceneLayout("x", SCENE_BAR.mounts, (g, apart), SCENE_BAR.platform_home)
    assert layout.n_arms == 2


def test_an_override_that_joins_the_grips_names_the_field() -> None:
    with pytest.raises(ConfigError, match=r"team.grips\[0\] .* and team.grips\[1\]"):
        apply_overrides(load_scenario("paper_bar"), {"team.grips": [[1.769, 2.08, 1.0], [1.769, 2.08, 1.0]]})


@pytest.mark.parametrize("base", ["paper_bar", "paper_free"])
def test_simulate_exits_2_naming_team_grips(base, tmp_path, capsys) -> None:
    # before: paper_bar ended in exit 1 (MuJoCo: "fromto points too close in geom"), paper_free ran into a joint
    # limit (exit 3)
    path = tmp_path / "joined.toml"
    path.write_text(f'base = "{base}"\n[team]\ngrips = [[1.769, 2.08, 1.0], [1.769, 2.08, 1.0]]\n')
    rc = simulate(["--scenario", str(path), "--gain", "relaxed", "--duration", "1", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "team.grips[0]" in err and "0 m apart" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()
