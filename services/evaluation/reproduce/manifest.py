"""The manifest of a reproduction (``OUT/manifest.json``): what each stage did, so a rerun
reuses the finished ones.

A stage record is ``{"status", "params", "wall_s", "finished_at", ...}``; ``status`` is
``running`` (started, not finished: a training run resumes from its last checkpoint),
``done``, ``skipped`` (with ``reason``) or ``failed`` (with ``reason``). A ``done`` stage is
reused only when its ``params`` equal the present ones; ``params`` of later stages include the
``finished_at`` of the stages they use, so new data retrains and new weights re-evaluate.
"""

from __future__ import annotations

import datetime
import json
from pathlib import Path
from typing import Any, Final

from bivla.errors import BivlaError

SCHEMA: Final = "bivla-reproduce/1"


class ManifestError(BivlaError):
    """The manifest cannot be read or is of another kind."""


def normalise(value: Any) -> Any:
    """``value`` as it reads back from JSON (tuples become lists, keys strings)."""
    return json.loads(json.dumps(value))


class Manifest:
    """Stage records of one output folder, saved after every change.

    Raises:
        ManifestError: the file exists but is not a ``bivla-reproduce/1`` manifest.
    """

    def __init__(self, path: Path, fresh: bool = False) -> None:
        self.path = path
        self.data: dict[str, Any] = {"schema": SCHEMA, "created": _now(), "stages": {}}
        if path.exists() and not fresh:
            try:
                data = json.loads(path.read_text())
            except (OSError, json.JSONDecodeError) as exc:
                raise ManifestError(f"cannot read {path}: {exc}") from None
            if data.get("schema") != SCHEMA:
                raise ManifestError(f"{path} is not a {SCHEMA} manifest")
            self.data = data

    @property
    def stages(self) -> dict[str, dict[str, Any]]:
        return self.data["stages"]

    def reusable(self, name: str, params: dict[str, Any]) -> dict[str, Any] | None:
        """The record of stage ``name`` if it finished with these ``params``."""
        record = self.stages.get(name)
        if record and record["status"] == "done" and record["params"] == normalise(params):
            return record
        return None

    def resumable(self, name: str, params: dict[str, Any]) -> bool:
        """Stage ``name`` was started with these ``params`` and did not finish."""
        record = self.stages.get(name)
        return (
            bool(record)
            and record["status"] == "running"
            and (record["params"] == normalise(params))
        )

    def record(self, name: str, status: str, params: dict[str, Any], **fields: Any) -> dict:
        """Set the record of stage ``name`` and save the manifest; returns the record."""
        record = {
            "status": status,
            "params": normalise(params),
            "finished_at": _now(),
            **normalise(fields),
        }
        self.stages[name] = record
        self.save()
        return record

    def save(self) -> None:
        self.data["updated"] = _now()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        temporary = self.path.with_name(self.path.name + ".tmp")
        temporary.write_text(json.dumps(self.data, indent=1) + "\n")
        temporary.replace(self.path)


def _now() -> str:
    """Local time, ISO 8601 to the microsecond (it also tells two runs apart)."""
    return datetime.datetime.now().isoformat(timespec="microseconds")
