"""design.npz: round trip, missing keys listed, wrong shapes named with expected vs received."""

import numpy as np
import pytest

from controller.io import DESIGN_KEYS, Design, load_design, save_design
from controller.model import build_team_model
from coopsim.errors import ConfigError, ShapeError


def _design(N=2):
    m = build_team_model(10 * np.eye(3), 80 * np.eye(3), 120 * np.eye(3), N)
    rng = np.random.default_rng(0)
    return Design(
        K=rng.standard_normal((6 * N, 9 * N)),
        K_lqr=rng.standard_normal((6 * N, 9 * N)),
        A=m.A,
        B=m.B,
        x_e=np.zeros(9 * N),
        x0=np.ones((5, 9 * N)),
        edges=np.array([[0, 1]]),
        cost_history=np.array([3.0, 2.0]),
        imp_M=m.imp_M,
        imp_D=m.imp_D,
        imp_K=m.imp_K,
        T=20.0,
        n_robots=N,
    )


def test_round_trip(tmp_path):
    d = _design(3)
    save_design(tmp_path / "design.npz", d)
    e = load_design(tmp_path)  # a directory holding design.npz is accepted
    for k in DESIGN_KEYS:
        np.testing.assert_array_equal(getattr(e, k), getattr(d, k))
    assert (e.T, e.n_robots, e.edges.dtype) == (20.0, 3, np.int64)
    with np.load(tmp_path / "design.npz") as raw:
        assert sorted(raw.files) == sorted(DESIGN_KEYS)
    assert not list(tmp_path.glob(".*tmp*"))  # the atomic writer left no temporary behind


def test_missing_keys_are_listed(tmp_path):
    d = _design()
    arrays = {k: np.asarray(getattr(d, k)) for k in DESIGN_KEYS if k not in ("K_lqr", "imp_D")}
    np.savez(tmp_path / "design.npz", **arrays)
    with pytest.raises(ConfigError, match="lacks key\\(s\\) K_lqr, imp_D; expected keys: K, K_lqr"):
        load_design(tmp_path / "design.npz")
    with pytest.raises(ConfigError, match="does not exist"):
        load_design(tmp_path / "nothing.npz")


def test_wrong_shapes_say_expected_and_received(tmp_path):
    d = _design()
    arrays = {k: np.asarray(getattr(d, k)) for k in DESIGN_KEYS}
    arrays["K"] = arrays["K"].T
    np.savez(tmp_path / "design.npz", **arrays)
    with pytest.raises(
        ShapeError, match=r"design \(N = 2\): K: expected shape \(12, 18\) but received \(18, 12\)"
    ):
        load_design(tmp_path / "design.npz")
    with pytest.raises(ShapeError, match=r"x0: expected shape \(S, 18\) but received \(18,\)"):
        Design(**{**{k: getattr(d, k) for k in DESIGN_KEYS}, "x0": np.zeros(18)})
    with pytest.raises(ConfigError, match=r"edge \(0, 2\) refers to robot 2, which does not exist"):
        Design(**{**{k: getattr(d, k) for k in DESIGN_KEYS}, "edges": np.array([[0, 2]])})
    with pytest.raises(ConfigError, match="pair of integer robot indices"):
        Design(**{**{k: getattr(d, k) for k in DESIGN_KEYS}, "edges": np.array([[0.0, 1.0]])})
    with pytest.raises(ShapeError, match=r"edges: expected shape \(E, 2\) but received \(2,\)"):
        Design(**{**{k: getattr(d, k) for k in DESIGN_KEYS}, "edges": np.array([0, 1])})
    with pytest.raises(ShapeError, match="x0 expected at least one initial condition"):
        Design(**{**{k: getattr(d, k) for k in DESIGN_KEYS}, "x0": np.zeros((0, 18))})
    with pytest.raises(ConfigError, match="A: every entry must be finite"):
        Design(**{**{k: getattr(d, k) for k in DESIGN_KEYS}, "A": np.full((18, 18), np.inf)})
    with pytest.raises(ConfigError, match="n_robots must be an integer >= 2"):
        Design(**{**{k: getattr(d, k) for k in DESIGN_KEYS}, "n_robots": 2.0})
    with pytest.raises(ConfigError, match=r"design: T \[s\] must be > 0; received 0\.0"):
        Design(**{**{k: getattr(d, k) for k in DESIGN_KEYS}, "T": 0.0})
