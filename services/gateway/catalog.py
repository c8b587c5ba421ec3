"""What an operator may ask for: tasks, conditions, modes and the paper's four instructions.

A small copy of the simulator's registry, so validating a request never imports MuJoCo;
``tests/gateway`` checks it against :data:`services.simulator.tasks.TASKS`.
"""

from __future__ import annotations

import unicodedata
from typing import Final

TASKS: Final[dict[str, tuple[str, ...]]] = {
    "two-target": ("up", "down"),
    "two-source": ("up", "down"),
    "three-ball": ("up", "down"),
}
"""Task name -> its conditions."""
MODES: Final = ("teleop", "autonomous")
QUICK_INSTRUCTIONS: Final = (
    "put ball upward",
    "put ball downward",
    "pick ball upward",
    "pick ball downward",
)
"""The paper's instructions (Two-Target: put; Two-Source/Three-Ball: pick)."""
MAX_TEXT: Final = 200


def check_task(task: str, condition: str) -> None:
    """Raises ValueError naming the known values when ``task`` or ``condition`` is unknown."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; known tasks: {', '.join(TASKS)}")
    if condition not in TASKS[task]:
        raise ValueError(
            f"task {task!r} has no condition {condition!r}; known: {', '.join(TASKS[task])}"
        )


def check_text(text: str) -> str:
    """The instruction with surrounding spaces removed.

    Raises:
        ValueError: empty, longer than :data:`MAX_TEXT`, or holding a control, format,
            surrogate or other non-printable character (tabs and newlines included).
    """
    stripped = text.strip(" ")
    if not stripped:
        raise ValueError("the instruction is empty")
    if len(stripped) > MAX_TEXT:
        raise ValueError(f"the instruction has {len(stripped)} characters; at most {MAX_TEXT}")
    for position, char in enumerate(stripped):
        if not char.isprintable():
            name = unicodedata.name(char, f"U+{ord(char):04X}")
            raise ValueError(f"character {position} ({name}) is not printable")
    return stripped
