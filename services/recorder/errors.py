"""Errors of the recorder, the dataset tools and DABI (all :class:`~bivla.errors.BivlaError`)."""

from __future__ import annotations

from bivla.errors import BivlaError


class RecorderError(BivlaError):
    """The recorder cannot do its job (unwritable root, disk full, bad episode)."""


class StorageError(RecorderError):
    """Writing to disk failed (no space, permission, read-only file system); names the path."""


class EpisodeError(RecorderError):
    """An episode's streams cannot be turned into a dataset episode (no frames, no joints)."""


class DatasetError(BivlaError):
    """A dataset folder is missing, unreadable or not a LeRobotDataset v3.0 we can use, or too
    little of it for training (the one dataset error: the recorder, the DABI loader and the
    trainer raise it)."""
