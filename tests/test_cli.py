"""The ``coopsim`` dispatcher and what every command shares: exit status without a command, plain-text help, Ctrl-C,
flag types; and the repository's small promises (regenerate.py --help, LICENSE, docs/presets.md, no citation of
notes outside the repository)."""

import argparse
import re
import tomllib
from pathlib import Path

import pytest

from experiments import arguments, cli

ROOT = Path(__file__).resolve().parent.parent


def test_no_command_prints_the_usage_and_exits_2(capsys):
    assert cli.main([]) == 2
    captured = capsys.readouterr()
    assert "usage: coopsim <command>" in captured.err and captured.out == ""
    assert cli.main(["--help"]) == 0
    assert "usage: coopsim <command>" in capsys.readouterr().out


@pytest.mark.parametrize("command", sorted(cli.COMMANDS))
def test_help_is_plain_text(command, capsys):
    with pytest.raises(SystemExit) as info:
        cli.main([command, "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    assert f"usage: coopsim {command}" in text
    assert "``" not in text and not re.search(r":(mod|func|class|data):`", text), text


def test_plain_text_strips_rst_literals_and_roles():
    assert arguments.plain_text("``coopsim design`` writes :mod:`controller.io`'s :func:`~x.save`") == \
        "coopsim design writes controller.io's x.save"


def test_an_unhandled_ctrl_c_exits_130(monkeypatch, capsys):
    import experiments.design

    def interrupted(_argv):
        raise KeyboardInterrupt

    monkeypatch.setattr(experiments.design, "main", interrupted)
    assert cli.main(["design"]) == 130
    assert "coopsim design: interrupted" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("kind", "text", "message"),
    [
        (arguments.positive_float, "nan", "expected a finite number but received 'nan'"),
        (arguments.positive_float, "inf", "expected a finite number but received 'inf'"),
        (arguments.positive_float, "0", "expected a finite number > 0 but received '0'"),
        (arguments.positive_float, "x", "expected a number but received 'x'"),
        (arguments.non_negative_float, "-1e-9", "expected a finite number >= 0"),
        (arguments.positive_int, "0", "expected an integer >= 1 but received '0'"),
        (arguments.positive_int, "2.5", "expected an integer >= 1 but received '2.5'"),
        (arguments.non_negative_int, "-1", "expected an integer >= 0 but received '-1'"),
    ],
)
def test_flag_types_reject_with_the_expected_range(kind, text, message):
    with pytest.raises(argparse.ArgumentTypeError, match=re.escape(message)):
        kind(text)


def test_output_dir_check_names_the_flag(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(ValueError, match=r"--out .*file: exists and is not a directory"):
        arguments.check_output_dir(tmp_path / "file")
    with pytest.raises(ValueError, match=r"is a file, so the directory cannot be created"):
        arguments.check_output_dir(tmp_path / "file" / "sub")
    assert arguments.check_output_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    assert not (tmp_path / "new").exists() and sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_regenerate_help_prints_help_and_writes_nothing(capsys):
    import importlib.util

    spec = importlib.util.spec_from_file_location("regenerate", ROOT / "tests" / "golden" / "regenerate.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    before = module.GOLDEN.read_bytes(), module.GOLDEN.stat().st_mtime_ns
    with pytest.raises(SystemExit) as info:
        module.main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert "usage: python tests/golden/regenerate.py" in out and "Regenerate tests/golden/paper_short.json" in out
    assert (module.GOLDEN.read_bytes(), module.GOLDEN.stat().st_mtime_ns) == before


def test_license_matches_pyproject():
    """The SPDX expression and the file (PEP 639: setuptools refuses the old ``{ text = ... }`` table from 2027-02-18)."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared, files = project["license"], project["license-files"]
    text = (ROOT / "LICENSE").read_text()
    assert declared == "MIT" and files == ["LICENSE"] and text.startswith("MIT License")
    assert "Permission is hereby granted, free of charge" in text


def test_presets_doc_holds_the_presets_and_the_initial_conditions():
    from controller.config import PAPER_IC_SHIFTS, PRESETS

    doc = (ROOT / "docs" / "presets.md").read_text()
    for name, c in PRESETS.items():
        assert f"`{name}`" in doc
        assert f"T = {c.T:g} s" in doc and f"σ = {c.margin:g} s⁻¹" in doc
    shifts_cm = [tuple(round(100 * v, 9) for v in s) for s in PAPER_IC_SHIFTS]
    assert shifts_cm == [(0, 0, 0), (5, 0, 0), (-5, 0, 0), (0, 5, 0), (0, -5, 0)]
    assert "(+5, 0, 0), (−5, 0, 0), (0, +5, 0), (0, −5, 0) cm" in doc
    assert "Sieber" in doc and "likely" in doc and "CDC 2013" in doc


#: files that still cite the notes, left to their owners (remove an entry once its file states the fact)
NOTES_CITATIONS_LEFT: set[str] = set()


def test_no_code_cites_notes_outside_the_repository():
    citing = set()
    for path in ROOT.glob("**/*.py"):
        rel = path.relative_to(ROOT).as_posix()
        if rel.startswith((".venv/", "build/")):
            continue
        if re.search("NOTES " + "\u00a7", path.read_text(encoding="utf-8")):  # split: this file is no citation
            citing.add(rel)
    assert citing <= NOTES_CITATIONS_LEFT, sorted(citing - NOTES_CITATIONS_LEFT)
