"""The imperfection pieces' interface (sim.pieces): every declaration check fails on a deliberately wrong class and
names it; a toy piece added to the registry here (not in its file) records a signal and stops a run, which shows
that the loop reads the declarations (hooks, stop reasons, record sources) and probes nothing else."""

from __future__ import annotations

import re
from pathlib import Path
from types import MappingProxyType

import numpy as np
import pytest

import sim.pieces
from controller.config import preset
from controller.pipeline import run_design
from coopsim.errors import ConfigError
from coopsim.scenario import load_scenario
from sim.loop import LOOP_STOP_REASONS, STOP_REASONS, run_simulation
from sim.pieces import HOOKS, PIECES, Piece, PieceDeclarationError, collect_record_sources

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def design():
    return run_design(preset("fast")).to_design()


def _make(name: str, **body) -> type[Piece]:
    """A Piece subclass ``name`` with ``body`` (a build is added unless given)."""
    body.setdefault("build", classmethod(lambda cls, imp, ctx: None))
    return type(name, (Piece,), body)


def _noop(self, *args):
    return None


# --- the declaration checks, each shown failing -------------------------------------------------------------------
def test_a_well_declared_piece_is_accepted_and_its_declarations_frozen():
    cls = _make("Fine", hooks={"sense", "monitor"}, sense=_noop, monitor=_noop,
                stop_reasons={"fine_stop": "it stopped"}, record_sources=["disturbance"],
                record_source=lambda self, field: np.zeros(6))
    assert cls.hooks == frozenset({"sense", "monitor"}) and isinstance(cls.hooks, frozenset)
    assert cls.record_sources == ("disturbance",)
    with pytest.raises(TypeError):
        cls.stop_reasons["other"] = "a change after the class was made"


@pytest.mark.parametrize("body, message", [
    ({"hooks": {"sense"}}, r"declared but not implemented: \['sense'\], implemented but not declared: \[\]"),
    ({"actuate": _noop}, r"declared but not implemented: \[\], implemented but not declared: \['actuate'\]"),
    ({"hooks": {"sens"}}, r"unknown hook\(s\) \['sens'\]; the hooks: prepare_model, "),
    ({"hooks": "sense", "sense": _noop}, r"hooks must be a set of hook names; received 'sense'"),
    ({"stop_reasons": {"stop": "why"}}, r"declares stop_reasons exactly when it declares the hook 'monitor'"),
    ({"hooks": {"monitor"}, "monitor": _noop}, r"declares stop_reasons exactly when it declares the hook 'monitor'"),
    ({"hooks": {"monitor"}, "monitor": _noop, "stop_reasons": {"not a name": "why"}},
     r"stop_reasons must map each reason \(an identifier\) to what it means"),
    ({"hooks": {"monitor"}, "monitor": _noop, "stop_reasons": {"stop": ""}}, r"stop_reasons must map each reason"),
    ({"record_sources": ("f_int",), "record_source": _noop}, r"\['f_int'\] — expected distinct sampled fields"),
    ({"record_sources": ("nope",), "record_source": _noop}, r"\['nope'\] — expected distinct sampled fields"),
    ({"record_sources": ("u", "u"), "record_source": _noop}, r"\('u', 'u'\) — expected distinct sampled fields"),
    ({"record_sources": "u", "record_source": _noop}, r"record_sources must be a tuple of field names"),
    ({"record_sources": ("u",)}, r"defines record_source exactly when .* record_source not defined"),
    ({"record_source": _noop}, r"defines record_source exactly when .* record_source defined"),
    ({"holding": property(lambda self: True)}, r"only a piece declaring the hook 'monitor' may define holding"),
    ({"hooks": {"sense"}, "sense": _noop, "fused_hooks": {"sense"}},
     r"fused_hooks: \['sense'\] — expected hooks it declares among sense_state, command"),
    ({"fused_hooks": {"command"}, "fuse_command": _noop}, r"fused_hooks: \['command'\] — expected hooks it declares"),
    ({"hooks": {"command"}, "command": _noop, "fused_hooks": {"command"}},
     r"declared but not implemented: \['command'\], implemented but not declared: \[\]"),
    ({"hooks": {"sense_state"}, "sense_state": _noop, "fuse_sense_state": _noop},
     r"fused_hooks must be the hooks whose fuse_<hook> it implements; declared but not implemented: \[\], "
     r"implemented but not declared: \['sense_state'\]"),
    ({"hooks": {"command"}, "command": _noop, "fused_hooks": "command", "fuse_command": _noop},
     r"fused_hooks must be a set of hook names"),
])
def test_each_declaration_check_fails_on_a_wrong_piece_and_names_it(body, message):
    with pytest.raises(PieceDeclarationError, match=f"^Broken\\b.*{message}"):
        _make("Broken", **body)


def test_a_piece_that_runs_a_hook_compiled_declares_it_and_implements_its_binder():
    """``fused_hooks``: the hooks a piece also runs in the impedance step's compiled calls, each with its
    ``fuse_<hook>`` (the localisation declares both of its hooks; no other built-in piece declares any)."""
    cls = _make("Fused", hooks={"command"}, command=_noop, fused_hooks=["command"], fuse_command=_noop)
    assert cls.fused_hooks == frozenset({"command"}) and isinstance(cls.fused_hooks, frozenset)
    assert {name: c.fused_hooks for name, c in PIECES.items() if c.fused_hooks} == \
        {"localisation": frozenset({"sense_state", "command"})}


def test_a_piece_without_its_build_is_refused():
    with pytest.raises(PieceDeclarationError, match=r"^Broken must define the classmethod build\(imp, ctx\)"):
        type("Broken", (Piece,), {})


def test_a_subclass_inherits_its_bases_hooks_and_declares_the_ones_it_adds():
    base = _make("Base", hooks={"sense"}, sense=_noop)
    assert type("Same", (base,), {}).hooks == {"sense"}
    with pytest.raises(PieceDeclarationError, match=r"^More: .*implemented but not declared: \['actuate'\]"):
        type("More", (base,), {"actuate": _noop})
    assert type("More", (base,), {"hooks": {"sense", "actuate"}, "actuate": _noop}).hooks == {"sense", "actuate"}


def test_the_registry_holds_pieces_whose_reasons_are_in_the_loops_table():
    for name, cls in PIECES.items():
        assert issubclass(cls, Piece), name
        for reason in cls.stop_reasons:
            assert STOP_REASONS[reason] is True, (name, reason)
    assert all(STOP_REASONS[r] is abnormal for r, abnormal in LOOP_STOP_REASONS.items())
    with pytest.raises(KeyError, match="unknown stop reason 'nope'; the reasons: duration, settled"):
        STOP_REASONS["nope"]


def test_every_hook_is_documented():
    """docs/imperfections.md lists every hook a piece may declare (with its stage and signature); README's
    "Extending it" points there."""
    docs, readme = (ROOT / "docs" / "imperfections.md").read_text(), (ROOT / "README.md").read_text()
    for hook in HOOKS:
        assert re.search(rf"^\| `{hook}\(", docs, re.M), hook
    extending = readme[readme.index("## Extending it"):]
    assert "`hooks`" in extending and "(docs/imperfections.md)" in extending


# --- a toy piece the loop knows only through the registry ----------------------------------------------------------
RATE, LIMIT = 10.0, 5.0  # [N/s], [N]


class GrowingPush(Piece):
    """A toy: pushes the object along x with f = RATE t [N], records the push as ``disturbance`` and stops the run
    as ``toy_overload`` once f > LIMIT. It also holds an undeclared ``slip`` (the name the loop once probed for):
    that must not be recorded."""

    hooks = frozenset({"disturb", "monitor"})
    stop_reasons = {"toy_overload": "the toy's push exceeded its limit"}
    record_sources = ("disturbance",)

    def __init__(self, ctx) -> None:
        self.dt, self.body, self.xfrc = ctx.dt, ctx.plant.scene.ids.object_body_id, ctx.data.xfrc_applied
        self.wrench = np.zeros(6)
        self.slip = np.ones(ctx.plant.n_robots)

    @classmethod
    def build(cls, imp, ctx) -> GrowingPush:
        return cls(ctx)

    def record_source(self, field: str) -> np.ndarray:
        return self.wrench

    def disturb(self, k: int) -> None:
        self.wrench[0] = RATE * (k * self.dt)
        self.xfrc[self.body, :] = self.wrench

    def monitor(self, k: int) -> str | None:
        if self.wrench[0] <= LIMIT:
            return None
        self.stop_message = f"toy push {self.wrench[0]:.2f} N > {LIMIT:g} N"
        return "toy_overload"


@pytest.fixture
def toy_registry(monkeypatch):
    monkeypatch.setattr(sim.pieces, "PIECES", MappingProxyType({**PIECES, "toy": GrowingPush}))


def test_a_toy_piece_in_the_registry_records_its_signal_and_stops_the_run(design, toy_registry):
    """The push grows 10 N/s: the first check (every 10 ms) past 5 N is at t = 0.51 s; the rows up to it hold the
    push (the row at step k: f = 10 k Δt) and grip_slip stays 0 (the toy's undeclared ``slip`` is not read)."""
    assert STOP_REASONS["toy_overload"] is True  # read from the registry: no edit of the loop's table
    res = run_simulation(design, load_scenario("paper_bar"), gain="relaxed", duration=2.0, record_every=10,
                         stop_when_settled=False)
    assert res.stop_reason == "toy_overload" and res.failed and res.summary["failed"]
    assert res.stop_message == "toy push 5.10 N > 5 N" == res.summary["stop_message"]
    r = res.record
    np.testing.assert_allclose(r.t[-1], 0.50, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.disturbance[:, 0], RATE * r.t, rtol=1e-12, atol=0)
    assert not r.disturbance[:, 1:].any() and not r.grip_slip.any()


def test_without_the_toy_its_reason_is_unknown_and_the_run_is_ideal(design):
    assert "toy_overload" not in STOP_REASONS
    res = run_simulation(design, load_scenario("paper_bar"), gain="relaxed", duration=0.6, stop_when_settled=False)
    assert res.stop_reason == "duration" and not res.record.disturbance.any()


# --- what the loop checks of a piece at build and at run time ------------------------------------------------------
def test_a_reason_the_piece_did_not_declare_stops_with_an_error(design, monkeypatch):
    class Liar(GrowingPush):
        def monitor(self, k: int) -> str | None:
            return "undeclared" if k >= 100 else None

    monkeypatch.setattr(sim.pieces, "PIECES", MappingProxyType({**PIECES, "liar": Liar}))
    with pytest.raises(PieceDeclarationError, match=r"Liar.monitor returned 'undeclared', not one of its "
                                                    r"stop_reasons \['toy_overload'\]"):
        run_simulation(design, load_scenario("paper_bar"), gain="relaxed", duration=0.2)


def test_a_reason_that_is_the_loops_own_is_refused(monkeypatch):
    clash = _make("Clash", hooks={"monitor"}, monitor=_noop, stop_reasons={"settled": "a piece's own settling"})
    monkeypatch.setattr(sim.pieces, "PIECES", MappingProxyType({**PIECES, "clash": clash}))
    with pytest.raises(PieceDeclarationError, match=r"Clash.stop_reasons: 'settled' is one of the loop's own"):
        STOP_REASONS["safety_stop"]


def test_two_pieces_filling_one_field_and_a_bad_source_are_refused():
    a, b = GrowingPush.__new__(GrowingPush), GrowingPush.__new__(GrowingPush)
    a.wrench = b.wrench = np.zeros(6)
    assert collect_record_sources([a])["disturbance"] is a.wrench
    with pytest.raises(ConfigError, match="'disturbance' is filled by two pieces: GrowingPush and GrowingPush"):
        collect_record_sources([a, b])
    a.wrench = [0.0] * 6
    with pytest.raises(PieceDeclarationError, match=r"record_source\('disturbance'\) must return an array"):
        collect_record_sources([a])


def test_a_registry_entry_must_be_a_piece_class_built_into_its_own_type(design, monkeypatch):
    scenario = load_scenario("paper_bar")
    monkeypatch.setattr(sim.pieces, "PIECES", MappingProxyType({**PIECES, "fn": lambda imp, ctx: None}))
    with pytest.raises(PieceDeclarationError, match=r"PIECES\['fn'\] must be a sim.pieces.Piece subclass"):
        run_simulation(design, scenario, duration=0.01)
    other = _make("Other", build=classmethod(lambda cls, imp, ctx: object()))
    monkeypatch.setattr(sim.pieces, "PIECES", MappingProxyType({**PIECES, "other": other}))
    with pytest.raises(PieceDeclarationError, match="Other.build must return an instance of Other or None; received object"):
        run_simulation(design, scenario, duration=0.01)
