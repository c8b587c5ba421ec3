"""bivla.folder_lock: one process at a time writes a folder."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from bivla.folder_lock import FolderBusyError, holding, lock_file


def test_one_holder_at_a_time_and_released_when_the_block_ends(tmp_path: Path) -> None:
    out = tmp_path / "out"
    with holding(out, "bivla train"):
        assert lock_file(out).read_text() == f"{os.getpid()}\n"
        with pytest.raises(FolderBusyError, match=rf"`bivla train` \(pid {os.getpid()}\)"):
            with holding(out, "bivla train"):
                pass
        with holding(tmp_path / "other", "bivla train"):  # another folder is free
            pass
    with holding(out, "bivla train"):  # released
        pass
    assert not out.exists()  # the lock lives beside the folder, not in it


def test_a_relative_and_an_absolute_path_are_the_same_folder(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    with holding(Path("out"), "bivla train"):
        with pytest.raises(FolderBusyError):
            with holding(tmp_path / "out", "bivla train"):
                pass
