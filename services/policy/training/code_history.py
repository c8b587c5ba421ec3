"""Which code trained a run: ``config.json``'s ``code``, one entry per commit that trained it.

Each entry is ``{"commit": str, "from_step": int}`` (the commit as
:func:`bivla.code_version.code_commit` gives it, taken when the run starts or resumes). A run
resumed under another commit gets a new entry from the step it resumed at, so a checkpoint names
every version of the code that shaped its weights. A checkpoint written before runs recorded
this is resumed with ``unknown`` from step 0.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Final

from bivla.code_version import UNKNOWN

CODE_KEY: Final = "code"
"""The key of ``config.json`` that holds the entries."""
MAX_CONFIG_BYTES: Final = 1 << 20


def code_history(
    previous: Sequence[Mapping[str, Any]], step: int, commit: str
) -> list[dict[str, Any]]:
    """``previous`` (the entries of the run being resumed at ``step``; empty for a new run)
    with ``{"commit": commit, "from_step": step}`` appended unless the last entry is
    ``commit`` already."""
    entries = [{"commit": str(e["commit"]), "from_step": int(e["from_step"])} for e in previous]
    if not entries and step > 0:
        entries.append({"commit": UNKNOWN, "from_step": 0})
    if not entries or entries[-1]["commit"] != commit:
        entries.append({"commit": commit, "from_step": step})
    return entries


def recorded_history(folder: Path) -> list[dict[str, Any]]:
    """The well-formed ``code`` entries of the checkpoint in ``folder`` (empty: no checkpoint,
    an unreadable or oversized ``config.json``, or one from before runs recorded them)."""
    path = folder / "config.json"
    try:
        if path.stat().st_size > MAX_CONFIG_BYTES:
            return []
        entries = json.loads(path.read_text()).get(CODE_KEY, [])
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, AttributeError):
        return []
    if not isinstance(entries, list):
        return []
    return [
        {"commit": e["commit"], "from_step": e["from_step"]}
        for e in entries
        if isinstance(e, dict)
        and isinstance(e.get("commit"), str)
        and isinstance(e.get("from_step"), int)
    ]
