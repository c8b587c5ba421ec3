"""What a stage record says about where its results came from: content hashes of datasets and
weights, the machine, and the bounded JSON of a training log or a report (the code commit is
:mod:`bivla.code_version`'s).

Hashes are sha256 in hex. A dataset's hash covers the files training reads (``meta/info.json``,
``meta/stats.json``, ``meta/tasks.parquet``, ``data/**/*.parquet``, ``videos/**/*.mp4``), each
with its path: on one install a recollection with the same settings gives the same hash (the
lockstep robot and scripted operator are deterministic), while ``meta/episodes`` (which names
the raw logs by wall-clock time), ``raw/`` and the 1 kHz archive are left out. Another install
(other package versions within pyproject.toml's ranges) can give other bytes, so the hash is
provenance, not part of a training's key.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
from importlib import metadata
from pathlib import Path
from typing import Any, Final

DATASET_FILES: Final = (
    "meta/info.json",
    "meta/stats.json",
    "meta/tasks.parquet",
    "data/**/*.parquet",
    "videos/**/*.mp4",
)
DEMONSTRATION_FILES: Final = ("meta/tasks.parquet", "data/**/*.parquet")
"""The files of a dataset that hold its demonstrations' states, actions and tasks (no videos)."""
WEIGHTS_FILE: Final = "model.safetensors"
TRAIN_LOG_ROWS: Final = 60
"""Most rows of a training log kept in a record (evenly spaced, the last always kept)."""
PACKAGES: Final = ("torch", "mujoco", "numpy", "av", "pyarrow", "openvino")
"""Installed packages whose versions a record keeps: the physics, the video encoder and the
numerics, whose versions float within pyproject.toml's ranges from one install to the next
(two installs a week apart collected the same settings into different bytes)."""


def file_sha256(path: Path) -> str:
    """sha256 of one file (read in 1 MiB blocks)."""
    digest = hashlib.sha256()
    with path.open("rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def dataset_hash(root: Path, patterns: tuple[str, ...] = DATASET_FILES) -> str | None:
    """The content hash of the dataset at ``root`` (``None``: no dataset there): of the files
    ``patterns`` match, each with its path."""
    if not (root / "meta" / "info.json").is_file():
        return None
    files = sorted({p for pattern in patterns for p in root.glob(pattern) if p.is_file()})
    digest = hashlib.sha256()
    for path in files:
        digest.update(f"{path.relative_to(root).as_posix()}\0{file_sha256(path)}\n".encode())
    return digest.hexdigest()


def demonstrations_hash(root: Path) -> str | None:
    """The hash of the states, actions and tasks of the dataset at ``root``
    (:data:`DEMONSTRATION_FILES`; ``None``: no dataset there)."""
    return dataset_hash(root, DEMONSTRATION_FILES)


def weights_hash(checkpoint: Path) -> str | None:
    """sha256 of a checkpoint folder's weights (``None``: no weights there)."""
    weights = checkpoint / WEIGHTS_FILE
    return file_sha256(weights) if weights.is_file() else None


def machine(threads: int) -> dict[str, Any]:
    """The machine a stage ran on: CPU count, torch device, torch threads, architecture, and
    the versions of the packages that decide its bytes (:data:`PACKAGES`)."""
    return {
        "cpu_count": os.cpu_count(),
        "torch_device": _torch_device(),
        "threads": threads,
        "arch": platform.machine(),
        "python": platform.python_version(),
        "packages": {name: _version(name) for name in PACKAGES},
    }


def _version(package: str) -> str | None:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return None


def _torch_device() -> str:
    import torch

    if torch.cuda.is_available():
        return f"cuda ({torch.cuda.get_device_name(0)})"
    return "cpu"


def train_log(checkpoint: Path) -> list[dict[str, Any]]:
    """The rows of ``checkpoint/train_log.jsonl``, thinned to :data:`TRAIN_LOG_ROWS` evenly
    spaced ones (the last kept), floats to 6 significant digits; ``[]`` if there is none."""
    path = checkpoint / "train_log.jsonl"
    if not path.is_file():
        return []
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    if len(rows) > TRAIN_LOG_ROWS:
        every = -(-len(rows) // (TRAIN_LOG_ROWS - 1))
        rows = [*rows[:-1:every][: TRAIN_LOG_ROWS - 1], rows[-1]]
    return [{k: _short(v) for k, v in row.items() if k != "time"} for row in rows]


def _short(value: Any) -> Any:
    return float(f"{value:.6g}") if isinstance(value, float) else value


def portable_report(report: dict[str, Any], out: Path) -> dict[str, Any]:
    """An evaluation report as a record keeps it: paths under ``out`` made relative to it, so
    records from different machines read the same."""
    prefix = str(out).rstrip("/") + "/"

    def relative(value: Any) -> Any:
        if isinstance(value, str) and value.startswith(prefix):
            return value[len(prefix) :]
        if isinstance(value, list):
            return [relative(v) for v in value]
        if isinstance(value, dict):
            return {k: relative(v) for k, v in value.items()}
        return value

    return relative(report)
