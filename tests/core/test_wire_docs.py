"""docs/wire.md is what the code generates, and says what an outside client needs."""

from __future__ import annotations

from pathlib import Path

import pytest

from bivla.messages import Message, RobotStatus
from bivla.messages.fields import fields_of
from bivla.wire_docs import attribute_docs, bounds_of, unit_of, wire_reference

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "wire.md"


def test_the_committed_page_is_the_generated_one() -> None:
    assert PAGE.read_text() == wire_reference(), "run `bivla topics --wire > docs/wire.md`"


@pytest.mark.parametrize("tag", sorted(Message.registry))
def test_every_message_has_a_section_with_its_tag_and_every_field(tag: str) -> None:
    cls = Message.registry[tag]
    section = PAGE.read_text().split(f"### `{tag}` ({cls.__name__})", 1)[1].split("\n### ")[0]
    for field in fields_of(cls):
        assert f"| `{field.name}` |" in section, (tag, field.name)
    meanings = attribute_docs(cls)
    assert [f.name for f in fields_of(cls) if not meanings.get(f.name)] == [], (
        f"{cls.__name__}'s docstring lacks an Attributes entry for some fields"
    )


def test_docstring_entries_that_name_several_fields_or_share_a_line_are_split() -> None:
    meanings = attribute_docs(RobotStatus)
    assert meanings["robot"] == "robot id."
    assert meanings["mode"] == "controller mode."
    assert meanings["clock"] == "``realtime`` or ``lockstep``."
    assert meanings["task"] == meanings["seed"] == "the scene loaded by the last reset."


def test_units_and_bounds() -> None:
    assert unit_of("simulation time, s.") == "s"
    assert unit_of("Unix time the tick produced the sample, s (latency).") == "s"
    assert unit_of("time spent, ms.") == "ms"
    assert unit_of("tick counter since the robot started") == ""
    assert unit_of("frame counter, seq") == ""
    assert bounds_of(float) == "finite" and bounds_of(str | None) == "<= 65536 chars"
    assert bounds_of(RobotStatus) == "see `robot_status`"
    page = PAGE.read_text()
    assert "| `leader` | float64[3, 5] | yes | rows rad, rad/s, N*m" in page
    assert "shape[0] <= 4096, finite" in page  # the embedding's free dimension
