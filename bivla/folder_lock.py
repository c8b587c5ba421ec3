"""One process at a time writes an output folder: ``bivla train --out`` or ``bivla reproduce``.

Two runs on one folder each save over the other's files (a checkpoint, a manifest) and the
last writer wins, silently. The lock is an ``flock`` on ``.<folder name>.lock`` beside the
folder, so the folder's own files stay as they were and the lock ends with its process however
that ends: there is no stale lock to clear by hand.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from bivla.errors import BivlaError


class FolderBusyError(BivlaError):
    """Another process holds the folder; the message gives its pid."""


def lock_file(folder: Path) -> Path:
    """The lock of ``folder``: ``.<name>.lock`` in its parent."""
    return folder.parent / f".{folder.name}.lock"


@contextmanager
def holding(folder: Path, command: str) -> Iterator[None]:
    """Hold ``folder`` for this process while the block runs; ``command`` (e.g. ``"bivla
    train"``) names the holder in the refusal another process gets.

    Raises:
        FolderBusyError: another process (or another ``with`` in this one) holds ``folder``.
    """
    path = lock_file(folder.resolve())
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a+") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "unknown"
            raise FolderBusyError(
                f"another `{command}` (pid {holder}) is writing {folder}: wait for it, stop it "
                "(Ctrl-C keeps what it has done), or give this one another folder"
            ) from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()}\n")
        handle.flush()
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
