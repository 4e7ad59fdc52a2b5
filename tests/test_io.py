"""design.npz: round trip with named gains, files from before gains had names, missing keys listed, wrong shapes
named with expected vs received, unreadable files, picking a gain by name."""

import numpy as np
import pytest

from controller.io import DESIGN_KEYS, Design, load_design, save_design, select_gain
from controller.model import build_team_model
from coopsim.errors import ConfigError, ShapeError


def _design(N=2):
    m = build_team_model(10 * np.eye(3), 80 * np.eye(3), 120 * np.eye(3), N)
    rng = np.random.default_rng(0)
    return Design(
        gains={"relaxed": rng.standard_normal((6 * N, 9 * N)), "lqr": rng.standard_normal((6 * N, 9 * N)),
               "decentralised": rng.standard_normal((6 * N, 9 * N))},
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


def _arrays(d):
    arrays = {k: np.asarray(getattr(d, k)) for k in DESIGN_KEYS}
    arrays.update({f"K_{name}": K for name, K in d.gains.items()})
    return arrays


def test_round_trip(tmp_path):
    d = _design(3)
    save_design(tmp_path / "design.npz", d)
    e = load_design(tmp_path)  # a directory holding design.npz is accepted
    for k in DESIGN_KEYS:
        np.testing.assert_array_equal(getattr(e, k), getattr(d, k))
    assert list(e.gains) == list(d.gains)  # every gain back, by name, in order
    for name in d.gains:
        np.testing.assert_array_equal(e.gains[name], d.gains[name])
    assert (e.T, e.n_robots, e.edges.dtype) == (20.0, 3, np.int64)
    with np.load(tmp_path / "design.npz") as raw:
        assert sorted(raw.files) == sorted([*DESIGN_KEYS, *(f"K_{name}" for name in d.gains), "config_hash"])
    assert not list(tmp_path.glob(".*tmp*"))  # the atomic writer left no temporary behind


def test_a_file_from_before_named_gains_still_loads(tmp_path):
    d = _design()
    arrays = {k: np.asarray(getattr(d, k)) for k in DESIGN_KEYS}
    np.savez(tmp_path / "old.npz", K=d.gains["relaxed"], K_lqr=d.gains["lqr"], **arrays)
    e = load_design(tmp_path / "old.npz")
    assert list(e.gains) == ["relaxed", "lqr"] and e.config_hash == ""
    np.testing.assert_array_equal(e.gains["relaxed"], d.gains["relaxed"])
    np.testing.assert_array_equal(select_gain(e, "lqr"), d.gains["lqr"])


def test_a_gain_is_picked_by_name():
    d = _design()
    np.testing.assert_array_equal(select_gain(d, "decentralised"), d.gains["decentralised"])
    with pytest.raises(ConfigError, match="unknown gain 'optimal': this design holds relaxed, lqr, decentralised"):
        select_gain(d, "optimal")
    with pytest.raises(ConfigError, match="gain name 'Bad-Name' must match"):
        Design(**{**{k: getattr(d, k) for k in DESIGN_KEYS}, "gains": {"Bad-Name": d.gains["lqr"]}})
    with pytest.raises(ConfigError, match="gains must be a non-empty mapping"):
        Design(**{**{k: getattr(d, k) for k in DESIGN_KEYS}, "gains": {}})


def test_missing_keys_are_listed(tmp_path):
    d = _design()
    arrays = {k: v for k, v in _arrays(d).items() if k not in ("A", "imp_D")}
    np.savez(tmp_path / "design.npz", **arrays)
    with pytest.raises(ConfigError, match="lacks key\\(s\\) A, imp_D; expected keys: A, B"):
        load_design(tmp_path / "design.npz")
    arrays = {k: v for k, v in _arrays(d).items() if not k.startswith("K_")}
    np.savez(tmp_path / "nogain.npz", **arrays)
    with pytest.raises(ConfigError, match="lacks key\\(s\\) K_<name>; .* at least one gain K_<name>"):
        load_design(tmp_path / "nogain.npz")
    with pytest.raises(ConfigError, match="does not exist"):
        load_design(tmp_path / "nothing.npz")


def test_unreadable_files_are_clear_errors(tmp_path):
    save_design(tmp_path / "design.npz", _design())
    data = (tmp_path / "design.npz").read_bytes()
    (tmp_path / "truncated.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(ConfigError, match="truncated.npz' is not a readable design.npz"):
        load_design(tmp_path / "truncated.npz")
    (tmp_path / "text.npz").write_text("K = 1\n")
    with pytest.raises(ConfigError, match="text.npz' is not a readable design.npz"):
        load_design(tmp_path / "text.npz")


def test_wrong_shapes_say_expected_and_received(tmp_path):
    d = _design()
    arrays = _arrays(d)
    arrays["K_lqr"] = arrays["K_lqr"].T
    np.savez(tmp_path / "design.npz", **arrays)
    with pytest.raises(
        ShapeError, match=r"design \(N = 2\): gain 'lqr' \(K_lqr\): expected shape \(12, 18\) but received \(18, 12\)"
    ):
        load_design(tmp_path / "design.npz")
    with pytest.raises(ShapeError, match=r"x0: expected shape \(S, 18\) but received \(18,\)"):
        Design(gains=d.gains, **{**{k: getattr(d, k) for k in DESIGN_KEYS}, "x0": np.zeros(18)})
    with pytest.raises(ConfigError, match=r"edge \(0, 2\) refers to robot 2, which does not exist"):
        Design(gains=d.gains, **{**{k: getattr(d, k) for k in DESIGN_KEYS}, "edges": np.array([[0, 2]])})
    with pytest.raises(ConfigError, match="pair of integer robot indices"):
        Design(gains=d.gains, **{**{k: getattr(d, k) for k in DESIGN_KEYS}, "edges": np.array([[0.0, 1.0]])})
    with pytest.raises(ShapeError, match=r"edges: expected shape \(E, 2\) but received \(2,\)"):
        Design(gains=d.gains, **{**{k: getattr(d, k) for k in DESIGN_KEYS}, "edges": np.array([0, 1])})
    with pytest.raises(ShapeError, match="x0 expected at least one initial condition"):
        Design(gains=d.gains, **{**{k: getattr(d, k) for k in DESIGN_KEYS}, "x0": np.zeros((0, 18))})
    with pytest.raises(ConfigError, match="A: every entry must be finite"):
        Design(gains=d.gains, **{**{k: getattr(d, k) for k in DESIGN_KEYS}, "A": np.full((18, 18), np.inf)})
    with pytest.raises(ConfigError, match="n_robots must be an integer >= 2"):
        Design(gains=d.gains, **{**{k: getattr(d, k) for k in DESIGN_KEYS}, "n_robots": 2.0})
    with pytest.raises(ConfigError, match=r"design: T \[s\] must be > 0; received 0\.0"):
        Design(gains=d.gains, **{**{k: getattr(d, k) for k in DESIGN_KEYS}, "T": 0.0})
