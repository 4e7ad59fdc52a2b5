"""docs/commands.md's table of exit codes holds every code a command returns (issue 26: the codes were spread over
the commands' docstrings, and a batch command's "1" meant both "a run raised" and "a run stopped abnormally")."""

from __future__ import annotations

import re
from pathlib import Path

from coopsim.errors import Terminated

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTED = {0, 1, 2, 3, 4, 130, 143}


def _table_codes() -> dict[int, str]:
    text = (ROOT / "docs" / "commands.md").read_text()
    section = text.split("## Exit codes", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if re.match(r"\| \d+ \|", line)]
    return {int(line.split("|")[1]): line for line in rows}


def test_the_table_documents_each_code_once():
    codes = _table_codes()
    assert set(codes) == DOCUMENTED
    assert "simulate" in codes[3] and "render" in codes[4] and "SIGTERM" in codes[143]
    assert "stopped abnormally" in codes[0]  # a batch's abnormal stop is a result, not a failure
    assert Terminated.EXIT_STATUS == 143


def test_every_code_a_command_returns_is_in_the_table():
    returned = set()
    for path in sorted((ROOT / "experiments").glob("*.py")):
        text = path.read_text()
        returned |= {int(n) for n in re.findall(r"\breturn (\d+)(?![.\d])", text)}
        returned |= {int(a) for a, b in re.findall(r"\breturn (\d+) if .* else (\d+)", text)}
    assert returned and returned <= DOCUMENTED, sorted(returned - DOCUMENTED)
