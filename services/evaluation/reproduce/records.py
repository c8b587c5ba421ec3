"""Committed stage records of ``bivla reproduce`` (``results/reproduce/<stage>.json``).

One small JSON file per finished stage (``collect/<dataset>``, ``train/<model>``,
``eval/<model>/<task>[-swap]``), schema ``bivla-stage-record/1``, keys sorted, at most
:data:`MAX_RECORD_BYTES`. Keys:

* ``stage``: its name. ``key``: what must match for the stage to count as done (its
  settings and its inputs: a training's ``datasets``, by their collections' settings; an
  evaluation's ``weights_sha256``).
* ``outputs``: hashes of what it made (``data_sha256`` of a dataset, ``weights_sha256`` of a
  checkpoint's ``model.safetensors``); the files themselves stay in the output folder.
* ``results``: its JSON results (a collection's summary; a training's last step, loss,
  ``train_log``, the ``data_sha256`` of each dataset it read and ``trained_by``, the commits
  its checkpoint names (:mod:`services.policy.training.code_history`); an evaluation's
  ``bivla-eval/1`` report).
* ``command`` (the stage's equivalent ``bivla collect|train|eval`` command), ``run_command``
  (the ``bivla reproduce`` command line that ran it), ``code_commit`` (``git rev-parse
  HEAD`` as the run began, ``+dirty`` with uncommitted changes, ``unknown`` outside a
  checkout; of ``--adopt``, the adopting run's, while ``trained_by`` names the training's),
  ``wall_s`` (s), ``machine`` (cpu count, torch device, threads, package versions),
  ``finished_at`` (local ISO 8601).

Only JSON is read or written; a record that is not valid JSON of this schema, or larger than
the bound, is refused with an error naming its file, never trusted.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Final

from bivla.errors import BivlaError

SCHEMA: Final = "bivla-stage-record/1"
MAX_RECORD_BYTES: Final = 100_000
"""Bound of one record file (a 100-trial evaluation report is about 50 KB)."""
KINDS: Final = ("collect", "train", "eval")
FIELDS: Final = {
    "stage": str,
    "key": dict,
    "outputs": dict,
    "results": dict,
    "command": str,
    "run_command": str,
    "code_commit": str,
    "wall_s": (int, float),
    "machine": dict,
    "finished_at": str,
}


class RecordError(BivlaError):
    """A record file is unreadable, too large, or not a ``bivla-stage-record/1`` document."""


@dataclass(frozen=True)
class StageRecord:
    """A finished stage (see the module docstring for each field)."""

    stage: str
    key: dict[str, Any]
    outputs: dict[str, Any]
    results: dict[str, Any]
    command: str
    run_command: str
    code_commit: str
    wall_s: float
    machine: dict[str, Any] = field(default_factory=dict)
    finished_at: str = ""

    @property
    def kind(self) -> str:
        """``collect``, ``train`` or ``eval``."""
        return self.stage.split("/", 1)[0]

    def matches(self, key: dict[str, Any]) -> bool:
        """This record was made with ``key`` (compared as JSON reads it back)."""
        return self.key == normalise(key)

    def to_json(self) -> dict[str, Any]:
        return {"schema": SCHEMA, **asdict(self)}


def normalise(value: Any) -> Any:
    """``value`` as it reads back from JSON (tuples become lists, keys strings)."""
    return json.loads(json.dumps(value))


def check_stage_name(stage: str) -> str:
    """``stage`` if it is a stage name that maps to a file under the records folder.

    Raises:
        RecordError: another kind, an empty part, ``..`` or a character outside [a-z0-9-._].
    """
    parts = stage.split("/")
    allowed = set("abcdefghijklmnopqrstuvwxyz0123456789-._")
    bad = (
        parts[0] not in KINDS
        or len(parts) < 2
        or any(not p or p in (".", "..") or set(p) - allowed for p in parts)
    )
    if bad:
        raise RecordError(f"stage name {stage!r}: expected {'|'.join(KINDS)}/<name>[/<task>]")
    return stage


def parse_record(text: str, where: Path) -> StageRecord:
    """The record in ``text`` (read from ``where``, named in errors).

    Raises:
        RecordError: too large, not JSON, another schema, or a field missing or mistyped.
    """
    if len(text.encode()) > MAX_RECORD_BYTES:
        raise RecordError(f"{where}: {len(text.encode())} bytes, over {MAX_RECORD_BYTES}")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise RecordError(f"{where}: not JSON ({exc}); delete it to redo its stage") from None
    if not isinstance(data, dict) or data.get("schema") != SCHEMA:
        raise RecordError(f"{where}: not a {SCHEMA} record")
    for name, kind in FIELDS.items():
        if not isinstance(data.get(name), kind) or isinstance(data.get(name), bool):
            raise RecordError(f"{where}: field {name!r} missing or not {_type_name(kind)}")
    extra = set(data) - set(FIELDS) - {"schema"}
    if extra:
        raise RecordError(f"{where}: unknown fields {sorted(extra)}")
    try:
        check_stage_name(data["stage"])
    except RecordError as exc:
        raise RecordError(f"{where}: {exc}") from None
    data.pop("schema")
    return StageRecord(**data)


def _type_name(kind: type | tuple[type, ...]) -> str:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    return " or ".join(k.__name__ for k in kinds)


def dump_record(record: StageRecord) -> str:
    """``record`` as the file holds it: JSON, keys sorted, one space indent.

    Raises:
        RecordError: the document is over :data:`MAX_RECORD_BYTES`.
    """
    text = json.dumps(record.to_json(), indent=1, sort_keys=True, allow_nan=False) + "\n"
    if len(text.encode()) > MAX_RECORD_BYTES:
        raise RecordError(
            f"record of {record.stage}: {len(text.encode())} bytes, over {MAX_RECORD_BYTES}"
        )
    return text


class RecordStore:
    """The record files under ``root`` (one per stage: ``root/<stage>.json``).
    ``ignore_existing``: read none of the files already there (only those this store writes
    count: ``bivla reproduce --fresh``)."""

    def __init__(self, root: Path, ignore_existing: bool = False) -> None:
        self.root = root
        self.ignore_existing = ignore_existing
        self._cache: dict[str, StageRecord | None] = {}

    def path(self, stage: str) -> Path:
        return self.root / f"{check_stage_name(stage)}.json"

    def get(self, stage: str) -> StageRecord | None:
        """The record of ``stage``, ``None`` if there is none.

        Raises:
            RecordError: the file exists but is not a valid record (naming the file).
        """
        if stage not in self._cache:
            path = self.path(stage)
            exists = path.exists() and not self.ignore_existing
            self._cache[stage] = self._read(path) if exists else None
        record = self._cache[stage]
        if record is not None and record.stage != stage:
            raise RecordError(f"{self.path(stage)}: holds the record of {record.stage!r}")
        return record

    def _read(self, path: Path) -> StageRecord:
        try:
            size = path.stat().st_size
            if size > MAX_RECORD_BYTES:
                raise RecordError(f"{path}: {size} bytes, over {MAX_RECORD_BYTES}")
            text = path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise RecordError(f"cannot read {path}: {exc}") from None
        return parse_record(text, path)

    def matching(self, stage: str, key: dict[str, Any]) -> StageRecord | None:
        """The record of ``stage`` if it was made with ``key``."""
        record = self.get(stage)
        return record if record is not None and record.matches(key) else None

    def put(self, record: StageRecord) -> Path:
        """Write ``record`` (atomically); returns its file."""
        path = self.path(record.stage)
        text = dump_record(record)
        path.parent.mkdir(parents=True, exist_ok=True)
        temporary = path.with_name(path.name + ".tmp")
        temporary.write_text(text)
        temporary.replace(path)
        self._cache[record.stage] = record
        return path

    def all(self) -> dict[str, StageRecord]:
        """Every record under the root, by stage name (each file validated)."""
        found = {}
        for path in sorted(self.root.rglob("*.json")) if self.root.exists() else []:
            stage = path.relative_to(self.root).with_suffix("").as_posix()
            try:
                record = self.get(stage)
            except RecordError as exc:
                if str(path) in str(exc):
                    raise
                raise RecordError(f"{path}: {exc}") from None

            if record is not None:
                found[stage] = record
        return found
