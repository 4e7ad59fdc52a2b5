"""DesignConfig: paper defaults, the two presets of docs/presets.md, TOML files, validation in one place."""

import dataclasses
import re

import numpy as np
import pytest

from controller.config import (
    PAPER_GOAL,
    PAPER_IC_SHIFTS,
    PAPER_START,
    PRESETS,
    DesignConfig,
    load_config,
    preset,
)
from controller.design import BfgsSettings
from coopsim.errors import ConfigError, ShapeError


def test_defaults_are_the_paper_values():
    c = DesignConfig()
    assert (c.n_robots, c.imp_M, c.imp_D, c.imp_K) == (2, 10.0, 80.0, 120.0)
    assert (c.q_bar, c.Q, c.R, c.S) == (1000.0, 0.01, 20.0, 1.0)
    assert (c.baseline_Q, c.baseline_R) == (1.0, 1000.0)
    assert c.goal == PAPER_GOAL and c.start == PAPER_START and c.edges == ((0, 1),)
    assert 0 < c.c1 < c.c2 < 1


def test_presets_are_notes_section_6():
    fast, paper = preset("fast"), preset("paper")
    assert (fast.Q, fast.T, fast.margin) == (1.0, 20.0, 0.01)
    assert (paper.Q, paper.T, paper.margin) == (0.01, 45.0, 0.001)
    for c in (fast, paper):
        assert (c.q_bar, c.R, c.S, c.ic_shifts) == (1000.0, 20.0, 1.0, PAPER_IC_SHIFTS)
    with pytest.raises(ConfigError, match="unknown preset 'slow'; available presets: paper, fast"):
        preset("slow")
    with pytest.raises(TypeError):
        PRESETS["fast"] = paper  # the presets cannot be changed behind other callers' backs


def test_initial_conditions_shift_the_whole_formation():
    x0 = preset("fast").initial_conditions()
    assert x0.shape == (5, 18)
    np.testing.assert_array_equal(x0[0], PAPER_START)
    delta = (x0[1] - x0[0]).reshape(2, 9)
    np.testing.assert_allclose(delta, [[0.05, 0, 0, 0.05, 0, 0, 0, 0, 0]] * 2, atol=1e-15)
    pos = x0.reshape(5, 2, 9)[:, :, 3:6]
    np.testing.assert_allclose(np.linalg.norm(pos[:, 0] - pos[:, 1], axis=1), 0.56, atol=1e-12)


def test_every_field_is_documented_and_every_solver_default_comes_from_bfgs_settings():
    attributes = DesignConfig.__doc__.split("Attributes:")[1]
    for f in dataclasses.fields(DesignConfig):
        if f.name != "name":  # each field is listed as "name:" or "name," (units in brackets may follow)
            pattern = rf"(^|[\s.,]){f.name}( \[[^\]]*\])?[,:]"
            assert re.search(pattern, attributes, re.MULTILINE), (
                f"DesignConfig field {f.name} is not documented"
            )
    c = DesignConfig()
    for key in ("c1", "c2", "grad_rtol", "cost_rtol", "max_iterations", "max_time", "first_step"):
        assert getattr(c, key) == getattr(BfgsSettings(), key)
        assert getattr(c.bfgs_settings(), key) == getattr(c, key)
    assert c.bfgs_settings().margin == c.margin == 0.001


def test_toml_file_overrides_the_base(tmp_path):
    f = tmp_path / "d.toml"
    f.write_text(
        'preset = "paper"\nT = 30.0\nR = 5.0\nedges = [[1, 0]]\nimp_K = [[120, 0, 0], [0, 100, 0], [0, 0, 90]]\n'
    )
    c = load_config(f)
    assert (c.T, c.R, c.Q, c.margin, c.edges) == (30.0, 5.0, 0.01, 0.001, ((1, 0),))
    np.testing.assert_array_equal(c.build_model().imp_K, np.diag([120.0, 100.0, 90.0]))
    g = tmp_path / "e.toml"
    g.write_text("max_iterations = 7\n")
    assert load_config(g, base=preset("fast")) == dataclasses.replace(preset("fast"), max_iterations=7)


def test_unknown_toml_key_lists_the_valid_ones(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("horizon = 3.0\n")
    with pytest.raises(
        ConfigError,
        match=r"unknown configuration key\(s\) 'horizon'; valid keys: preset, n_robots, "
        r"imp_M, .*, T, ",
    ):
        load_config(f)
    f.write_text('preset = "medium"\n')
    with pytest.raises(ConfigError, match="unknown preset 'medium'"):
        load_config(f)
    f.write_text("T = [\n")
    with pytest.raises(ConfigError, match="is not valid TOML"):
        load_config(f)
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "missing.toml")


def test_every_bad_value_is_a_clear_error():
    base = preset("fast")

    def bad(**kw):
        return dataclasses.replace(base, **kw)

    for T in (0.0, -5.0):
        with pytest.raises(ConfigError, match=r"T must be > 0"):
            bad(T=T)
    with pytest.raises(ConfigError, match=r"impedance M must be symmetric;"):
        bad(imp_M=[[10, 1, 0], [0, 10, 0], [0, 0, 10]])
    with pytest.raises(ConfigError, match="impedance D must be symmetric positive definite"):
        bad(imp_D=[[80, 0, 0], [0, 0, 0], [0, 0, 80]])
    with pytest.raises(ConfigError, match="input weight R must be symmetric positive definite"):
        bad(R=-20.0)
    with pytest.raises(ConfigError, match="state weight Q must be symmetric positive semi-definite"):
        bad(Q=-1.0)
    with pytest.raises(ConfigError, match="terminal weight S must be symmetric positive semi-definite"):
        bad(S=np.diag([-1.0] * 18))
    with pytest.raises(ShapeError, match=r"state weight Q: expected shape \(18, 18\) but received \(3, 3\)"):
        bad(Q=np.eye(3))
    with pytest.raises(ConfigError, match="edge \\(0, 5\\) refers to robot 5, which does not exist"):
        bad(edges=((0, 5),))
    start = list(PAPER_START)
    start[0] += 0.1
    with pytest.raises(ConfigError, match="breaks Assumption 2"):
        bad(start=tuple(start))
    with pytest.raises(ConfigError, match="0 < c1 < c2 < 1"):
        bad(c1=0.5, c2=0.5)
    with pytest.raises(ConfigError, match=r"margin σ \[1/s\] must be >= 0; received -0\.01"):
        bad(margin=-0.01)
    with pytest.raises(ConfigError, match="give a 27-vector for N = 3"):
        DesignConfig(n_robots=3)
    with pytest.raises(ConfigError, match=r"ic_shifts: expected shape \(S, 3\)"):
        bad(ic_shifts=((0.0, 0.0),))
    with pytest.raises(ConfigError, match="baseline_R must be symmetric positive definite"):
        bad(baseline_R=0.0)


def test_a_directory_or_an_unreadable_file_is_a_clear_error(tmp_path):
    with pytest.raises(ConfigError, match=r"configuration file '.*' is a directory; expected a TOML file"):
        load_config(tmp_path)
    f = tmp_path / "binary.toml"
    f.write_bytes(b"\xff\xfe\x00T = 1")
    with pytest.raises(ConfigError, match="is not valid TOML"):
        load_config(f)
    f.write_text("T = { a = 1 }\n")  # a table where a number belongs
    with pytest.raises(ConfigError, match=r"configuration file '.*binary.toml': "):
        load_config(f)


def test_changing_n_robots_needs_start_and_goal_for_that_many(tmp_path):
    f = tmp_path / "three.toml"
    f.write_text("n_robots = 3\n")
    with pytest.raises(ShapeError, match=re.escape(
            "three.toml': goal: expected shape (27,) (9 values [ξ_d, ξ, ξ̇] per robot, n_robots = 3) but received "
            "(18,); a configuration that changes n_robots must also give start and goal")):
        load_config(f)
    with pytest.raises(ShapeError, match=r"start: expected shape \(27,\)"):
        dataclasses.replace(preset("fast"), n_robots=3, goal=tuple(range(27)))
    with pytest.raises(ShapeError, match=r"goal: expected shape \(18,\) .* but received \(2, 9\)"):
        dataclasses.replace(preset("fast"), goal=np.reshape(preset("fast").goal, (2, 9)))
    with pytest.raises(ConfigError, match="the paper's goal is for 2 robots; give a 27-vector for N = 3"):
        DesignConfig(n_robots=3)
