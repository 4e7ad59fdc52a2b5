"""The docs that are made from code stay made from it: the tables of recorded fields and of the recording's plots in
docs/record.md are :data:`sim.record.schema.GENERATED_TABLES` (regenerate: ``python -m sim.record.schema``)."""

from __future__ import annotations

from pathlib import Path

from sim.record.schema import GENERATED_TABLES, RECORD_FIELDS, RECORD_PLOTS, write_record_docs

ROOT = Path(__file__).resolve().parents[1]


def test_record_page_holds_exactly_the_generated_tables(tmp_path):
    text = (ROOT / "docs" / "record.md").read_text()
    for name, make in GENERATED_TABLES.items():
        start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
        assert start in text and end in text, f"docs/record.md lost its {name}-table markers"
        table = text.split(start, 1)[1].split(end, 1)[0].strip()
        assert table == make().strip(), f"the {name} table differs from the schema: run python -m sim.record.schema"
    fields = text.split("<!-- fields:start -->", 1)[1].split("<!-- fields:end -->", 1)[0]
    plots = text.split("<!-- plots:start -->", 1)[1].split("<!-- plots:end -->", 1)[0]
    assert all(f"| `{f.name}` |" in fields for f in RECORD_FIELDS)
    assert all(f"`plots/{p.name}/edge_<k>`" in plots for p in RECORD_PLOTS)
    # the writer puts a stale table right and leaves a right one alone
    copy = tmp_path / "record.md"
    copy.write_text(text.replace(plots, "\n| stale |\n"))
    assert write_record_docs(copy) and copy.read_text() == text and not write_record_docs(copy)


def test_readme_is_a_front_door():
    """At most ~10 KB, and its first code block holds the two commands CI runs."""
    text = (ROOT / "README.md").read_text()
    assert len(text.encode()) <= 11_000, f"README.md is {len(text.encode())} bytes; the results belong in docs/"
    block = text.split("```", 2)[1]
    assert "coopsim paper" in block and "pytest" in block
