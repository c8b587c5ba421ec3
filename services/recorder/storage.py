"""Atomic file writes: write to ``<name>.tmp``, fsync, rename; OS errors become StorageError."""

from __future__ import annotations

import contextlib
import errno
import json
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from services.recorder.errors import StorageError

TMP_SUFFIX = ".tmp"


def describe_os_error(exc: OSError, path: Path) -> StorageError:
    """A StorageError that names the path and says what went wrong in plain words."""
    if exc.errno == errno.ENOSPC:
        return StorageError(f"disk full while writing {path}")
    if exc.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return StorageError(f"cannot write {path}: permission denied or read-only file system")
    return StorageError(f"cannot write {path}: {exc.strerror or exc}")


@contextlib.contextmanager
def storage_errors(path: Path) -> Iterator[None]:
    """Turn any OSError in the block into a :class:`StorageError` naming ``path``."""
    try:
        yield
    except OSError as exc:
        raise describe_os_error(exc, path) from None


def fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: Path, write: Callable[[Path], None]) -> None:
    """Call ``write(tmp_path)``, fsync the result, then rename it to ``path``.

    Raises:
        StorageError: the folder cannot be made or the file cannot be written (disk full, ...).
    """
    tmp = path.with_name(path.name + TMP_SUFFIX)
    with storage_errors(path):
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            write(tmp)
            with open(tmp, "rb+") as handle:
                os.fsync(handle.fileno())
            os.replace(tmp, path)
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise
        fsync_dir(path.parent)


def write_json(path: Path, data: Any) -> None:
    write_text(path, json.dumps(data, indent=2) + "\n")


def write_text(path: Path, text: str) -> None:
    atomic_write(path, lambda tmp: tmp.write_text(text))


def write_parquet(path: Path, table: pa.Table) -> None:
    atomic_write(path, lambda tmp: pq.write_table(table, tmp))


def check_writable(folder: Path) -> None:
    """Make ``folder`` and prove a file can be written in it.

    Raises:
        StorageError: it cannot (permission, read-only, disk full).
    """
    probe = folder / f".write-probe-{os.getpid()}"
    with storage_errors(folder):
        folder.mkdir(parents=True, exist_ok=True)
        probe.write_bytes(b"ok")
        probe.unlink()
