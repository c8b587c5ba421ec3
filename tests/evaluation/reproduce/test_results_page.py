"""docs/results.md is what ``bivla reproduce --report`` makes of the committed records
(results/reproduce): regenerated into a temporary file, it must be the committed page."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
from test_reproduce import reproduce_args

from services.evaluation.reproduce.cli import settings_from
from services.evaluation.reproduce.page.results import write_page
from services.evaluation.reproduce.records import RecordStore

ROOT = Path(__file__).resolve().parents[3]
PAGE = ROOT / "docs" / "results.md"


def page_command(text: str) -> list[str]:
    """The flags of the ``bivla reproduce ... --report`` command the page says made it."""
    found = re.search(r"\(`(bivla reproduce[^`]*) --report`\)", text)
    assert found, "docs/results.md does not say which command generated it"
    return shlex.split(found.group(1))[2:]


def test_the_committed_results_page_is_the_records_regenerated(tmp_path, monkeypatch) -> None:
    committed = PAGE.read_text()
    flags = page_command(committed)
    args = reproduce_args(flags)
    monkeypatch.chdir(ROOT)  # the page names the records folder as given: results/reproduce
    records = args.records or Path("results/reproduce")
    fresh = write_page(tmp_path / "results.md", RecordStore(records), settings_from(args))
    assert fresh.read_text() == committed, (
        "docs/results.md differs from the committed records: run "
        f"`{shlex.join(['bivla', 'reproduce', *flags, '--report'])}` and commit the page"
    )


def test_the_page_names_its_command_and_the_plan() -> None:
    text = PAGE.read_text()
    flags = page_command(text)
    assert "--quick" not in flags
    # the paper's 8 configurations, plus one per point of a demonstrations curve
    settings = settings_from(reproduce_args(flags))
    expected = 8 + sum(n != settings.demos for n in settings.curve_points())
    assert f"{expected} training configurations" in text and "all three tasks" not in text


@pytest.mark.parametrize(
    "flags",
    [
        [],
        ["--trials", "20", "--steps", "5200", "--threads", "2"],
        ["--seeds", "0,1,2"],
        ["--seeds", "0,1", "--curve", "1,10,30"],
    ],
)
def test_the_page_command_round_trips(flags: list[str], tmp_path: Path) -> None:
    page = write_page(tmp_path / "p.md", RecordStore(Path("results/reproduce")),
                      settings_from(reproduce_args(flags)))  # fmt: skip
    assert page_command(page.read_text()) == flags
