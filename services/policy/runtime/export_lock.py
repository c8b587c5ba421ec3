"""One process at a time writes an export folder or its compiled-model cache.

Two evaluation workers start together on one checkpoint: without a lock both converted it, one
deleted the export the other was loading, and both compiled the same model into OpenVINO's
``CACHE_DIR``, which writes a blob in place (a reader may meet half of it). The lock is an
``flock`` on ``.<folder name>.lock`` beside the folder (so rebuilding the folder keeps it),
reentrant within a process: opening an export compiles its first model under the same lock.
Where the cache is not writable nobody can write it, and the lock is skipped.
"""

from __future__ import annotations

import fcntl
import logging
import os
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

log = logging.getLogger(__name__)

_THREADS = threading.RLock()
"""Serialises this process's threads (``flock`` is per open file, not per thread)."""
_HELD: dict[Path, int] = {}
"""Lock file -> its descriptor, while this process holds it."""


def lock_path(folder: Path) -> Path:
    """The lock file of the export ``folder``: ``.<name>.lock`` in its parent."""
    return folder.parent / f".{folder.name}.lock"


@contextmanager
def export_lock(folder: Path) -> Iterator[None]:
    """Hold the lock of ``folder`` (blocking until other processes release it); a nested
    ``with`` in the same process does not wait for itself."""
    path = lock_path(folder)
    with _THREADS:
        if path in _HELD:
            yield
            return
        descriptor = _acquire(path)
        if descriptor is None:
            yield
            return
        _HELD[path] = descriptor
        try:
            yield
        finally:
            del _HELD[path]
            os.close(descriptor)  # closing the last descriptor releases the flock


def _acquire(path: Path) -> int | None:
    """An open descriptor of ``path`` holding its exclusive flock, or None where the folder
    above cannot be written (a read-only cache: no writer to wait for) or locked."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        descriptor = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        log.debug("no export lock at %s (%s): the cache is read-only", path, exc)
        return None
    try:
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            log.info("waiting for another process to finish the export %s", path.stem[1:])
            fcntl.flock(descriptor, fcntl.LOCK_EX)
    except OSError as exc:  # a file system without locks: run as before there was one
        os.close(descriptor)
        log.warning("cannot lock %s (%s): two processes may build one export at once", path, exc)
        return None
    return descriptor
