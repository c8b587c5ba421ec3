"""code_history and recorded_history: pure logic and real config files."""

from __future__ import annotations

import json
from pathlib import Path

from services.policy.training.code_history import code_history, recorded_history


def test_a_new_run_starts_with_its_commit_at_step_0() -> None:
    assert code_history([], 0, "abc") == [{"commit": "abc", "from_step": 0}]


def test_a_resume_under_the_same_commit_adds_nothing() -> None:
    first = code_history([], 0, "abc")
    assert code_history(first, 500, "abc") == first


def test_a_resume_under_another_commit_starts_an_entry_at_its_step() -> None:
    first = code_history([], 0, "abc")
    assert code_history(first, 1500, "def+dirty") == [
        {"commit": "abc", "from_step": 0},
        {"commit": "def+dirty", "from_step": 1500},
    ]


def test_a_resume_of_a_run_that_recorded_nothing_names_the_steps_before_as_unknown() -> None:
    assert code_history([], 1500, "abc") == [
        {"commit": "unknown", "from_step": 0},
        {"commit": "abc", "from_step": 1500},
    ]


def test_recorded_history_reads_well_formed_entries_only(tmp_path: Path) -> None:
    assert recorded_history(tmp_path) == []
    entries = [
        {"commit": "abc", "from_step": 0},
        {"commit": 3, "from_step": 1},
        "junk",
        {"commit": "def", "from_step": "9"},
        {"commit": "ghi", "from_step": 900},
    ]
    (tmp_path / "config.json").write_text(json.dumps({"code": entries}))
    assert recorded_history(tmp_path) == [
        {"commit": "abc", "from_step": 0},
        {"commit": "ghi", "from_step": 900},
    ]
    for text in ("not json", json.dumps([1, 2]), json.dumps({"code": "abc"})):
        (tmp_path / "config.json").write_text(text)
        assert recorded_history(tmp_path) == []
