"""The README tells the truth: its topics table is the one the code generates."""

from __future__ import annotations

from pathlib import Path

from bivla.cli.topics import markdown_table

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_topics_table_matches_the_code() -> None:
    text = README.read_text()
    begin, end = "<!-- topics:begin -->", "<!-- topics:end -->"
    assert begin in text and end in text, "README lost its topics markers"
    table = text.split(begin, 1)[1].split(end, 1)[0].strip()
    assert table == markdown_table(), "run `bivla topics --markdown` and paste it into README.md"


def test_readme_names_the_two_commands() -> None:
    text = README.read_text()
    assert "make test" in text and "make demo" in text
